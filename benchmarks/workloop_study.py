"""Benchmark: the full Martin & Nichols study (38 muscles, both formulations) from a cold start,
and, in the same run, the forward-Euler 24 kHz exhaustive onset/offset search on a few muscles.

Writes results/benchmarks/workloop_study.json.  Run: .venv/bin/python benchmarks/workloop_study.py
(about 6 minutes: the baseline dominates).
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from workloop_single import euler_grid_search  # noqa: E402

from muscles import gait2392  # noqa: E402
from muscles.geometry import gait2392_path  # noqa: E402
from problems.kinematics import FourierLength  # noqa: E402
from problems.workloop_study import WorkLoopStudySettings, joint_trajectory, run_study  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/benchmarks/workloop_study.json")
    # VL is left out by default: forward Euler at 24 kHz diverges for every onset/offset pair on its
    # pedalling kinematics (stable at 48 kHz); the fallback below doubles the rate when that happens
    p.add_argument("--baseline-muscles", default="BFLH,Sol,RF")
    p.add_argument("--baseline-step-deg", type=float, default=2.0)
    args = p.parse_args(argv)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = run_study(WorkLoopStudySettings(workers=2, resimulate=False), tmp, log=lambda *a: None)
        wall = time.perf_counter() - t0
        import pandas as pd

        table = pd.read_csv(Path(tmp) / "muscles.csv")
    peak_mb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    print(f"study: {wall:.1f} s wall for 38 muscles x 2 formulations, peak RSS of one process {peak_mb:.0f} MB, "
          f"leg power {summary['leg_power_mean_W']:.0f} W")
    settings = WorkLoopStudySettings()
    traj = joint_trajectory(settings)
    per_muscle = []
    labels = dict(zip(table.muscle, table.opensim_name))
    for lab in args.baseline_muscles.split(","):
        name = labels[lab]
        P = traj.period
        tt = np.linspace(0, P, 1440, endpoint=False)
        kin = FourierLength.fit(P, tt, gait2392_path(name).length(traj.angles(tt)), 24)
        mus = gait2392(name)
        tb = time.perf_counter()
        rate = 24000.0
        while True:
            try:
                w, on, off, works = euler_grid_search(mus, kin, 0.010, 0.040, rate_hz=rate,
                                                      step_deg=args.baseline_step_deg, log=lambda *a: None)
                break
            except RuntimeError:
                print(f"  baseline {lab}: forward Euler diverged at {rate / 1000:g} kHz, doubling the rate")
                rate *= 2
        tb = time.perf_counter() - tb
        row = table.set_index("muscle").loc[lab]
        per_muscle.append({"muscle": lab, "baseline_s": tb, "work_baseline_J": w, "onset_baseline_deg": on,
                           "offset_baseline_deg": off, "work_collocation_J": float(row.net_work_J),
                           "collocation_per_muscle_s": wall / 38,
                           "ratio_per_muscle": tb / (wall / 38),
                           "work_relative_difference": (w - row.net_work_J) / row.net_work_J,
                           "baseline_pairs_diverged": int(np.count_nonzero(~np.isfinite(works))),
                           "baseline_rate_hz": rate})
        print(f"  baseline {lab}: {tb:.0f} s, {w:.3f} J vs collocation {row.net_work_J:.3f} J")
    result = {"study_wall_s": wall, "target_s": 20.0, "peak_rss_mb_one_process": peak_mb, "workers": 2,
              "muscles": 38, "formulations": ["on_off", "free"], "resimulation_included": False,
              "baseline": {"method": "forward Euler 24 kHz + exhaustive onset/offset search",
                           "grid_deg": args.baseline_step_deg, "per_muscle": per_muscle}}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
