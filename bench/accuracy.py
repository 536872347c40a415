#!/usr/bin/python3
"""Accuracy benchmark: zstar-replay over recorded datasets, scored against their ground truth.

usage: bench/accuracy.py [--build DIR] [--shared DIR] [--sets replica,full,faults,mode16]
                         [--methods default,thesis] [--data DIR ...] [--no-agreement] [--json]

For every set (a folder of *.raw + *.truth.json) and method, runs `zstar-replay --no-path` on each
recording and scores the STROKE lines with shared/sim/score.py (distance-error RMS, mean, p95,
max, share under 1 cm, missed and spurious strokes). Then checks that the `thesis` method agrees
with the reference implementation (shared/sim/ref_replay.py --method thesis-causal): the share of
replica strokes whose displacement differs by less than 2 mm. Needs python3 with numpy/scipy for
the shared tools. Deterministic: the same build gives the same table.
"""
import argparse
import glob
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def replay(exe, raw, method, mode16):
    cmd = [exe, "--no-path", "--method", method, raw]
    if mode16:
        cmd.insert(1, "--mode16")
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def strokes(ndjson):
    out = []
    for line in ndjson.splitlines():
        if line.startswith("{"):
            m = json.loads(line)
            if m.get("class") == "STROKE":
                out.append(m)
    return out


def score(shared, pairs):
    cmd = [sys.executable, os.path.join(shared, "sim", "score.py")]
    for truth, out in pairs:
        cmd += [truth, out]
    cmd.append("--json")
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def agreement(exe, shared, files):
    """Share of strokes where our thesis method and the reference differ by < 2 mm."""
    ref_tool = os.path.join(shared, "sim", "ref_replay.py")
    diffs = []
    for raw in files:
        ours = strokes(replay(exe, raw, "thesis", False))
        ref = strokes(subprocess.run([sys.executable, ref_tool, raw, "--method", "thesis-causal"],
                                     check=True, capture_output=True, text=True).stdout)
        for r in ref:
            best, best_ov = None, 0.0
            for o in ours:
                ov = min(r["t_end"], o["t_end"]) - max(r["t_start"], o["t_start"])
                if ov > best_ov:
                    best, best_ov = o, ov
            if best is None:
                diffs.append(float("inf"))
                continue
            d = [a - b for a, b in zip(best["displacement"], r["displacement"])]
            diffs.append(math.sqrt(sum(x * x for x in d)))
    within = sum(1 for d in diffs if d < 0.002)
    finite = sorted(d for d in diffs if math.isfinite(d))
    p95 = finite[int(0.95 * (len(finite) - 1))] if finite else float("nan")
    return dict(strokes=len(diffs), within_2mm=within / max(1, len(diffs)), p95_mm=p95 * 1000)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--shared", default=os.path.join(ROOT, "..", "shared"))
    ap.add_argument("--sets", default="replica,full,faults,mode16")
    ap.add_argument("--methods", default="default,thesis")
    ap.add_argument("--data", action="append", default=[], help="extra dataset folders (name = folder)")
    ap.add_argument("--no-agreement", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    exe = os.path.join(a.build, "daemon", "zstar-replay")
    if not os.access(exe, os.X_OK):
        sys.exit("accuracy.py: %s not found: build first (./run.sh build)" % exe)
    folders = [os.path.join(a.shared, "datasets", s) for s in a.sets.split(",") if s] + a.data
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for folder in folders:
            name = os.path.basename(os.path.normpath(folder))
            files = sorted(glob.glob(os.path.join(folder, "*.raw")))
            if not files:
                print("accuracy.py: no recordings in %s, skipped" % folder, file=sys.stderr)
                continue
            for method in a.methods.split(","):
                pairs = []
                for raw in files:
                    out = os.path.join(tmp, "%s-%s-%s.ndjson" % (name, method, os.path.basename(raw)))
                    with open(out, "w") as f:
                        f.write(replay(exe, raw, method, "mode16" in name))
                    pairs.append((raw[:-4] + ".truth.json", out))
                results[(name, method)] = score(a.shared, pairs)
        agree = None
        replica = sorted(glob.glob(os.path.join(a.shared, "datasets", "replica", "*.raw")))
        if not a.no_agreement and replica:
            agree = agreement(exe, a.shared, replica)
    if a.json:
        print(json.dumps(dict(results={"%s/%s" % k: v for k, v in results.items()}, thesis_agreement=agree)))
        return
    print("%-10s %-8s %6s %6s %6s %6s %6s %6s %6s %6s" %
          ("set", "method", "n", "rms", "mean", "p95", "max", "<1cm", "missed", "spur"))
    for (name, method), r in results.items():
        print("%-10s %-8s %6d %6.3f %6.3f %6.3f %6.3f %5.1f%% %6d %6d" %
              (name, method, r["strokes"], r.get("rms_cm", float("nan")), r.get("mean_cm", float("nan")),
               r.get("p95_cm", float("nan")), r.get("max_cm", float("nan")), 100 * r.get("under_1cm", 0),
               r["missed"], r["spurious"]))
    print("(distance error in cm)")
    for name in sorted({k[0] for k in results}):
        d, t = results.get((name, "default")), results.get((name, "thesis"))
        if d and t and t.get("rms_cm"):
            print("%-10s default / thesis RMS = %.2f" % (name, d["rms_cm"] / t["rms_cm"]))
    if agree:
        print("thesis vs reference (thesis-causal) on replica: %d strokes, %.1f%% within 2 mm, p95 %.3f mm" %
              (agree["strokes"], 100 * agree["within_2mm"], agree["p95_mm"]))


if __name__ == "__main__":
    main()
