# zstar::fake: the ZSTAR3 stick emulator and its pty runner (zstar-fake, zstard --simulate, tests).
add_library(zstar_fake STATIC
  src/stick_emulator.cpp
  src/fault_injector.cpp
  src/pty_stick.cpp
  src/raw_recording.cpp
  src/sources.cpp
)
add_library(zstar::fake ALIAS zstar_fake)
target_include_directories(zstar_fake PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# The emulator reads capture files for --replay; it does not use the driver's parser.
target_link_libraries(zstar_fake PUBLIC zstar::sim zstar::common PRIVATE zstar::driver Threads::Threads)
zstar_target_warnings(zstar_fake)

add_executable(zstar-fake src/main.cpp)
target_link_libraries(zstar-fake PRIVATE zstar::fake zstar::driver zstar::version CLI11::CLI11)
zstar_target_warnings(zstar-fake)
install(TARGETS zstar-fake RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
