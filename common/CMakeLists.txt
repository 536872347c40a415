# zstar::common: constants every library shares, and the small-text-file helpers the programs
# share (header only, links nothing).
add_library(zstar_common INTERFACE)
add_library(zstar::common ALIAS zstar_common)
target_include_directories(zstar_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
