# libFuzzer targets for the parsers that take hostile input: receiver bytes (Framer +
# TimestampUnwrapper), client requests (LineDecoder + parse_request), the daemon's lines as a
# client reads them (proto::decode), configuration files, OpenIGTLink clients' bytes
# (RequestReader), capture files (Capture + CaptureDecoder), the whole receive chain from
# receiver bytes to client lines, and the self-calibration file (parse_self_calibration_text).
# Clang only. The parsers' sources are compiled into each fuzzer so that they carry coverage
# instrumentation; the libraries they merely reach are linked as they are.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(STATUS "ZSTAR_FUZZ: compiler is ${CMAKE_CXX_COMPILER_ID}, not Clang; fuzz targets skipped")
  return()
endif()

set(_zstar_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
set(ZSTAR_FUZZ_SECONDS 20 CACHE STRING "Duration of the bounded fuzz run in ctest")

# zstar_fuzz_target(<name> CORPUS <dir> DICT <file> MAX_LEN <n> SOURCES <files...>)
# The fuzzer, and two ctest tests (label fuzz): <name>_corpus replays the committed seed corpus
# (every regression input stays there); <name>_bounded fuzzes for ZSTAR_FUZZ_SECONDS. New inputs
# go to a scratch directory in the build tree, never to the sources.
function(zstar_fuzz_target name)
  cmake_parse_arguments(F "" "CORPUS;DICT;MAX_LEN" "SOURCES" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  set_property(GLOBAL APPEND PROPERTY ZSTAR_FUZZ_TARGETS ${name})
  target_compile_options(${name} PRIVATE ${_zstar_fuzz_flags})
  target_link_options(${name} PRIVATE ${_zstar_fuzz_flags})
  zstar_target_warnings(${name})

  set(work ${CMAKE_CURRENT_BINARY_DIR}/${name}-work)
  file(MAKE_DIRECTORY ${work})
  set(limits -timeout=1 -rss_limit_mb=256 -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/)
  add_test(NAME ${name}_corpus COMMAND ${name} -runs=0 ${limits} ${F_CORPUS})
  add_test(NAME ${name}_bounded
    COMMAND ${name} -max_total_time=${ZSTAR_FUZZ_SECONDS} ${limits} -max_len=${F_MAX_LEN}
            -dict=${F_DICT} ${work} ${F_CORPUS})
  set_tests_properties(${name}_corpus PROPERTIES LABELS fuzz TIMEOUT 120)
  set_tests_properties(${name}_bounded PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()

set(_src ${PROJECT_SOURCE_DIR})
set(_here ${CMAKE_CURRENT_SOURCE_DIR})

zstar_fuzz_target(zstar_framer_fuzz
  CORPUS ${_here}/corpus DICT ${_here}/framer.dict MAX_LEN 4096
  SOURCES framer_fuzz.cpp ${_src}/driver/src/framer.cpp ${_src}/driver/src/timestamp.cpp)
target_include_directories(zstar_framer_fuzz PRIVATE ${_src}/driver/include)
target_link_libraries(zstar_framer_fuzz PRIVATE zstar::common)

# nlohmann-json is header-only.
zstar_fuzz_target(zstar_requests_fuzz
  CORPUS ${_here}/corpus_requests DICT ${_here}/requests.dict MAX_LEN 16384
  SOURCES requests_fuzz.cpp ${_src}/proto/src/requests.cpp)
target_include_directories(zstar_requests_fuzz PRIVATE ${_src}/proto/include)
target_link_libraries(zstar_requests_fuzz PRIVATE zstar::common nlohmann_json::nlohmann_json)

# The client half of proto: decode() on daemon lines, encode() for the round trip.
zstar_fuzz_target(zstar_decode_fuzz
  CORPUS ${_here}/corpus_decode DICT ${_here}/decode.dict MAX_LEN 16384
  SOURCES decode_fuzz.cpp ${_src}/proto/src/decode.cpp ${_src}/proto/src/codec.cpp)
target_include_directories(zstar_decode_fuzz PRIVATE ${_src}/proto/include)
target_link_libraries(zstar_decode_fuzz PRIVATE zstar::common nlohmann_json::nlohmann_json)

# config.cpp reaches core (calibration files, the pipeline's own check) and the headers of the
# daemon's other libraries.
zstar_fuzz_target(zstar_config_fuzz
  CORPUS ${_here}/corpus_config DICT ${_here}/config.dict MAX_LEN 4096
  SOURCES config_fuzz.cpp ${_src}/daemon/src/config.cpp)
target_include_directories(zstar_config_fuzz PRIVATE ${_src}/daemon/src)
target_link_libraries(zstar_config_fuzz PRIVATE zstar::version zstar::core zstar::driver
                      zstar::proto zstar::igtl zstar::fake spdlog::spdlog)
# Each input builds and frees a few KiB of configuration objects; ASan's default 256 MiB
# quarantine of freed memory would alone reach the RSS limit, so it is kept small here.
set_tests_properties(zstar_config_fuzz_corpus zstar_config_fuzz_bounded PROPERTIES
  ENVIRONMENT "ASAN_OPTIONS=quarantine_size_mb=32")

# The OpenIGTLink request reader (and the encoders, for the shared constants); Debian's
# OpenIGTLink library (header byte order, crc64) is linked as it is.
zstar_fuzz_target(zstar_igtl_requests_fuzz
  CORPUS ${_here}/corpus_igtl DICT ${_here}/igtl.dict MAX_LEN 16384
  SOURCES igtl_requests_fuzz.cpp ${_src}/igtl/src/request_reader.cpp ${_src}/igtl/src/messages.cpp)
target_include_directories(zstar_igtl_requests_fuzz PRIVATE ${_src}/igtl/include)
target_link_libraries(zstar_igtl_requests_fuzz PRIVATE OpenIGTLink::OpenIGTLink)
# Each input makes many small allocations (events, names, details); as for the config target,
# ASan's quarantine is kept small so that the bounded run stays under the RSS limit.
set_tests_properties(zstar_igtl_requests_fuzz_corpus zstar_igtl_requests_fuzz_bounded PROPERTIES
  ENVIRONMENT "ASAN_OPTIONS=quarantine_size_mb=32")

# The whole receive chain: a fake stick and hostile bytes -> ReceiverProtocol -> the daemon's
# adapters -> Pipeline -> the lines clients read, decoded again. The protocol, the decoder, the
# pipeline and the adapters carry coverage; the fake stick, the simulator and proto are linked.
zstar_fuzz_target(zstar_receive_chain_fuzz
  CORPUS ${_here}/corpus_receive_chain DICT ${_here}/receive_chain.dict MAX_LEN 4096
  SOURCES receive_chain_fuzz.cpp ${_src}/driver/src/protocol.cpp
          ${_src}/driver/src/sample_decoder.cpp ${_src}/core/src/pipeline.cpp
          ${_src}/core/src/default_method.cpp ${_src}/core/src/thesis_method.cpp
          ${_src}/daemon/src/adapters.cpp)
target_include_directories(zstar_receive_chain_fuzz PRIVATE ${_src}/daemon/src)
target_link_libraries(zstar_receive_chain_fuzz PRIVATE zstar::driver zstar::core zstar::proto
                      zstar::fake zstar::sim)
set_tests_properties(zstar_receive_chain_fuzz_corpus zstar_receive_chain_fuzz_bounded PROPERTIES
  ENVIRONMENT "ASAN_OPTIONS=quarantine_size_mb=32")

# The capture reader (both tail policies) and the offline decoder zstar-replay runs after it.
zstar_fuzz_target(zstar_capture_fuzz
  CORPUS ${_here}/corpus_capture DICT ${_here}/capture.dict MAX_LEN 16384
  SOURCES capture_fuzz.cpp ${_src}/driver/src/capture.cpp ${_src}/driver/src/capture_decoder.cpp)
target_link_libraries(zstar_capture_fuzz PRIVATE zstar::driver)

# The self-calibration file zstard reads at start (the `.self` file next to the calibration file),
# and the restore and fit of the rests it accepted. The reader and its text helpers carry
# coverage; the rest of core (calibration, Eigen) is linked.
zstar_fuzz_target(zstar_self_calibration_fuzz
  CORPUS ${_here}/corpus_self_calibration DICT ${_here}/self_calibration.dict MAX_LEN 16384
  SOURCES self_calibration_fuzz.cpp ${_src}/core/src/self_calibrator.cpp
          ${_src}/core/src/key_value_text.cpp)
target_include_directories(zstar_self_calibration_fuzz PRIVATE ${_src}/core/src)
target_link_libraries(zstar_self_calibration_fuzz PRIVATE zstar::core)
set_tests_properties(zstar_self_calibration_fuzz_corpus zstar_self_calibration_fuzz_bounded
  PROPERTIES ENVIRONMENT "ASAN_OPTIONS=quarantine_size_mb=32")

# What `./run.sh test` builds with clang: the fuzzers and what they link, nothing else.
get_property(_zstar_fuzzers GLOBAL PROPERTY ZSTAR_FUZZ_TARGETS)
add_custom_target(zstar_fuzz_targets DEPENDS ${_zstar_fuzzers})
