#!/usr/bin/python3
"""Fit the error model's constants (core/src/uncertainty.cpp, default_error_model() and
thesis_error_model()) on recordings with ground truth.

usage: bench/fit_uncertainty.py [--build DIR] [--shared DIR] [--method default|thesis]
                                [--fit DIR ...] [--check DIR ...] [--zero TERM,...]
                                [--fix TERM=VALUE ...] [--nu DOF]

Runs `zstar-replay --no-path --error-terms` (every term in its physical unit, every constant 1)
over the *.raw of each folder, matches the STROKE lines with the truth (shared/sim/score.py's
matching) and finds the constants c_k >= 0 that maximise the Gaussian likelihood of the distance
errors e_i under sigma_i^2 = sum_k c_k^2 u_ik^2 (u_ik: term k of stroke i in metres, plus a
constant floor). Prints the constants (paste them into uncertainty.cpp) and the calibration
figures on the fit and check folders. Needs numpy and scipy.
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np
from scipy.optimize import minimize

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from accuracy import load_score  # noqa: E402  (shared/sim/score.py's matching)
TERMS = ["noise", "quantisation", "rest_pin", "tilt", "interp", "posture", "drift", "scale", "weak",
         "boundary", "edge", "lost", "gaps", "faults", "reference", "floor"]




def collect(exe, score, folder, method):
    rows, errs, names = [], [], []
    for raw in sorted(f for f in os.listdir(folder) if f.endswith(".raw")):
        path = os.path.join(folder, raw)
        cmd = [exe, "--no-path", "--error-terms", "--method", method, path]
        if "mode16" in folder:
            cmd.insert(1, "--mode16")
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        reports = [json.loads(l) for l in out.splitlines() if l.startswith("{")]
        reports = [r for r in reports if r.get("class") == "STROKE"]
        truth = json.load(open(path[:-4] + ".truth.json"))["strokes"]
        pairs, _ = score.match(truth, reports)
        for tr, r in pairs:
            if r is None:
                continue
            t = r["error_terms"]
            rows.append([t[k] for k in TERMS[:-1]] + [1.0])
            errs.append(r["distance"] - tr["distance"])
            names.append(raw)
    return np.array(rows), np.array(errs)


def sigma(u, c):
    return np.sqrt((u ** 2) @ (c ** 2))


def figures(u, e, c):
    s = sigma(u, c)
    a = np.abs(e)
    rs = np.argsort(np.argsort(s))
    ra = np.argsort(np.argsort(a))
    rho = np.corrcoef(rs, ra)[0, 1] if len(e) > 2 else float("nan")
    rms = np.sqrt(np.mean(e ** 2))
    return dict(n=len(e), rms_cm=100 * rms, in1=np.mean(a <= s), in2=np.mean(a <= 2 * s),
                spearman=rho, med_over_rms=np.median(s) / rms)


def fit(u, e, fixed_zero, nu=0.0, fixed=None, restarts=6):
    """nu > 0: a Student-t likelihood with nu degrees of freedom (sigma its scale), which lets a
    few gross failures (a window cut into the motion) weigh less than the bulk. `fixed`: term
    index -> value held (a prior)."""
    fixed = fixed or {}

    def nll(x):
        c = np.exp(x)
        c[fixed_zero] = 0
        for k, v in fixed.items():
            c[k] = v
        s2 = (u ** 2) @ (c ** 2) + 1e-12
        if nu > 0:
            return np.sum(0.5 * np.log(s2) + 0.5 * (nu + 1) * np.log1p(e ** 2 / (nu * s2)))
        return np.sum(0.5 * np.log(s2) + e ** 2 / (2 * s2))

    # The likelihood is flat along some directions (terms that grow together) and has local
    # optima: start from several points (all constants 0.3, then seeded random ones) and keep the
    # best.
    rng = np.random.default_rng(1)
    starts = [np.log(np.full(u.shape[1], 0.3))]
    starts += [np.log(0.3) + rng.normal(0, 1.5, u.shape[1]) for _ in range(restarts)]
    best = None
    for x0 in starts:
        r = minimize(nll, x0, method="Nelder-Mead", options=dict(maxiter=40000, maxfev=40000,
                                                                 xatol=1e-4, fatol=1e-6))
        r = minimize(nll, r.x, method="L-BFGS-B")
        if best is None or r.fun < best.fun:
            best = r
    c = np.exp(best.x)
    c[fixed_zero] = 0
    for k, v in fixed.items():
        c[k] = v
    return c


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--shared", default=os.path.join(ROOT, "..", "shared"))
    ap.add_argument("--method", default="default")
    ap.add_argument("--fit", action="append", default=[])
    ap.add_argument("--check", action="append", default=[])
    ap.add_argument("--zero", default="", help="terms held at 0, comma-separated")
    ap.add_argument("--nu", type=float, default=0.0, help="Student-t degrees of freedom (0: Gaussian)")
    ap.add_argument("--fix", action="append", default=[], metavar="TERM=VALUE",
                    help="hold a term's constant at a prior value")
    a = ap.parse_args()
    exe = os.path.join(a.build, "daemon", "zstar-replay")
    score = load_score(a.shared)
    fit_sets = a.fit or [os.path.join(a.shared, "datasets", s) for s in ("replica", "full", "faults")]
    data = {f: collect(exe, score, f, a.method) for f in fit_sets + a.check}
    u = np.vstack([data[f][0] for f in fit_sets])
    e = np.concatenate([data[f][1] for f in fit_sets])
    zero = np.array([t in a.zero.split(",") for t in TERMS])
    # Terms that are zero on every fitted stroke cannot be fitted: keep them at 0 here.
    zero |= ~np.any(u > 0, axis=0)
    fixed = {TERMS.index(t): float(v) for t, v in (f.split("=") for f in a.fix)}
    c = fit(u, e, zero, a.nu, fixed)
    print("constants (%s):" % a.method)
    for t, v in zip(TERMS, c):
        print("  %-12s %.4g" % (t, v))
    for f in fit_sets + a.check:
        r = figures(data[f][0], data[f][1], c)
        print("%-8s %-40s n %4d rms %.3f cm  <=1s %.2f  <=2s %.2f  spearman %.2f  med/rms %.2f" %
              ("fit" if f in fit_sets else "check", f[-40:], r["n"], r["rms_cm"], r["in1"],
               r["in2"], r["spearman"], r["med_over_rms"]))
    # Share of each term in the mean variance, on the fitted strokes.
    v = np.mean((u * c) ** 2, axis=0)
    print("share of the variance: " + ", ".join("%s %.2f" % (t, x / v.sum()) for t, x in zip(TERMS, v)))


if __name__ == "__main__":
    main()
