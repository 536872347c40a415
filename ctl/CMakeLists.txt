# zstarctl: the command-line client of zstard (watch, status, devices, record, calibrate, plot,
# igtl-check), and `probe`, which talks to the receiver itself (the driver's port and framer).
# The logic lives in zstar_ctl_lib (streams and a socket path in, exit code out) so that the
# tests drive it against an in-process fake server; main.cpp only parses the command line.
add_library(zstar_ctl_lib STATIC
  src/calibrate.cpp
  src/commands.cpp
  src/connection.cpp
  src/format.cpp
  src/igtl_check.cpp
  src/probe.cpp
  src/probe_analysis.cpp
  src/stillness.cpp
  src/svg_plot.cpp
)
add_library(zstar::ctl_lib ALIAS zstar_ctl_lib)
target_include_directories(zstar_ctl_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(zstar_ctl_lib PUBLIC zstar::proto zstar::core nlohmann_json::nlohmann_json
                      PRIVATE zstar::version zstar::driver OpenIGTLink::OpenIGTLink Threads::Threads)
zstar_target_warnings(zstar_ctl_lib)

add_executable(zstarctl src/main.cpp)
target_link_libraries(zstarctl PRIVATE zstar::ctl_lib CLI11::CLI11)
zstar_target_warnings(zstarctl)
install(TARGETS zstarctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
