#!/usr/bin/env python3
"""zstard's footprint at 1 sensor: system calls per radio frame and memory (README "Benchmarks").

Starts build/fake/zstar-fake (real-time pacing, one frame every 33.3 ms) and build/daemon/zstard on
its pty, connects N clients that send ?WATCH={"enable":true}; and read everything (as
`socat - UNIX-CONNECT:...` would), then:
  - `strace -c -f -p PID` for --strace-seconds: every system call, counted;
  - `strace -f -e trace=epoll_wait,read,timerfd_settime,epoll_ctl` for 3 s: the pattern per frame
    (epoll_wait that block vs those that only poll, reads that return data vs EAGAIN);
  - VmRSS, RssAnon, RssFile (/proc/PID/status) and Pss (/proc/PID/smaps_rollup) at --rss-at
    seconds after the start (the pipeline's history fills in the first 70 s).
Needs strace (ptrace allowed) for the first two. Run from the repository or pass --build.
"""

import argparse
import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time


def status(pid):
    fields = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("VmRSS", "RssAnon", "RssFile"):
                fields[key] = int(value.split()[0])
    with open(f"/proc/{pid}/smaps_rollup") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key == "Pss":
                fields[key] = int(value.split()[0])
    return fields


def watchers(path, count, stop):
    sel = selectors.DefaultSelector()
    for _ in range(count):
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.connect(path)
        s.sendall(b'?WATCH={"enable":true};\n')
        sel.register(s, selectors.EVENT_READ)
    while not stop.is_set():
        for key, _ in sel.select(timeout=0.2):
            if not key.fileobj.recv(65536):
                return


def strace(args, seconds):
    proc = subprocess.Popen(["strace"] + args, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(seconds)
    proc.send_signal(signal.SIGINT)
    proc.wait()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default="build", help="build directory (default: build)")
    p.add_argument("--zstard", help="zstard to measure (default: BUILD/daemon/zstard)")
    p.add_argument("--clients", type=int, default=1)
    p.add_argument("--strace-at", type=float, default=15, help="seconds after the start")
    p.add_argument("--strace-seconds", type=float, default=10)
    p.add_argument("--rss-at", type=float, nargs="*", default=[30, 150])
    a = p.parse_args()
    zstard = a.zstard or os.path.join(a.build, "daemon", "zstard")
    work = tempfile.mkdtemp(prefix="zstar-footprint-")
    sock = os.path.join(work, "zstard.sock")
    fake = subprocess.Popen([os.path.join(a.build, "fake", "zstar-fake"), "--realtime"],
                            stdout=subprocess.PIPE, text=True)
    device = fake.stdout.readline().strip().split(" -> ")[-1]
    daemon = subprocess.Popen([zstard, "--device", device, "--socket", sock],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    start = time.monotonic()
    while not os.path.exists(sock):
        time.sleep(0.05)
    stop = threading.Event()
    clients = threading.Thread(target=watchers, args=(sock, a.clients, stop), daemon=True)
    clients.start()
    try:
        time.sleep(max(0.0, a.strace_at - (time.monotonic() - start)))
        counts = os.path.join(work, "counts.txt")
        trace = os.path.join(work, "trace.txt")
        strace(["-c", "-f", "-p", str(daemon.pid), "-o", counts], a.strace_seconds)
        strace(["-f", "-e", "trace=epoll_wait,read,timerfd_settime,epoll_ctl", "-p",
                str(daemon.pid), "-o", trace], 3)
        calls = {}
        with open(counts) as f:
            for line in f:
                cols = line.split()
                if len(cols) >= 5 and cols[0][0].isdigit() and cols[-1] != "total":
                    calls[cols[-1]] = (int(cols[3]), int(cols[4]) if len(cols) == 6 else 0)
        with open(trace) as f:
            lines = f.read().splitlines()
        frames = sum(1 for l in lines if re.search(r'read\(\d+, "\[', l)) or 1
        pattern = {
            "epoll_wait (blocking)": sum(1 for l in lines if "epoll_wait(" in l and ", -1)" in l),
            "epoll_wait (poll, 0 ms)": sum(1 for l in lines if "epoll_wait(" in l and ", 0)" in l),
            "read with data": sum(1 for l in lines if " read(" in l and "EAGAIN" not in l),
            "read EAGAIN": sum(1 for l in lines if " read(" in l and "EAGAIN" in l),
            "timerfd_settime": sum(1 for l in lines if "timerfd_settime(" in l),
            "epoll_ctl": sum(1 for l in lines if "epoll_ctl(" in l),
        }
        print(f"zstard {zstard}, 1 sensor, {a.clients} client(s)")
        total = sum(n for n, _ in calls.values())
        print(f"system calls in {a.strace_seconds:g} s: {total} "
              + ", ".join(f"{k} {n}" + (f" ({e} errors)" if e else "")
                          for k, (n, e) in sorted(calls.items(), key=lambda kv: -kv[1][0])))
        print(f"per radio frame ({frames} frames in 3 s): "
              + ", ".join(f"{k} {v / frames:.2f}" for k, v in pattern.items()))
        for at in a.rss_at:
            time.sleep(max(0.0, at - (time.monotonic() - start)))
            s = status(daemon.pid)
            print(f"at {at:g} s: VmRSS {s['VmRSS'] / 1024:.1f} MiB (anon {s['RssAnon'] / 1024:.2f},"
                  f" file {s['RssFile'] / 1024:.2f}), Pss {s['Pss'] / 1024:.1f} MiB")
    finally:
        stop.set()
        daemon.terminate()
        daemon.wait()
        fake.terminate()
        fake.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
