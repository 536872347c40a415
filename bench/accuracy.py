#!/usr/bin/python3
"""Accuracy benchmark: zstar-replay over recorded datasets, scored against their ground truth.

usage: bench/accuracy.py [--build DIR] [--shared DIR] [--sets replica,full,faults,mode16]
                         [--methods default,thesis] [--data DIR ...] [--no-agreement] [--json]
                         [--svg FILE] [--self-calibration off,report,apply]

For every set (a folder of *.raw + *.truth.json) and method, runs `zstar-replay --no-path` on each
recording and scores the STROKE lines with shared/sim/score.py (distance-error RMS, mean, p95,
max, share under 1 cm, missed and spurious strokes). Then checks that the `thesis` method agrees
with the reference implementation (shared/sim/ref_replay.py --method thesis-causal): the share of
replica strokes whose displacement differs by less than 2 mm. Needs python3 with numpy/scipy for
the shared tools. Deterministic: the same build gives the same table.

Calibration of the STROKE `uncertainty` (the predicted 1-sigma error of `distance`), per set and
method, from the strokes matched to the truth as score.py matches them: the share with
|error| <= uncertainty (`in1s`, a Gaussian gives 0.68) and <= 2 x uncertainty (`in2s`, 0.95), the
Spearman rank correlation of uncertainty and |error| (`rho`), and the median uncertainty over the
set's RMS error (`med/rms`); for the STROKE `covariance`, the share of endpoint errors (reported
minus true dx, dy) inside its 1- and 2-sigma ellipse (`in1e`, `in2e`; a Gaussian gives 0.39 and
0.86). `--svg` (default BUILD/accuracy-reliability.svg) writes a reliability
diagram: strokes binned by predicted sigma, the bin's mean sigma against its observed RMS error.

`--self-calibration MODES` (comma-separated off, report, apply) runs every set once per mode, with
a configuration file that sets `[calibration] self_calibration` (default: no file, the build's
default setting), and then compares the modes stroke by stroke: how many strokes each mode
changed against the first, and the RMS error of those strokes in each mode (the strokes after
self-calibration engaged). Held-out recordings with large reorientation between strokes:
build/bench/zstar-simulate --out DIR --reorient-deg 40 --rest-s 0.8 1.6, then --data DIR.
"""
import argparse
import glob
import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def replay(exe, raw, method, mode16, config=None):
    cmd = [exe, "--no-path", "--method", method, raw]
    if mode16:
        cmd.insert(1, "--mode16")
    if config:
        cmd[1:1] = ["--config", config]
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


def load_sim_module(shared, name):
    """shared/sim/NAME.py as a module (score.py's matching of reports to truth strokes; the
    simulator and the stick encoder for error_budget.py). Its folder goes on sys.path: the
    shared tools import one another."""
    folder = os.path.join(shared, "sim")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(name, os.path.join(folder, name + ".py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def load_score(shared):
    return load_sim_module(shared, "score")


def mahalanobis2(cov, ex, ey):
    """e^T C^-1 e of the horizontal endpoint error e under the STROKE covariance [xx, xy, yy]
    (None without a usable one)."""
    if not (isinstance(cov, list) and len(cov) == 3):
        return None
    xx, xy, yy = cov
    det = xx * yy - xy * xy
    if not det > 0:
        return None
    return (yy * ex * ex - 2 * xy * ex * ey + xx * ey * ey) / det


def matched_errors(score_mod, pairs):
    """(uncertainty m, |distance error| m, squared Mahalanobis distance of the endpoint error or
    None) of every matched stroke that has an uncertainty."""
    out = []
    for truth, ndjson in pairs:
        reports = score_mod.load_reports(ndjson)
        matched, _ = score_mod.match(json.load(open(truth))["strokes"], reports)
        for tr, r in matched:
            if r is not None and isinstance(r.get("uncertainty"), (int, float)):
                d = r["displacement"]
                d2 = mahalanobis2(r.get("covariance"), d[0] - tr["dx"], d[1] - tr["dy"])
                out.append((float(r["uncertainty"]), abs(math.hypot(d[0], d[1]) - tr["distance"]), d2))
    return out


def stroke_errors(score_mod, pairs):
    """Per truth stroke, in order: (reported displacement or None, |distance error| m or None)."""
    out = []
    for truth, ndjson in pairs:
        reports = score_mod.load_reports(ndjson)
        matched, _ = score_mod.match(json.load(open(truth))["strokes"], reports)
        for tr, r in matched:
            if r is None:
                out.append((None, None))
            else:
                d = r["displacement"]
                out.append((tuple(d), abs(math.hypot(d[0], d[1]) - tr["distance"])))
    return out


def compare_modes(errors, modes):
    """Strokes that a mode changed against the first mode, and their RMS error in both."""
    rows = []
    for (name, method) in sorted({(k[0], k[1]) for k in errors}):
        first = errors.get((name, method, modes[0]))
        for mode in modes[1:]:
            other = errors.get((name, method, mode))
            if first is None or other is None:
                continue
            changed = [(a[1], b[1]) for a, b in zip(first, other)
                       if a[0] != b[0] and a[1] is not None and b[1] is not None]
            rms = lambda xs: math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else float("nan")
            rows.append(dict(set=name, method=method, base=modes[0], mode=mode, strokes=len(first),
                             changed=len(changed), rms_base_cm=100 * rms([c[0] for c in changed]),
                             rms_mode_cm=100 * rms([c[1] for c in changed]),
                             worse=sum(1 for c in changed if c[1] > c[0] + 1e-12)))
    return rows


def ranks(xs):
    order = sorted(range(len(xs)), key=lambda i: xs[i])
    r = [0.0] * len(xs)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and xs[order[j + 1]] == xs[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2.0
        i = j + 1
    return r


def spearman(a, b):
    if len(a) < 3:
        return float("nan")
    ra, rb = ranks(a), ranks(b)
    ma, mb = sum(ra) / len(ra), sum(rb) / len(rb)
    cov = sum((x - ma) * (y - mb) for x, y in zip(ra, rb))
    va = sum((x - ma) ** 2 for x in ra)
    vb = sum((y - mb) ** 2 for y in rb)
    return cov / math.sqrt(va * vb) if va > 0 and vb > 0 else float("nan")


def calibration(ue):
    """Calibration figures of (uncertainty, |error|) pairs, and reliability bins."""
    if not ue:
        return None
    u = [x[0] for x in ue]
    e = [x[1] for x in ue]
    d2 = [x[2] for x in ue if x[2] is not None]
    rms = math.sqrt(sum(x * x for x in e) / len(e))
    med = sorted(u)[len(u) // 2] if len(u) % 2 else sum(sorted(u)[len(u) // 2 - 1:len(u) // 2 + 1]) / 2
    srt = sorted(ue)
    nbins = max(1, min(8, len(srt) // 12))
    bins = []
    for b in range(nbins):
        part = srt[b * len(srt) // nbins:(b + 1) * len(srt) // nbins]  # by uncertainty
        bins.append((sum(p[0] for p in part) / len(part),
                     math.sqrt(sum(p[1] ** 2 for p in part) / len(part)), len(part)))
    return dict(n=len(ue), rms_cm=100 * rms, in1s=sum(1 for a, s in zip(e, u) if a <= s) / len(e),
                in2s=sum(1 for a, s in zip(e, u) if a <= 2 * s) / len(e), rho=spearman(u, e),
                med_over_rms=med / rms if rms > 0 else float("nan"), median_unc_cm=100 * med,
                in1e=sum(1 for x in d2 if x <= 1) / len(d2) if d2 else float("nan"),
                in2e=sum(1 for x in d2 if x <= 4) / len(d2) if d2 else float("nan"),
                bins=bins)


def reliability_svg(path, cal):
    """A plain SVG: one panel per method, predicted sigma (x) against observed RMS error (y), in
    cm, log-log, one polyline per set, the diagonal for perfect calibration."""
    methods = sorted({m for (_, m) in cal})
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
               "#17becf"]
    sets = sorted({n for (n, _) in cal})
    w, h, pad = 420, 380, 50
    lo, hi = 0.02, 20.0  # cm
    lx = lambda v: pad + (math.log10(max(lo, min(hi, v))) - math.log10(lo)) / (
        math.log10(hi) - math.log10(lo)) * (w - 2 * pad)
    ly = lambda v: h - pad - (math.log10(max(lo, min(hi, v))) - math.log10(lo)) / (
        math.log10(hi) - math.log10(lo)) * (h - 2 * pad)
    out = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" '
           'font-size="11">' % (w * len(methods), h + 20 + 14 * len(sets))]
    for mi, method in enumerate(methods):
        ox = mi * w
        out.append('<g transform="translate(%d,0)">' % ox)
        out.append('<rect x="%d" y="%d" width="%d" height="%d" fill="none" stroke="#888"/>' %
                   (pad, pad, w - 2 * pad, h - 2 * pad))
        out.append('<text x="%d" y="20" font-size="13">%s: observed RMS error vs predicted sigma (cm)'
                   '</text>' % (pad, method))
        for t in (0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20):
            out.append('<text x="%.1f" y="%d" text-anchor="middle">%g</text>' % (lx(t), h - pad + 14, t))
            out.append('<text x="%d" y="%.1f" text-anchor="end">%g</text>' % (pad - 4, ly(t) + 4, t))
            out.append('<line x1="%.1f" y1="%d" x2="%.1f" y2="%d" stroke="#eee"/>' % (lx(t), pad, lx(t), h - pad))
            out.append('<line x1="%d" y1="%.1f" x2="%d" y2="%.1f" stroke="#eee"/>' % (pad, ly(t), w - pad, ly(t)))
        out.append('<line x1="%.1f" y1="%.1f" x2="%.1f" y2="%.1f" stroke="#000" stroke-dasharray="4,3"/>' %
                   (lx(lo), ly(lo), lx(hi), ly(hi)))
        out.append('<text x="%d" y="%d" text-anchor="middle">predicted sigma (bin mean)</text>' %
                   (w / 2, h - pad + 30))
        for si, name in enumerate(sets):
            c = cal.get((name, method))
            if not c:
                continue
            col = colours[si % len(colours)]
            pts = " ".join("%.1f,%.1f" % (lx(100 * s), ly(100 * r)) for s, r, _ in c["bins"])
            out.append('<polyline points="%s" fill="none" stroke="%s" stroke-width="1.5"/>' % (pts, col))
            for s, r, _ in c["bins"]:
                out.append('<circle cx="%.1f" cy="%.1f" r="3" fill="%s"/>' % (lx(100 * s), ly(100 * r), col))
            out.append('<text x="%d" y="%d" fill="%s">%s: %d strokes, in 1 sigma %.2f, in 2 sigma %.2f, '
                       'rho %.2f</text>' % (pad, h + 10 + 14 * si, col, name, c["n"], c["in1s"], c["in2s"], c["rho"]))
        out.append("</g>")
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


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
    ap.add_argument("--svg", default=None, help="reliability diagram (default BUILD/accuracy-reliability.svg)")
    ap.add_argument("--self-calibration", default=None,
                    help="comma-separated modes (off, report, apply): one run per mode, compared")
    a = ap.parse_args()
    modes = [m for m in a.self_calibration.split(",") if m] if a.self_calibration else [None]
    for m in modes:
        if m not in (None, "off", "report", "apply"):
            sys.exit("accuracy.py: --self-calibration takes off, report, apply")
    errors = {}
    score_mod = load_score(a.shared)
    cal = {}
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
                for mode in modes:
                    config = None
                    if mode:
                        config = os.path.join(tmp, "self-%s.conf" % mode)
                        with open(config, "w") as f:
                            f.write("[calibration]\nself_calibration = %s\n" % mode)
                    label = method if mode is None else "%s+%s" % (method, mode)
                    pairs = []
                    for raw in files:
                        out = os.path.join(tmp, "%s-%s-%s.ndjson" % (name, label, os.path.basename(raw)))
                        with open(out, "w") as f:
                            f.write(replay(exe, raw, method, "mode16" in name, config))
                        pairs.append((raw[:-4] + ".truth.json", out))
                    results[(name, label)] = score(a.shared, pairs)
                    cal[(name, label)] = calibration(matched_errors(score_mod, pairs))
                    errors[(name, method, mode)] = stroke_errors(score_mod, pairs)
        agree = None
        replica = sorted(glob.glob(os.path.join(a.shared, "datasets", "replica", "*.raw")))
        if not a.no_agreement and replica:
            agree = agreement(exe, a.shared, replica)
    svg = a.svg or os.path.join(a.build, "accuracy-reliability.svg")
    if any(cal.values()):
        reliability_svg(svg, {k: v for k, v in cal.items() if v})
    comparison = compare_modes(errors, modes) if len(modes) > 1 else []
    if a.json:
        for k, v in results.items():
            if cal.get(k):
                v["calibration"] = {x: y for x, y in cal[k].items() if x != "bins"}
        print(json.dumps(dict(results={"%s/%s" % k: v for k, v in results.items()}, thesis_agreement=agree,
                              self_calibration=comparison)))
        return
    print("%-10s %-14s %6s %6s %6s %6s %6s %6s %6s %6s" %
          ("set", "method", "n", "rms", "mean", "p95", "max", "<1cm", "missed", "spur"))
    for (name, method), r in results.items():
        print("%-10s %-14s %6d %6.3f %6.3f %6.3f %6.3f %5.1f%% %6d %6d" %
              (name, method, r["strokes"], r.get("rms_cm", float("nan")), r.get("mean_cm", float("nan")),
               r.get("p95_cm", float("nan")), r.get("max_cm", float("nan")), 100 * r.get("under_1cm", 0),
               r["missed"], r["spurious"]))
    print("(distance error in cm)")
    print()
    print("%-10s %-14s %6s %6s %6s %6s %6s %7s %8s %6s %6s" %
          ("set", "method", "n", "rms", "in1s", "in2s", "rho", "med/rms", "med unc", "in1e", "in2e"))
    for (name, method), c in cal.items():
        if c:
            print("%-10s %-14s %6d %6.3f %6.2f %6.2f %6.2f %7.2f %8.3f %6.2f %6.2f" %
                  (name, method, c["n"], c["rms_cm"], c["in1s"], c["in2s"], c["rho"], c["med_over_rms"],
                   c["median_unc_cm"], c["in1e"], c["in2e"]))
    print("(uncertainty calibration; targets: in1s 0.60-0.78, in2s >= 0.92, rho >= 0.4 on full and "
          "faults, med/rms <= 1.3; in1e/in2e: endpoint errors inside the covariance's 1- and "
          "2-sigma ellipse, a Gaussian gives 0.39 and 0.86; reliability diagram: %s)" % svg)
    for name in sorted({k[0] for k in results}):
        d, t = results.get((name, "default")), results.get((name, "thesis"))
        if d and t and t.get("rms_cm"):
            print("%-10s default / thesis RMS = %.2f" % (name, d["rms_cm"] / t["rms_cm"]))
    if comparison:
        print()
        print("%-10s %-8s %-14s %6s %7s %9s %9s %6s" %
              ("set", "method", "modes", "n", "changed", "rms before", "rms after", "worse"))
        for c in comparison:
            print("%-10s %-8s %-14s %6d %7d %9.3f %9.3f %6d" %
                  (c["set"], c["method"], "%s->%s" % (c["base"], c["mode"]), c["strokes"], c["changed"],
                   c["rms_base_cm"], c["rms_mode_cm"], c["worse"]))
        print("(strokes whose result the second mode changed, and their distance-error RMS in cm in each mode)")
    if agree:
        print("thesis vs reference (thesis-causal) on replica: %d strokes, %.1f%% within 2 mm, p95 %.3f mm" %
              (agree["strokes"], 100 * agree["within_2mm"], agree["p95_mm"]))


if __name__ == "__main__":
    main()
