# zstar::igtl: OpenIGTLink message bodies and a sans-I/O request reader, built on Debian's
# OpenIGTLink library (libopenigtlink-dev, 1.11). A composition seam like proto/: it knows
# OpenIGTLink, not the receiver (driver/) nor the stroke pipeline (core/); the daemon adapts.
find_package(OpenIGTLink REQUIRED NO_MODULE PATHS /usr/lib/openigtlink)

# The package's config file sets variables only; wrap them in one imported target. Its headers
# are SYSTEM so that the project's warning set does not apply to them. GLOBAL: tests/ (the
# ReceiveClient example, the fuzz target) link it too.
if(NOT TARGET OpenIGTLink::OpenIGTLink)
  find_library(ZSTAR_OPENIGTLINK_LIBRARY NAMES OpenIGTLink HINTS ${OpenIGTLink_LIBRARY_DIRS} REQUIRED)
  add_library(OpenIGTLink::OpenIGTLink UNKNOWN IMPORTED GLOBAL)
  set_target_properties(OpenIGTLink::OpenIGTLink PROPERTIES
    IMPORTED_LOCATION "${ZSTAR_OPENIGTLINK_LIBRARY}"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${OpenIGTLink_INCLUDE_DIRS}"
    INTERFACE_INCLUDE_DIRECTORIES "${OpenIGTLink_INCLUDE_DIRS}")
endif()

add_library(zstar_igtl STATIC src/messages.cpp src/request_reader.cpp)
add_library(zstar::igtl ALIAS zstar_igtl)
target_include_directories(zstar_igtl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(zstar_igtl PUBLIC OpenIGTLink::OpenIGTLink)
zstar_target_warnings(zstar_igtl)
