# The composition root: adapters between driver, core and proto, configuration, the programs.
add_library(zstar_daemon_lib STATIC
  src/adapters.cpp
  src/client_server.cpp
  src/client_writer.cpp
  src/cli.cpp
  src/config.cpp
  src/igtl_output.cpp
  src/igtl_server.cpp
  src/logging.cpp
  src/service.cpp
  src/sd_notify.cpp
  src/self_calibration_store.cpp
  src/watch_policy.cpp
)
add_library(zstar::daemon_lib ALIAS zstar_daemon_lib)
target_include_directories(zstar_daemon_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(zstar_daemon_lib PUBLIC zstar::driver zstar::core zstar::proto zstar::igtl zstar::fake
                      zstar::version spdlog::spdlog CLI11::CLI11)
zstar_target_warnings(zstar_daemon_lib)

add_executable(zstar-replay src/replay_main.cpp)
target_link_libraries(zstar-replay PRIVATE zstar::daemon_lib CLI11::CLI11)
zstar_target_warnings(zstar-replay)
install(TARGETS zstar-replay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(zstard src/main.cpp)
target_link_libraries(zstard PRIVATE zstar::daemon_lib)
zstar_target_warnings(zstard)
install(TARGETS zstard RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
