#!/usr/bin/python3
"""Error budget: where the default method's distance error comes from, one source at a time.

usage: bench/error_budget.py [--build DIR] [--shared DIR] [--preset full] [--seed 40100]
                             [--recordings 12] [--strokes 25] [--method default] [--keep DIR]
                             [--json]

Writes the same recordings several times with the shared simulator (../shared/sim/zsim.py, the
generator of ../shared/datasets), each time with one error source switched off or one piece of
knowledge handed to the pipeline, replays them with `zstar-replay --no-path` and prints the RMS
distance error of each condition beside the recordings as they are. The simulator draws the same
random numbers whatever the overrides (a source set to zero still draws its variates), so every
condition has the same strokes, the same hand and the same sensor: the differences are the
source's share alone.

Conditions:
  as recorded        the preset as the shared sets have it
  ideal sensor       no scale, cross-axis or bias error
  no postural drift  the hand's slow tilt drift through rests and strokes switched off
  no wrist rotation  the tilt and yaw change during the stroke switched off
  neither            no drift and no rotation
  no tremor          no physiological tremor
  no sensor noise    quantisation only
  no button habit    the subject's mean press and release lags set to 0 (each stroke's own
                     jitter stays): what learning the user's habit could be worth at most
  no button jitter   the jitter set to 0 (the subject's mean lags stay)
  true boundaries    the button held exactly over the motion (from the truth) and the boundary
                     search switched off (`[default] threshold_lsb` 100 counts, `margin_s` 0.02): what
                     knowing when the pen moved is worth
  true boundaries, neither    both

`weak` is the RMS over the strokes whose peak acceleration is under 3 counts. Needs python3 with
numpy (the shared simulator's). A few seconds for the default 12 x 25 strokes.
"""
import argparse
import glob
import json
import math
import os
import shutil
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import accuracy  # noqa: E402  (its replay, STROKE parsing and shared/sim loader)

NO_DRIFT = {"drift_deg_s": 0.0}
NO_ROTATION = {"rot_change_deg": 0.0, "yaw_change_deg": 0.0}
CONDITIONS = [
    ("as recorded", {}, False),
    ("ideal sensor", {"scale_err": 0.0, "cross_axis": 0.0, "bias_mg": 0.0}, False),
    ("no postural drift", NO_DRIFT, False),
    ("no wrist rotation", NO_ROTATION, False),
    ("neither", {**NO_DRIFT, **NO_ROTATION}, False),
    ("no tremor", {"tremor_mg": (0.0, 0.0)}, False),
    ("no sensor noise", {"noise_ug_rthz": 0.0}, False),
    ("no button habit", {"press_mu_s": (0.0, 0.0), "release_mu_s": (0.0, 0.0)}, False),
    ("no button jitter", {"lag_sigma_s": 0.0}, False),
    ("true boundaries", {}, True),
    ("true boundaries, neither", {**NO_DRIFT, **NO_ROTATION}, True),
]
# The boundary search off: no deviation reaches the threshold, so the window is the button's,
# plus 20 ms: the zero-phase filter spreads the motion's acceleration a few samples past its
# bounds (no margin at all loses that; 20 ms is the best of 0, 20, 40 and 83 ms on replica and full).
TRUE_BOUNDARY_CONFIG = "[default]\nthreshold_lsb = 100\nmargin_s = 0.02\n"


def write_recordings(zsim, zfake, folder, preset, seed, count, strokes, over, true_button):
    """count recordings of the preset with the overrides; the button over the motion if asked."""
    import numpy as np

    os.makedirs(folder, exist_ok=True)
    for i in range(count):
        g = zsim.generate(seed + i, preset, strokes, **over)
        s = g["samples"]
        button = s["button"]
        if true_button:
            t = np.arange(s["n"]) / s["host_rate"]
            button = np.zeros(s["n"], int)
            for tr in g["truth"]:
                button[(t >= tr["motion_start_s"]) & (t < tr["motion_end_s"])] = 1
            # The score matches reports to truth strokes by the button span: keep it the motion's.
            for tr in g["truth"]:
                tr["press_s"], tr["release_s"] = tr["motion_start_s"], tr["motion_end_s"]
        raw, _ = zfake.encode_stream(s["counts"], button, False, 0.0, 0.0, seed + i)
        name = os.path.join(folder, "%s-%03d" % (preset, i))
        with open(name + ".raw", "wb") as f:
            f.write(raw)
        # Receiver time base, as mkdata.py writes it.
        k = s["host_rate"] / 120.0
        for tr in g["truth"]:
            for key in ("motion_start_s", "motion_end_s", "press_s", "release_s"):
                tr[key] *= k
        with open(name + ".truth.json", "w") as f:
            json.dump({"preset": preset, "strokes": g["truth"]}, f)


def errors(exe, score_mod, folder, method, config):
    """(error cm, peak counts) of every matched stroke in the folder."""
    def one(raw):
        reports = accuracy.strokes(accuracy.replay(exe, raw, method, False, config))
        with open(raw[:-4] + ".truth.json") as f:
            truth = json.load(f)["strokes"]
        pairs, _ = score_mod.match(truth, reports)
        return [((math.hypot(*r["displacement"][:2]) - tr["distance"]) * 100, tr["peak_lsb"])
                for tr, r in pairs if r is not None]

    with ThreadPoolExecutor(os.cpu_count() or 2) as pool:
        rows = pool.map(one, sorted(glob.glob(os.path.join(folder, "*.raw"))))
        return [e for row in rows for e in row]


def rms(xs):
    return math.sqrt(sum(x * x for x in xs) / len(xs)) if xs else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--shared", default=os.path.join(ROOT, "..", "shared"))
    ap.add_argument("--preset", default="full", choices=["replica", "full"])
    ap.add_argument("--seed", type=int, default=40100, help="first recording's seed (default 40100: corpus A's full)")
    ap.add_argument("--recordings", type=int, default=12)
    ap.add_argument("--strokes", type=int, default=25, help="strokes per recording")
    ap.add_argument("--method", default="default", choices=["default", "thesis"])
    ap.add_argument("--keep", help="write the recordings here (default: a temporary folder)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    exe = os.path.join(a.build, "daemon", "zstar-replay")
    if not os.access(exe, os.X_OK):
        sys.exit("error_budget.py: %s not found (build first: ./run.sh build)" % exe)
    if not os.path.isfile(os.path.join(a.shared, "sim", "zsim.py")):
        sys.exit("error_budget.py: %s/sim/zsim.py not found (--shared DIR)" % a.shared)
    zsim, zfake, score_mod = (accuracy.load_sim_module(a.shared, n) for n in ("zsim", "zfake", "score"))

    work = a.keep or tempfile.mkdtemp(prefix="zstar-budget-")
    config = os.path.join(work, "true-boundaries.conf")
    os.makedirs(work, exist_ok=True)
    with open(config, "w") as f:
        f.write(TRUE_BOUNDARY_CONFIG)
    try:
        results = []
        for i, (name, over, true_button) in enumerate(CONDITIONS):
            folder = os.path.join(work, "%02d" % i)
            write_recordings(zsim, zfake, folder, a.preset, a.seed, a.recordings, a.strokes, over,
                             true_button)
            e = errors(exe, score_mod, folder, a.method, config if true_button else None)
            results.append({"condition": name, "strokes": len(e), "rms_cm": rms([x for x, _ in e]),
                            "weak_rms_cm": rms([x for x, p in e if p < 3])})
            if not a.json:
                print("%-26s %4d strokes  rms %.3f cm  weak %.3f cm" % (
                    name, len(e), results[-1]["rms_cm"], results[-1]["weak_rms_cm"]), flush=True)
        if a.json:
            print(json.dumps({"preset": a.preset, "seed": a.seed, "method": a.method,
                              "conditions": results}, indent=1))
        else:
            base = results[0]["rms_cm"] ** 2
            print("\nshare of the mean squared error a condition removes (1 - rms^2 / as recorded^2):")
            for r in results[1:]:
                print("  %-26s %+5.0f %%" % (r["condition"], 100 * (1 - r["rms_cm"] ** 2 / base)))
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
