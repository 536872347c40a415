#!/usr/bin/env bash
# One entry point for humans and CI: installs the Debian packages the project needs (as root,
# only those missing), configures, builds, then runs what was asked.
#
#   ./run.sh demo    zstard on its built-in fake receiver (simulated strokes) and a live
#                    `zstarctl watch` for 20 s (DURATION=seconds to change)
#   ./run.sh test    the whole test suite (unit, integration, replay, USB discovery, house rules)
#   ./run.sh asan    the suite again under AddressSanitizer + UndefinedBehaviorSanitizer (clang),
#                    and the libFuzzer smoke runs (seed corpora, then a short bounded run each)
#   ./run.sh tsan    the suites where threads meet, again under ThreadSanitizer (the tests' fake
#                    sticks, clients and child processes run beside the daemon's loop)
#   ./run.sh soak    zstard for 2 minutes under client churn, replugs and request floods, with
#                    pass thresholds (SOAK_SECONDS=seconds to change)
#   ./run.sh tidy    clang-tidy (.clang-tidy) on the sources changed since origin/main (on it:
#                    the last commit), at most TIDY_MAX_FILES=16 of them; fails on any finding
#                    (TIDY_ALL=1: every source, about 5 1/2 minutes on 2 cores)
#   ./run.sh build   dependencies and build only
set -euo pipefail
cd "$(dirname "$0")"

JOBS=${JOBS:-$(nproc)}

PACKAGES=(
    cmake ninja-build g++ pkg-config git ccache
    libboost-dev libeigen3-dev libusb-1.0-0-dev libspdlog-dev libfmt-dev
    libgtest-dev libgmock-dev nlohmann-json3-dev libcli11-dev
    libopenigtlink-dev openigtlink-examples # OpenIGTLink server; Debian's example client (tests)
    umockdev libumockdev-dev            # USB discovery tests (emulated sysfs/usbfs)
    clang libclang-rt-14-dev            # the ASan build and the libFuzzer targets
    clang-format                        # the formatting check (tools/dev/check-format.sh)
    clang-tidy                          # the lint job (./run.sh tidy, tools/dev/check-tidy.sh)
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

# The presets of CMakePresets.json are the one place where build directories, build types, flags,
# targets and test filters are set; run.sh adds only ccache and the job count.
configure_build() {
    cmake --preset "$1" "${launcher[@]}" >/dev/null
    cmake --build --preset "$1" -j "$JOBS"
}

configure_only() {
    cmake --preset "$1" "${launcher[@]}" >/dev/null
}

run_tests() {
    ctest --preset "$1" -j "$JOBS"
}

case "${1:-}" in
    demo)
        deps
        configure_build dev
        sock=$(mktemp -u /tmp/zstard-demo.XXXXXX.sock)
        build/daemon/zstard --simulate --socket "$sock" --log-level warn &
        daemon=$!
        trap 'kill "$daemon" 2>/dev/null; wait "$daemon" 2>/dev/null' EXIT
        for _ in $(seq 50); do [ -S "$sock" ] && break; sleep 0.1; done
        echo "run.sh: zstard --simulate is serving $sock; zstarctl watch for ${DURATION:-20} s"
        timeout --foreground "${DURATION:-20}" build/ctl/zstarctl watch --socket "$sock" || [ $? -eq 124 ]
        ;;
    test)
        stage "packages" deps
        stage "build" configure_build dev
        stage "tests" run_tests dev
        ;;
    asan)
        stage "packages" deps
        # Every suite and the programs it runs, at -Og, with clang (gcc builds everything in
        # `test`), and in the same build the libFuzzer targets (clang only, so no build of their
        # own) of the parsers of hostile input: receiver bytes, client requests, configuration
        # files, OpenIGTLink requests, captures, the whole receive chain, the client library's
        # decoder and the self-calibration file. No -Werror: warnings differ between compilers.
        stage "asan build" configure_build asan
        stage "asan tests" run_tests asan
        # Each fuzzer's seed corpus, then a bounded run of ZSTAR_FUZZ_SECONDS whatever the
        # machine: after the suites (a fuzzer takes a whole core, which the suites' real-time
        # tests must not share), two side by side.
        stage "fuzz runs" run_tests asan-fuzz
        ;;
    tsan)
        stage "packages" deps
        # Only the suites where threads meet (labels `*_threads`, tests/CMakeLists.txt).
        stage "tsan build" configure_build tsan
        stage "tsan tests" run_tests tsan
        ;;
    soak)
        # zstard for 2 minutes under churn, replugs and issue 9's STATUS attack, with pass
        # thresholds (README "Benchmarks"); after `test` (it uses build/).
        stage "packages" deps
        stage "soak build" configure_build dev
        (cd build && stage "soak" bench/zstar-soak --duration "${SOAK_SECONDS:-120}" \
            --report-every 30 --replug-every 30 --attack-every 50)
        ;;
    tidy)
        # Needs only the configure step (compile_commands.json, the generated version header);
        # after `test` it reuses build/. The changed files only: the whole tree does not fit CI.
        stage "packages" deps
        stage "tidy configure" configure_only dev
        if [ -n "${TIDY_ALL:-}" ]; then
            stage "tidy" env JOBS="$JOBS" tools/dev/check-tidy.sh --all
        else
            stage "tidy" env JOBS="$JOBS" TIDY_MAX_FILES="${TIDY_MAX_FILES:-16}" \
                tools/dev/check-tidy.sh
        fi
        ;;
    build)
        deps
        configure_build dev
        ;;
    *)
        awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"  # the header
        exit 2
        ;;
esac
