# zstar-dump: runs the driver against a device, the built-in fake, or files, and prints samples.
add_executable(zstar-dump zstar_dump.cpp)
target_link_libraries(zstar-dump PRIVATE zstar::driver zstar::fake zstar::version CLI11::CLI11
                      spdlog::spdlog)
zstar_target_warnings(zstar-dump)
install(TARGETS zstar-dump RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
