# Test suites: unit (per library), integration (real ptys), replay (captures vs golden), usb (umockdev).
include(GoogleTest)

# Test code (not the libraries it tests) may be compiled with other options: the presets build
# it at -O0, which takes a quarter less compile time than -O2 (test bodies are thin; the code
# under test keeps the preset's optimisation).
set(ZSTAR_TEST_COMPILE_OPTIONS "" CACHE STRING "Extra compile options for test code only (e.g. -O0)")

# Each suite is compiled as unity batches (CMake UNITY_BUILD): its test files share one parse of
# the headers they all include (gtest, Asio, JSON, the project's), which is most of a test
# file's compile time: the suites' objects take about half the CPU (dev preset, measured: 238 s
# in 17 batches against 456 s in 62 files). The price: names local to a test file must be
# unique within its suite; a file whose helpers would clash puts them in a namespace named after
# the file (zstar::core::integrator_test).
option(ZSTAR_UNITY_TESTS "Compile each test suite as unity batches" ON)

# Where the optional cross-checks find ../shared (datasets, zfake.py). Tests skip when absent.
set(ZSTAR_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "shared/ folder for cross-checks")

# Test support in two layers, as the libraries are: zstar_test_common (temporary directories,
# deadline waits, data paths, receiver frame bytes) needs no project library and no I/O, so the
# suites of the sans-I/O libraries (core, proto, igtl, sim) link it alone; zstar_test_support
# adds what drives real I/O (Asio loops, scripted byte streams, child processes, socket
# clients) and links the driver.
add_library(zstar_test_common STATIC
  support/frames.cpp
  support/test_util.cpp
)
target_include_directories(zstar_test_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(zstar_test_common PUBLIC GTest::gtest)
target_compile_options(zstar_test_common PRIVATE ${ZSTAR_TEST_COMPILE_OPTIONS})
target_compile_definitions(zstar_test_common PUBLIC
  ZSTAR_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  ZSTAR_SHARED_DIR="${ZSTAR_SHARED_DIR}")
zstar_target_warnings(zstar_test_common)

add_library(zstar_test_support STATIC
  support/asio_util.cpp
  support/process.cpp
  support/scripted_byte_stream.cpp
  support/socket_client.cpp
)
target_link_libraries(zstar_test_support PUBLIC zstar_test_common zstar::driver GTest::gmock
                      nlohmann_json::nlohmann_json)
target_compile_options(zstar_test_support PRIVATE ${ZSTAR_TEST_COMPILE_OPTIONS})
zstar_target_warnings(zstar_test_support)

# Suites where more than one thread runs (fake sticks on their own thread, clients beside the
# daemon's loop, child zstard processes with theirs): their label ends in `_threads`, and
# `./run.sh tsan` builds (zstar_threaded_tests) and runs only those. The others are single-threaded
# code that ThreadSanitizer has nothing to say about; the gcc and ASan builds run everything.
set(ZSTAR_THREADED_SUITES
  zstar_ctl_tests zstar_daemon_tests zstar_integration_tests zstar_daemon_e2e_tests
  zstar_igtl_integration_tests zstar_probe_tests)

# zstar_add_test_suite(<name> <label> [SANS_IO] <sources...>)
# SANS_IO: the suite of a sans-I/O library links zstar_test_common only (checked at the end of
# this file: no driver, no Asio, no I/O support); the others link zstar_test_support.
function(zstar_add_test_suite name label)
  cmake_parse_arguments(T "SANS_IO" "" "" ${ARGN})
  add_executable(${name} ${T_UNPARSED_ARGUMENTS})
  set_property(GLOBAL APPEND PROPERTY ZSTAR_TEST_SUITES ${name})
  if(T_SANS_IO)
    set_property(GLOBAL APPEND PROPERTY ZSTAR_SANS_IO_SUITES ${name})
    target_link_libraries(${name} PRIVATE zstar_test_common GTest::gtest_main)
  else()
    target_link_libraries(${name} PRIVATE zstar_test_support GTest::gtest_main)
  endif()
  target_compile_options(${name} PRIVATE ${ZSTAR_TEST_COMPILE_OPTIONS})
  set_target_properties(${name} PROPERTIES UNITY_BUILD ${ZSTAR_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 8)
  zstar_target_warnings(${name})
  # One label per test: gtest_discover_tests flattens a list of labels into its PROPERTIES.
  # `ctest -L` matches a regular expression, so `-L unit` still selects `unit_threads`.
  set(labels ${label})
  if(name IN_LIST ZSTAR_THREADED_SUITES)
    set(labels ${label}_threads)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${labels} TIMEOUT 120 DISCOVERY_TIMEOUT 30)
endfunction()

zstar_add_test_suite(zstar_driver_tests unit
  unit/driver/capture_decoder_test.cpp
  unit/driver/capture_faults_test.cpp
  unit/driver/capture_test.cpp
  unit/driver/commands_test.cpp
  unit/driver/framer_test.cpp
  unit/driver/protocol_test.cpp
  unit/driver/receiver_scripted_test.cpp
  unit/driver/timestamp_test.cpp
)

zstar_add_test_suite(zstar_core_tests unit SANS_IO
  unit/core/attitude_test.cpp
  unit/core/calibration_test.cpp
  unit/core/default_method_test.cpp
  unit/core/fir_filter_test.cpp
  unit/core/integrator_test.cpp
  unit/core/pipeline_self_calibration_test.cpp
  unit/core/pipeline_test.cpp
  unit/core/rest_detector_test.cpp
  unit/core/self_calibrator_test.cpp
  unit/core/thesis_method_test.cpp
  unit/core/uncertainty_test.cpp
  unit/core/zvc_test.cpp
)
target_link_libraries(zstar_core_tests PRIVATE zstar::core)

# Property tests of the pipeline over the C++ stroke simulator (core + sim only).
zstar_add_test_suite(zstar_core_property_tests unit SANS_IO
  unit/core/pipeline_property_test.cpp)
target_link_libraries(zstar_core_property_tests PRIVATE zstar::core zstar::sim)

zstar_add_test_suite(zstar_proto_tests unit SANS_IO
  unit/proto/codec_test.cpp
  unit/proto/decode_test.cpp
  unit/proto/request_encode_test.cpp
  unit/proto/requests_test.cpp
  unit/proto/socket_path_test.cpp
  unit/proto/strokes_request_test.cpp
)
target_link_libraries(zstar_proto_tests PRIVATE zstar::proto)

# OpenIGTLink messages and the request reader, decoded back with Debian's library.
zstar_add_test_suite(zstar_igtl_tests unit SANS_IO
  unit/igtl/messages_test.cpp
  unit/igtl/request_reader_test.cpp
)
target_link_libraries(zstar_igtl_tests PRIVATE zstar::igtl)

zstar_add_test_suite(zstar_daemon_tests unit
  unit/daemon/adapters_test.cpp
  unit/daemon/client_writer_test.cpp
  unit/daemon/config_test.cpp
  unit/daemon/text_file_test.cpp
  unit/daemon/sd_notify_test.cpp
  unit/daemon/stroke_history_test.cpp
  unit/daemon/watch_policy_test.cpp
)
target_link_libraries(zstar_daemon_tests PRIVATE zstar::daemon_lib)

zstar_add_test_suite(zstar_sim_fake_tests unit
  unit/sim/stroke_simulator_test.cpp
  unit/fake/stick_emulator_test.cpp
  unit/fake/replay_bytes_test.cpp
  unit/fake/fault_injector_test.cpp
  unit/fake/raw_recording_test.cpp
)
target_link_libraries(zstar_sim_fake_tests PRIVATE zstar::sim zstar::fake)

# zstarctl against a fake daemon (a real AF_UNIX socket in a TempDir).
zstar_add_test_suite(zstar_ctl_tests unit
  unit/ctl/calibrate_flow_test.cpp
  unit/ctl/commands_test.cpp
  unit/ctl/fake_daemon.cpp
  unit/ctl/format_test.cpp
  unit/ctl/igtl_check_test.cpp
  unit/ctl/plot_history_test.cpp
  unit/ctl/probe_analysis_test.cpp
  unit/ctl/stillness_test.cpp
  unit/ctl/svg_plot_test.cpp
)
# igtl-check runs against the daemon's own OpenIGTLink server, in process.
target_link_libraries(zstar_ctl_tests PRIVATE zstar::ctl_lib zstar::daemon_lib)

zstar_add_test_suite(zstar_integration_tests integration
  integration/dialect_pty_test.cpp
  integration/pty_stick_test.cpp
  integration/receiver_pty_test.cpp
  integration/zfake_interop_test.cpp
)
target_link_libraries(zstar_integration_tests PRIVATE zstar::fake zstar::sim)
target_compile_definitions(zstar_integration_tests PRIVATE
  ZSTAR_FAKE_EXE="$<TARGET_FILE:zstar-fake>" ZSTAR_DUMP_EXE="$<TARGET_FILE:zstar-dump>")
add_dependencies(zstar_integration_tests zstar-fake zstar-dump)

# zstarctl probe against the fake receiver on real ptys in every dialect; the config it writes is
# read by zstard's loader and drives the driver, and the in-process daemon, on the same fake.
zstar_add_test_suite(zstar_probe_tests integration
  integration/probe_test.cpp
)
target_link_libraries(zstar_probe_tests PRIVATE zstar::ctl_lib zstar::daemon_lib zstar::fake zstar::sim)
# Ctrl-C and the keyboard are the program's own (signal handler, standard input): run zstarctl.
target_compile_definitions(zstar_probe_tests PRIVATE ZSTARCTL_EXE="$<TARGET_FILE:zstarctl>")
add_dependencies(zstar_probe_tests zstarctl)

# The client server on real Unix sockets (no socket mocks).
zstar_add_test_suite(zstar_daemon_integration_tests integration
  integration/client_server_test.cpp
)
target_link_libraries(zstar_daemon_integration_tests PRIVATE zstar::daemon_lib)

# The daemon end to end: in-process Service on the fake pty, and the zstard binary itself.
zstar_add_test_suite(zstar_daemon_e2e_tests integration
  integration/daemon_e2e_test.cpp
  integration/zstard_process_test.cpp
  integration/zstard_signals_test.cpp
  integration/stroke_history_test.cpp
  integration/self_calibration_e2e_test.cpp
)
target_link_libraries(zstar_daemon_e2e_tests PRIVATE zstar::daemon_lib zstar::fake)
target_compile_definitions(zstar_daemon_e2e_tests PRIVATE ZSTARD_EXE="$<TARGET_FILE:zstard>"
  ZSTARCTL_EXE="$<TARGET_FILE:zstarctl>")
add_dependencies(zstar_daemon_e2e_tests zstard zstarctl)

# OpenIGTLink end to end: the server in process on real TCP sockets (clients written against
# Debian's OpenIGTLink library, and raw hostile ones), and the zstard binary on the fake receiver.
# Debian's own example client (openigtlink-examples, Receiver/ReceiveClient.cxx) is built here
# against the library and run against zstard.
set(ZSTAR_IGTL_EXAMPLES_DIR "/usr/share/doc/openigtlink-examples/examples"
    CACHE PATH "Debian's OpenIGTLink example sources (openigtlink-examples)")
zstar_add_test_suite(zstar_igtl_integration_tests integration
  integration/igtl_server_test.cpp
  integration/igtl_zstard_test.cpp
  support/igtl_client.cpp
)
target_link_libraries(zstar_igtl_integration_tests PRIVATE zstar::daemon_lib zstar::fake)
target_compile_definitions(zstar_igtl_integration_tests PRIVATE
  ZSTARD_EXE="$<TARGET_FILE:zstard>" ZSTAR_FAKE_EXE="$<TARGET_FILE:zstar-fake>")
add_dependencies(zstar_igtl_integration_tests zstard zstar-fake)
if(EXISTS "${ZSTAR_IGTL_EXAMPLES_DIR}/Receiver/ReceiveClient.cxx")
  add_executable(igtl_example_receive_client "${ZSTAR_IGTL_EXAMPLES_DIR}/Receiver/ReceiveClient.cxx")
  # Upstream example code: built as it is, without the project's warning set.
  target_compile_options(igtl_example_receive_client PRIVATE -w)
  target_link_libraries(igtl_example_receive_client PRIVATE OpenIGTLink::OpenIGTLink Threads::Threads)
  target_compile_definitions(zstar_igtl_integration_tests PRIVATE
    ZSTAR_IGTL_RECEIVE_CLIENT_EXE="$<TARGET_FILE:igtl_example_receive_client>")
  add_dependencies(zstar_igtl_integration_tests igtl_example_receive_client)
else()
  message(WARNING "openigtlink-examples not found: the ReceiveClient test is skipped")
endif()

zstar_add_test_suite(zstar_replay_tests replay
  replay/golden_test.cpp
  replay/datasets_test.cpp
  replay/simulate_test.cpp
)
target_link_libraries(zstar_replay_tests PRIVATE zstar::fake zstar::daemon_lib)
# bench/zstar-simulate's recordings, replayed through the driver and the pipeline.
target_compile_definitions(zstar_replay_tests PRIVATE ZSTAR_SIMULATE_EXE="$<TARGET_FILE:zstar-simulate>")
add_dependencies(zstar_replay_tests zstar-simulate)

# USB discovery runs inside a umockdev test bed (an emulated sysfs + usbfs), via its LD_PRELOAD
# wrapper; it is skipped with a message when umockdev is not installed.
if(ZSTAR_WITH_LIBUSB)
  pkg_check_modules(umockdev IMPORTED_TARGET umockdev-1.0)
  find_program(ZSTAR_UMOCKDEV_WRAPPER umockdev-wrapper)
  if(umockdev_FOUND AND ZSTAR_UMOCKDEV_WRAPPER)
    add_executable(zstar_usb_tests unit/driver/usb_locator_test.cpp)
    set_property(GLOBAL APPEND PROPERTY ZSTAR_TEST_SUITES zstar_usb_tests)
    target_link_libraries(zstar_usb_tests PRIVATE zstar_test_support GTest::gtest_main
                          PkgConfig::umockdev)
    target_compile_options(zstar_usb_tests PRIVATE ${ZSTAR_TEST_COMPILE_OPTIONS})
    zstar_target_warnings(zstar_usb_tests)
    add_test(NAME zstar_usb_tests COMMAND ${ZSTAR_UMOCKDEV_WRAPPER} $<TARGET_FILE:zstar_usb_tests>)
    # libusb's hot-plug thread runs beside the locator.
    set_tests_properties(zstar_usb_tests PROPERTIES LABELS unit_threads TIMEOUT 120)
    list(APPEND ZSTAR_THREADED_SUITES zstar_usb_tests)
    # zstarctl probe's Find step in the same kind of test bed (support/umockdev_devices.hpp).
    add_executable(zstar_probe_usb_tests integration/probe_usb_test.cpp)
    set_property(GLOBAL APPEND PROPERTY ZSTAR_TEST_SUITES zstar_probe_usb_tests)
    target_link_libraries(zstar_probe_usb_tests PRIVATE zstar_test_support zstar::ctl_lib
                          GTest::gtest_main PkgConfig::umockdev)
    target_compile_options(zstar_probe_usb_tests PRIVATE ${ZSTAR_TEST_COMPILE_OPTIONS})
    zstar_target_warnings(zstar_probe_usb_tests)
    add_test(NAME zstar_probe_usb_tests
             COMMAND ${ZSTAR_UMOCKDEV_WRAPPER} $<TARGET_FILE:zstar_probe_usb_tests>)
    set_tests_properties(zstar_probe_usb_tests PROPERTIES LABELS integration TIMEOUT 120)
    foreach(umockdev_test zstar_usb_tests zstar_probe_usb_tests)
      if(ZSTAR_SANITIZE MATCHES "address")
        # umockdev's LD_PRELOAD library comes before the ASan runtime; that order is harmless here.
        set_tests_properties(${umockdev_test} PROPERTIES ENVIRONMENT "ASAN_OPTIONS=verify_asan_link_order=0:halt_on_error=1")
      elseif(ZSTAR_SANITIZE MATCHES "thread")
        set_tests_properties(${umockdev_test} PROPERTIES ENVIRONMENT
          "TSAN_OPTIONS=halt_on_error=1:suppressions=${CMAKE_CURRENT_SOURCE_DIR}/tsan-umockdev.supp")
      endif()
    endforeach()
  else()
    message(WARNING "umockdev not found: USB discovery tests are not built (apt-get install umockdev libumockdev-dev)")
  endif()
endif()

# systemd units: `systemd-analyze verify` with 0 warnings and `security` exposure <= 2.0 (S6),
# plus sysusers/tmpfiles/udev checks. Needs no built binary; 77 = skipped (no systemd-analyze).
add_test(NAME zstar_systemd_units
         COMMAND ${PROJECT_SOURCE_DIR}/systemd/check-units.sh ${PROJECT_BINARY_DIR})
set_tests_properties(zstar_systemd_units PROPERTIES LABELS unit SKIP_RETURN_CODE 77 TIMEOUT 60)

# Every C++ file is formatted as .clang-format says (tools/dev/check-format.sh --fix mends it).
add_test(NAME zstar_format COMMAND ${PROJECT_SOURCE_DIR}/tools/dev/check-format.sh)
set_tests_properties(zstar_format PROPERTIES LABELS unit TIMEOUT 120 SKIP_RETURN_CODE 77)

# The dependency-direction check of the configure step (cmake/ZstarDependencyRules.cmake) fails
# when a library breaks the rule: configure a copy of the tree that does.
add_test(NAME zstar_dependency_rules
         COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR} -B ${CMAKE_CURRENT_BINARY_DIR}/dependency-rules
                 -G Ninja -DZSTAR_BUILD_TESTS=OFF -DZSTAR_DEPENDENCY_RULES_SELFTEST=ON)
set_tests_properties(zstar_dependency_rules PROPERTIES LABELS unit TIMEOUT 120
  PASS_REGULAR_EXPRESSION "zstar_core links zstar::driver")

# What `./run.sh tsan` builds: the suites labelled `*_threads` and the programs they run; what
# `./run.sh asan` builds: every suite and the programs they run (not the benchmarks).
add_custom_target(zstar_threaded_tests DEPENDS ${ZSTAR_THREADED_SUITES})
# Every program prints the one version string (project(VERSION), zstar/version.hpp).
set(_zstar_programs zstard zstarctl zstar-fake zstar-dump zstar-replay)
foreach(program IN LISTS _zstar_programs)
  add_test(NAME zstar_version_${program} COMMAND ${program} --version)
  string(REPLACE "." "\\." _version_re "${PROJECT_VERSION}")
  set_tests_properties(zstar_version_${program} PROPERTIES LABELS unit TIMEOUT 30
    PASS_REGULAR_EXPRESSION "^${program} ${_version_re}")
endforeach()
get_property(_zstar_suites GLOBAL PROPERTY ZSTAR_TEST_SUITES)
add_custom_target(zstar_all_tests DEPENDS ${_zstar_suites} ${_zstar_programs})

# The suites of the sans-I/O libraries stay sans-I/O: no driver, no Asio, no I/O test support.
get_property(_zstar_sans_io_suites GLOBAL PROPERTY ZSTAR_SANS_IO_SUITES)
foreach(suite IN LISTS _zstar_sans_io_suites)
  get_target_property(_deps ${suite} LINK_LIBRARIES)
  foreach(dep IN LISTS _deps)
    if(dep MATCHES "^(zstar_test_support|zstar(::|_)(driver|daemon_lib|fake|ctl)|Boost::)")
      message(FATAL_ERROR "${suite} is a SANS_IO suite but links ${dep}: test the I/O in the "
                          "driver, daemon or integration suites (tests/CMakeLists.txt)")
    endif()
  endforeach()
endforeach()

if(ZSTAR_FUZZ)
  add_subdirectory(fuzz)
endif()
