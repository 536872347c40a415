#!/usr/bin/env bash
# One entry point for humans and CI: installs the Debian packages the project needs (as root,
# only those missing), configures, builds, then runs what was asked.
#
#   ./run.sh demo    zstard on its built-in fake receiver (simulated strokes) and a live
#                    `zstarctl watch` for 20 s (DURATION=seconds to change)
#   ./run.sh test    the whole test suite (unit, integration, replay, USB discovery, fuzz smoke)
#   ./run.sh asan    the suite again under AddressSanitizer + UndefinedBehaviorSanitizer
#   ./run.sh tsan    the suites where threads meet, again under ThreadSanitizer (the tests' fake
#                    sticks, clients and child processes run beside the daemon's loop)
#   ./run.sh build   dependencies and build only
set -euo pipefail
cd "$(dirname "$0")"

BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}

PACKAGES=(
    cmake ninja-build g++ pkg-config git ccache
    libboost-dev libeigen3-dev libusb-1.0-0-dev libspdlog-dev libfmt-dev
    libgtest-dev libgmock-dev nlohmann-json3-dev libcli11-dev
    libopenigtlink-dev openigtlink-examples # OpenIGTLink server; Debian's example client (tests)
    umockdev libumockdev-dev            # USB discovery tests (emulated sysfs/usbfs)
    clang libclang-rt-14-dev            # libFuzzer target
    python3 python3-numpy python3-scipy # cross-check against ../shared/sim (skipped if absent)
    systemd                             # systemd-analyze verify, systemd-socket-activate (tests)
)

deps() {
    local missing=()
    for p in "${PACKAGES[@]}"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    if [ ${#missing[@]} -gt 0 ]; then
        echo "run.sh: installing ${missing[*]}"
        if [ "$(id -u)" -ne 0 ]; then
            echo "run.sh: need root to install packages (or install them yourself)" >&2
            exit 1
        fi
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq --no-install-recommends "${missing[@]}"
    fi
}

# ccache: a rebuild of the same sources (another configuration's objects are not shared, but a
# second clone, CI after a developer's build, or the next run are) costs a lookup per file.
# CCACHE_BASEDIR makes the paths relative, so two clones share their entries.
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
launcher=()
if command -v ccache >/dev/null 2>&1; then
    launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi

# stage NAME COMMAND...: runs a stage and prints how long it took (CI keeps to its budget).
stage() {
    local name=$1 start=$SECONDS
    shift
    "$@"
    echo "run.sh: stage '$name' took $((SECONDS - start)) s"
}

configure_build() {
    local dir=$1
    shift
    cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}" "$@" >/dev/null
    cmake --build "$dir" -j "$JOBS" ${BUILD_TARGETS:+--target $BUILD_TARGETS}
}

fuzz_smoke() {
    # The frame, request and configuration parsers under libFuzzer (clang): seed corpus, then a
    # short run.
    # Only the fuzz targets (and the libraries the config target links) are built with clang; the
    # rest of the tree is tested by the gcc build.
    CXX=clang++ cmake -S . -B "$BUILD_DIR-fuzz" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        "${launcher[@]}" -DZSTAR_FUZZ=ON -DZSTAR_BUILD_TESTS=ON >/dev/null
    stage "fuzz build" cmake --build "$BUILD_DIR-fuzz" -j "$JOBS" --target zstar_framer_fuzz \
        zstar_requests_fuzz zstar_config_fuzz zstar_igtl_requests_fuzz
    # Each bounded run takes ZSTAR_FUZZ_SECONDS whatever the machine: run them side by side.
    stage "fuzz runs" ctest --test-dir "$BUILD_DIR-fuzz" -L fuzz --output-on-failure -j "$JOBS"
}

case "${1:-}" in
    demo)
        deps
        configure_build "$BUILD_DIR" -DZSTAR_WERROR=ON
        sock=$(mktemp -u /tmp/zstard-demo.XXXXXX.sock)
        "$BUILD_DIR/daemon/zstard" --simulate --socket "$sock" --log-level warn &
        daemon=$!
        trap 'kill "$daemon" 2>/dev/null; wait "$daemon" 2>/dev/null' EXIT
        for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
        echo "run.sh: zstard --simulate is serving $sock; zstarctl watch for ${DURATION:-20} s"
        timeout --foreground "${DURATION:-20}" "$BUILD_DIR/ctl/zstarctl" watch --socket "$sock" || [ $? -eq 124 ]
        ;;
    test)
        stage "packages" deps
        stage "build" configure_build "$BUILD_DIR" -DZSTAR_WERROR=ON
        stage "tests" ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$JOBS" -LE fuzz
        fuzz_smoke
        ;;
    asan)
        stage "packages" deps
        # No -Werror here: GCC warns differently with sanitizer instrumentation.
        stage "asan build" configure_build "$BUILD_DIR-asan" -DZSTAR_SANITIZE=address,undefined
        ASAN_OPTIONS=halt_on_error=1:detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
            stage "asan tests" ctest --test-dir "$BUILD_DIR-asan" --output-on-failure -j "$JOBS" -LE fuzz
        ;;
    tsan)
        stage "packages" deps
        # Only the suites where threads meet (labels `*_threads`, tests/CMakeLists.txt).
        BUILD_TARGETS=zstar_threaded_tests stage "tsan build" configure_build "$BUILD_DIR-tsan" \
            -DZSTAR_SANITIZE=thread
        TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 \
            stage "tsan tests" ctest --test-dir "$BUILD_DIR-tsan" --output-on-failure -j "$JOBS" -L threads
        ;;
    build)
        deps
        configure_build "$BUILD_DIR" -DZSTAR_WERROR=ON
        ;;
    *)
        sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
        exit 2
        ;;
esac
