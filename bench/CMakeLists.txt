# Benchmarks: programs that print figures (README "Benchmarks"). Not run by the test suite.
add_executable(zstar-bench-throughput throughput.cpp)
target_link_libraries(zstar-bench-throughput PRIVATE zstar::daemon_lib zstar::fake CLI11::CLI11)
zstar_target_warnings(zstar-bench-throughput)
