# libFuzzer target for the receiver byte parser (Framer + TimestampUnwrapper). Clang only.
# The parser sources are compiled into the fuzzer itself so that they carry coverage
# instrumentation; zstar::driver (Boost, spdlog, libusb) is not needed.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(STATUS "ZSTAR_FUZZ: compiler is ${CMAKE_CXX_COMPILER_ID}, not Clang; fuzz targets skipped")
  return()
endif()

set(_zstar_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)

add_executable(zstar_framer_fuzz
  framer_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/driver/src/framer.cpp
  ${PROJECT_SOURCE_DIR}/driver/src/timestamp.cpp
)
target_include_directories(zstar_framer_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/driver/include)
target_compile_options(zstar_framer_fuzz PRIVATE ${_zstar_fuzz_flags})
target_link_options(zstar_framer_fuzz PRIVATE ${_zstar_fuzz_flags})
zstar_target_warnings(zstar_framer_fuzz)

# ctest: replay the committed seed corpus (every regression input stays there), then a short
# bounded fuzz run. New inputs go to a scratch directory in the build tree, never to the sources.
set(_zstar_fuzz_corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
set(_zstar_fuzz_work ${CMAKE_CURRENT_BINARY_DIR}/corpus-work)
file(MAKE_DIRECTORY ${_zstar_fuzz_work})
set(ZSTAR_FUZZ_SECONDS 20 CACHE STRING "Duration of the bounded fuzz run in ctest")

add_test(NAME zstar_framer_fuzz_corpus
  COMMAND zstar_framer_fuzz -runs=0 -timeout=1 -rss_limit_mb=256
          -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/ ${_zstar_fuzz_corpus})
add_test(NAME zstar_framer_fuzz_bounded
  COMMAND zstar_framer_fuzz -max_total_time=${ZSTAR_FUZZ_SECONDS} -timeout=1 -rss_limit_mb=256
          -max_len=4096 -dict=${CMAKE_CURRENT_SOURCE_DIR}/framer.dict
          -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/
          ${_zstar_fuzz_work} ${_zstar_fuzz_corpus})
set_tests_properties(zstar_framer_fuzz_corpus PROPERTIES LABELS fuzz TIMEOUT 120)
set_tests_properties(zstar_framer_fuzz_bounded PROPERTIES LABELS fuzz TIMEOUT 300)

# libFuzzer target for client requests (LineDecoder + parse_request); requests.cpp is compiled
# in for coverage, nlohmann-json is header-only.
add_executable(zstar_requests_fuzz
  requests_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/proto/src/requests.cpp
)
target_include_directories(zstar_requests_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/proto/include)
target_link_libraries(zstar_requests_fuzz PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(zstar_requests_fuzz PRIVATE ${_zstar_fuzz_flags})
target_link_options(zstar_requests_fuzz PRIVATE ${_zstar_fuzz_flags})
zstar_target_warnings(zstar_requests_fuzz)

set(_zstar_requests_corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus_requests)
set(_zstar_requests_work ${CMAKE_CURRENT_BINARY_DIR}/corpus-requests-work)
file(MAKE_DIRECTORY ${_zstar_requests_work})
add_test(NAME zstar_requests_fuzz_corpus
  COMMAND zstar_requests_fuzz -runs=0 -timeout=1 -rss_limit_mb=256
          -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/ ${_zstar_requests_corpus})
add_test(NAME zstar_requests_fuzz_bounded
  COMMAND zstar_requests_fuzz -max_total_time=${ZSTAR_FUZZ_SECONDS} -timeout=1 -rss_limit_mb=256
          -max_len=16384 -dict=${CMAKE_CURRENT_SOURCE_DIR}/requests.dict
          -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/
          ${_zstar_requests_work} ${_zstar_requests_corpus})
set_tests_properties(zstar_requests_fuzz_corpus PROPERTIES LABELS fuzz TIMEOUT 120)
set_tests_properties(zstar_requests_fuzz_bounded PROPERTIES LABELS fuzz TIMEOUT 300)

# libFuzzer target for configuration files (ConfigFile::parse and every key's validation);
# config.cpp is compiled in for coverage, the libraries it reaches (core for calibration files
# and the pipeline check, the headers of the rest) are linked as they are.
add_executable(zstar_config_fuzz
  config_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/daemon/src/config.cpp
)
target_include_directories(zstar_config_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/daemon/src)
target_link_libraries(zstar_config_fuzz PRIVATE zstar::core zstar::driver zstar::proto zstar::fake
                      spdlog::spdlog)
target_compile_options(zstar_config_fuzz PRIVATE ${_zstar_fuzz_flags})
target_link_options(zstar_config_fuzz PRIVATE ${_zstar_fuzz_flags})
zstar_target_warnings(zstar_config_fuzz)

set(_zstar_config_corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus_config)
set(_zstar_config_work ${CMAKE_CURRENT_BINARY_DIR}/corpus-config-work)
file(MAKE_DIRECTORY ${_zstar_config_work})
add_test(NAME zstar_config_fuzz_corpus
  COMMAND zstar_config_fuzz -runs=0 -timeout=1 -rss_limit_mb=256
          -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/ ${_zstar_config_corpus})
add_test(NAME zstar_config_fuzz_bounded
  COMMAND zstar_config_fuzz -max_total_time=${ZSTAR_FUZZ_SECONDS} -timeout=1 -rss_limit_mb=256
          -max_len=4096 -dict=${CMAKE_CURRENT_SOURCE_DIR}/config.dict
          -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/
          ${_zstar_config_work} ${_zstar_config_corpus})
# Each input builds and frees a few KiB of configuration objects; ASan's default 256 MiB
# quarantine of freed memory would alone reach the RSS limit, so it is kept small here.
set_tests_properties(zstar_config_fuzz_corpus zstar_config_fuzz_bounded PROPERTIES
  ENVIRONMENT "ASAN_OPTIONS=quarantine_size_mb=32")
set_tests_properties(zstar_config_fuzz_corpus PROPERTIES LABELS fuzz TIMEOUT 120)
set_tests_properties(zstar_config_fuzz_bounded PROPERTIES LABELS fuzz TIMEOUT 300)
