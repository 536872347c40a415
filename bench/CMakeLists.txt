# Benchmarks: programs that print figures (README "Benchmarks"). Not run by the test suite.
add_executable(zstar-bench-throughput throughput.cpp)
target_link_libraries(zstar-bench-throughput PRIVATE zstar::daemon_lib zstar::fake CLI11::CLI11)
zstar_target_warnings(zstar-bench-throughput)
# It also times zstar-replay as a whole process on the same recording.
target_compile_definitions(zstar-bench-throughput PRIVATE
  ZSTAR_REPLAY_EXE="$<TARGET_FILE:zstar-replay>")
add_dependencies(zstar-bench-throughput zstar-replay)

add_executable(zstar-bench-daemon daemon_latency.cpp)
target_link_libraries(zstar-bench-daemon PRIVATE zstar::fake zstar::version CLI11::CLI11
                      Threads::Threads)
zstar_target_warnings(zstar-bench-daemon)

# The soak (README "Benchmarks"): zstard for minutes or hours under churn, replugs and floods,
# with pass/fail thresholds; CI runs it for two minutes.
add_executable(zstar-soak soak.cpp)
target_link_libraries(zstar-soak PRIVATE zstar::fake zstar::version CLI11::CLI11
                      nlohmann_json::nlohmann_json Threads::Threads)
zstar_target_warnings(zstar-soak)

# Held-out recordings for bench/accuracy.py --data: the simulator with its sensor errors and, if
# asked, the pen put down in new attitudes between strokes (self-calibration).
add_executable(zstar-bench-recordings recordings.cpp)
target_link_libraries(zstar-bench-recordings PRIVATE zstar::fake zstar::sim CLI11::CLI11
                      nlohmann_json::nlohmann_json)
zstar_target_warnings(zstar-bench-recordings)
