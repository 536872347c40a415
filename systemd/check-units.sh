#!/usr/bin/env bash
# Checks the systemd integration without installing anything (docs/reliability.md S6):
#   1. systemd-analyze verify on zstard.service + zstard.socket, with the pty-CI drop-in, with
#      the socket-activated OpenIGTLink drop-in (zstard-igtl.conf) plus zstard-igtl.socket, and
#      with the direct-network drop-in (zstard-igtl-network.conf): any output at all is a
#      failure (verify prints warnings but still exits 0);
#   2. systemd-analyze security --offline=true zstard.service: plain, with zstard-igtl.conf and
#      with zstard-igtl-network.conf. Prints each exposure; every one fails above
#      ZSTAR_SECURITY_THRESHOLD (default 2.0), and the plain unit and the socket-activated
#      drop-in also fail at or above ZSTAR_SAFE_THRESHOLD (default 1.0: systemd 252's "SAFE"
#      band) or if the drop-in changes the plain unit's exposure at all;
#   3. sysusers.d and tmpfiles.d snippets applied to a scratch root (--root), when run as root;
#   4. a lexical check of the udev rule (udevadm verify when this systemd has it).
#
# Usage: systemd/check-units.sh [BUILD_DIR]
#   BUILD_DIR: a configured build tree; its systemd/zstard.service (made by configure_file) is
#   checked. Without it, the unit is generated from zstard.service.in here.
# ExecStart= is pointed at a stub executable in a scratch directory, because verify requires the
# binary to exist and the daemon need not be built (or installed) yet.
# Exit codes: 0 pass, 1 failure, 77 skipped (systemd-analyze missing).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
build=${1:-}
threshold=${ZSTAR_SECURITY_THRESHOLD:-2.0}
safe_threshold=${ZSTAR_SAFE_THRESHOLD:-1.0}

if ! command -v systemd-analyze >/dev/null 2>&1; then
    echo "SKIP: systemd-analyze not found (apt-get install systemd)"
    exit 77
fi

work=$(mktemp -d "${TMPDIR:-/tmp}/zstard-units.XXXXXX")
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/units" "$work/bin"
printf '#!/bin/sh\nexit 0\n' >"$work/bin/zstard"
chmod 0755 "$work/bin/zstard"

if [ -n "$build" ] && [ -f "$build/systemd/zstard.service" ]; then
    src_service="$build/systemd/zstard.service"
else
    [ -n "$build" ] && echo "note: $build/systemd/zstard.service not found; using zstard.service.in"
    src_service="$work/zstard.service.generated"
    sed -e 's|@CMAKE_INSTALL_FULL_BINDIR@|/usr/bin|g' \
        -e 's|@ZSTARD_FULL_DOCDIR@|/usr/share/doc/zstard|g' \
        "$here/zstard.service.in" >"$src_service"
fi
if grep -n '@[A-Z_]*@' "$src_service"; then
    echo "FAIL: unsubstituted @VARIABLES@ in $src_service"
    exit 1
fi

# Same unit, ExecStart= binary replaced by the stub (arguments kept).
sed -E "s#^(ExecStart=[-@:+!]*)[^ ]*/zstard( |\$)#\1$work/bin/zstard\2#" \
    "$src_service" >"$work/units/zstard.service"
grep -q "^ExecStart=$work/bin/zstard " "$work/units/zstard.service" || {
    echo "FAIL: could not find ExecStart=.../zstard in $src_service"
    exit 1
}
cp "$here/zstard.socket" "$work/units/zstard.socket"
cp "$here/zstard-igtl.socket" "$work/units/zstard-igtl.socket"

failures=0
fail() {
    echo "FAIL: $*"
    failures=$((failures + 1))
}

# verify: --man=no so missing man pages (minimal images) are not reported; the service and
# socket are loaded from the scratch directory, other units (modprobe@.service, targets) from
# the host.
run_verify() {
    local label=$1
    shift
    local out rc=0
    out=$(cd "$work/units" && systemd-analyze verify --man=no "$@" 2>&1) || rc=$?
    if [ "$rc" -ne 0 ] || [ -n "$out" ]; then
        fail "systemd-analyze verify ($label), rc=$rc:"
        printf '%s\n' "$out" | sed 's/^/    /'
    else
        echo "ok: systemd-analyze verify ($label): no warnings"
    fi
}
run_verify "zstard.service zstard.socket" zstard.service zstard.socket

# The test-only drop-in for pty CI must also verify cleanly.
mkdir -p "$work/units/zstard.service.d"
cp "$here/zstard-pty-ci.conf" "$work/units/zstard.service.d/50-pty-ci.conf"
run_verify "with pty-ci drop-in" zstard.service zstard.socket
rm -rf "$work/units/zstard.service.d"

# The opt-in OpenIGTLink drop-ins must verify cleanly too: the socket-activated one with both
# sockets (zstard-igtl.socket passes the TCP fd "igtl"), and the direct-network alternative.
with_dropin() {
    rm -rf "$work/units/zstard.service.d"
    mkdir -p "$work/units/zstard.service.d"
    cp "$here/$1" "$work/units/zstard.service.d/igtl.conf"
}
with_dropin zstard-igtl.conf
run_verify "with igtl drop-in (socket activation)" zstard.service zstard.socket zstard-igtl.socket
with_dropin zstard-igtl-network.conf
run_verify "with igtl-network drop-in" zstard.service zstard.socket
rm -rf "$work/units/zstard.service.d"

# What the daemon and the sandbox rely on, lexically: the fd name it picks, one listener (no
# per-connection instances), the socket's own loopback filter, and a service drop-in that leaves
# the network sandbox alone (the exposure check below catches it too, this names the line).
for needle in FileDescriptorName=igtl Service=zstard.service Accept=no NoDelay=yes \
    IPAddressDeny=any IPAddressAllow=localhost; do
    grep -qx "$needle" "$here/zstard-igtl.socket" || fail "zstard-igtl.socket lacks $needle"
done
if weak=$(grep -nE '^[[:space:]]*(PrivateNetwork|RestrictAddressFamilies|IPAddress(Allow|Deny))[[:space:]]*=' \
    "$here/zstard-igtl.conf"); then
    fail "zstard-igtl.conf must not change the network sandbox: $weak"
else
    echo "ok: zstard-igtl.socket settings; zstard-igtl.conf leaves the network sandbox alone"
fi

# security: offline (no running manager needed); the ✗ lines, then the exposure. Sets $score.
# run_security LABEL SAFE: SAFE=yes also fails at or above $safe_threshold.
run_security() {
    local label=$1 safe=$2
    local sec_out limits
    score=
    sec_out=$(cd "$work/units" && systemd-analyze security --offline=true zstard.service 2>&1) || true
    score=$(printf '%s\n' "$sec_out" | sed -n 's/.*Overall exposure level for zstard.service: \([0-9.]*\).*/\1/p')
    if [ -z "$score" ]; then
        fail "systemd-analyze security ($label) printed no exposure level:"
        printf '%s\n' "$sec_out" | sed 's/^/    /'
        return
    fi
    printf '%s\n' "$sec_out" | grep -E '^✗' | sed 's/^/    /' || true
    limits="threshold $threshold"
    [ "$safe" = yes ] && limits="$limits, SAFE below $safe_threshold"
    echo "exposure: $label $score ($limits)"
    if awk -v s="$score" -v t="$threshold" 'BEGIN { exit !(s > t) }'; then
        fail "exposure ($label) $score is above $threshold"
    fi
    if [ "$safe" = yes ] && awk -v s="$score" -v t="$safe_threshold" 'BEGIN { exit !(s >= t) }'; then
        fail "exposure ($label) $score is not SAFE (>= $safe_threshold)"
    fi
}
# The production unit as installed.
rm -rf "$work/units/zstard.service.d"
run_security "zstard.service" yes
plain_score=$score
# Socket activation (zstard-igtl.socket + zstard-igtl.conf): the sandbox must be unchanged.
with_dropin zstard-igtl.conf
run_security "zstard.service + igtl drop-in (socket activation)" yes
if [ -n "$score" ] && [ -n "$plain_score" ] && [ "$score" != "$plain_score" ]; then
    fail "zstard-igtl.conf changes the exposure ($plain_score -> $score): it must not touch the sandbox"
fi
# The direct-network alternative (host network, AF_INET/AF_INET6, localhost): "OK" is accepted.
with_dropin zstard-igtl-network.conf
run_security "zstard.service + igtl-network drop-in" no
rm -rf "$work/units/zstard.service.d"

# sysusers.d / tmpfiles.d into a scratch root (chown needs root).
if [ "$(id -u)" -eq 0 ] && command -v systemd-sysusers >/dev/null && command -v systemd-tmpfiles >/dev/null; then
    root="$work/root"
    mkdir -p "$root/etc"
    if ! out=$(systemd-sysusers --root="$root" "$here/zstard.sysusers.conf" 2>&1); then
        fail "systemd-sysusers:"
        printf '%s\n' "$out" | sed 's/^/    /'
    elif ! grep -q '^zstard:' "$root/etc/passwd" || ! grep -q '^zstar:' "$root/etc/group" ||
        ! grep -Eq '^zstar-dev:[^:]*:[0-9]+:(.*,)?zstard(,|$)' "$root/etc/group"; then
        fail "sysusers did not create zstard, zstar and zstar-dev (with member zstard)"
    else
        echo "ok: systemd-sysusers (zstard in zstar-dev; groups zstar, zstar-dev)"
    fi
    if ! out=$(systemd-tmpfiles --root="$root" --create "$here/zstard.tmpfiles.conf" 2>&1) ||
        [ -n "$out" ]; then
        fail "systemd-tmpfiles:"
        printf '%s\n' "$out" | sed 's/^/    /'
    elif uid=$(awk -F: '$1 == "zstard" { print $3 }' "$root/etc/passwd") &&
        [ "$(stat -c '%a %u' "$root/var/lib/zstard" 2>&1)" != "750 $uid" ]; then
        fail "systemd-tmpfiles: /var/lib/zstard is $(stat -c '%a %u' "$root/var/lib/zstard" 2>&1), want 750 $uid"
    else
        echo "ok: systemd-tmpfiles --create (/etc/zstard, /var/lib/zstard)"
    fi
else
    echo "note: not root; sysusers.d/tmpfiles.d not applied"
fi

# udev rule: udevadm verify (systemd >= 254) when present, else a lexical check of each rule:
# KEY[{attr}] op "value" pairs separated by commas, continuation lines joined.
rules="$here/70-zstar3.rules"
if command -v udevadm >/dev/null && udevadm verify --help >/dev/null 2>&1; then
    if out=$(udevadm verify "$rules" 2>&1); then
        echo "ok: udevadm verify"
    else
        fail "udevadm verify:"
        printf '%s\n' "$out" | sed 's/^/    /'
    fi
elif ! awk '
    function check(l) {
        gsub(/^[ \t]+|[ \t]+$/, "", l)
        if (l == "" || l ~ /^#/) return
        n = split(l, parts, /", */)
        for (i = 1; i <= n; i++) {
            p = parts[i]
            if (p == "") continue
            if (p !~ /^[A-Z_]+(\{[A-Za-z0-9_]+\})?(==|!=|\+=|-=|:=|=)"[^"]*"?$/) {
                printf "%s:%d: bad rule fragment: %s\n", FILENAME, start, p
                bad = 1
            }
        }
    }
    { if (buf == "") start = FNR
      if ($0 ~ /\\$/) { buf = buf substr($0, 1, length($0) - 1); next }
      check(buf $0); buf = "" }
    END { exit bad }' "$rules"; then
    fail "udev rule lexical check"
else
    echo "ok: udev rule lexical check"
fi
for needle in 'ACTION=="remove", GOTO="zstar3_end"' 'ENV{ID_MM_DEVICE_IGNORE}="1"' \
    'GROUP="zstar-dev"' 'MODE="0660"' 'SYMLINK+="zstar3"' 'LABEL="zstar3_end"'; do
    grep -qF "$needle" "$rules" || fail "udev rule lacks $needle"
done

if [ "$failures" -ne 0 ]; then
    echo "check-units: $failures failure(s)"
    exit 1
fi
echo "check-units: all checks passed"
