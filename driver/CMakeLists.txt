# zstar::driver: the receiver link (bytes <-> frames, session, serial port, discovery, captures).
add_library(zstar_driver STATIC
  src/capture.cpp
  src/capture_decoder.cpp
  src/commands.cpp
  src/device_locator.cpp
  src/error.cpp
  src/framer.cpp
  src/path_watcher.cpp
  src/protocol.cpp
  src/receiver.cpp
  src/sample_decoder.cpp
  src/serial_byte_stream.cpp
  src/timestamp.cpp
)
if(ZSTAR_WITH_LIBUSB)
  target_sources(zstar_driver PRIVATE src/usb_locator.cpp)
  target_link_libraries(zstar_driver PRIVATE PkgConfig::libusb)
else()
  target_sources(zstar_driver PRIVATE src/usb_locator_none.cpp)
endif()
add_library(zstar::driver ALIAS zstar_driver)
target_include_directories(zstar_driver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(zstar_driver PUBLIC zstar::common Boost::headers spdlog::spdlog Threads::Threads)
zstar_target_warnings(zstar_driver)
