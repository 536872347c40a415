# zstar::proto: the client wire protocol (JSON lines), embeddable by clients; nlohmann-json only.
add_library(zstar_proto STATIC src/codec.cpp src/decode.cpp src/requests.cpp src/socket_path.cpp)
add_library(zstar::proto ALIAS zstar_proto)
target_include_directories(zstar_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(zstar_proto PUBLIC zstar::common nlohmann_json::nlohmann_json)
zstar_target_warnings(zstar_proto)
