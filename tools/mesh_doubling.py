"""Mesh convergence of the stored sprint optima (results/van_soest/points): SPEC 5's "mesh doubling
changes optimal mean power by < 0.5 %", at every stored cadence instead of 120 rpm only.

Each stored on/off point (phases) is solved again at its own cadence from its stored seed, then on
twice its intervals per phase (``IsokineticSprint.refine_on_off``: the phase durations held first,
then freed within trust regions on the durations), each solve capped at ``--max-iter`` IPOPT
iterations.  Writes ``mesh_doubling.csv`` next to the points folder.

Run: .venv/bin/python tools/mesh_doubling.py [--folder results/van_soest] [--workers 2] [--max-iter 400]
[--points standard_60rpm,...]
(4.6 min for the 38 committed points on 2 cores, 2026-12-22; 17-24 min before the trust regions).
"""
from __future__ import annotations

import time
from pathlib import Path

from stored_point_runs import point_keys, point_run_parser, reported, resolved, run_over_points, save_table


def doubled(path, max_iter):
    found = resolved(path, max_iter)
    if found is None:
        return None
    prob, sol, row, _ = found
    if not sol.success:
        return row
    t0 = time.perf_counter()
    fine = prob.refine_on_off(sol, factor=2)
    stages = getattr(fine, "stages", [])
    row.update({"on_off_power_W": sol.mean_power_legs, "intervals": sol.mesh_report()["intervals"],
                "largest_interval_deg": sol.mesh_report()["largest_interval_deg"],
                "doubled_status": fine.status, "max_iter_per_stage": max_iter,
                "held_stage_iterations": stages[0]["iterations"] if stages else None,
                # the freed stage: its solves within trust regions on the phase durations, and the last
                "freed_stage_iterations": (sum(int(st.get("iterations") or 0) for st in stages[1:])
                                           + fine.solution.iterations) if stages else None,
                "freed_stage_solves": len(stages) if stages else None,
                "freed_stage_ended": ("within its trust region" if getattr(fine, "duration_box_inside", False)
                                      else "unbounded"),
                "doubled_time_s": time.perf_counter() - t0})
    if fine.success:
        row["doubled_power_W"] = fine.mean_power_legs
        row["relative_change"] = fine.mean_power_legs / sol.mean_power_legs - 1
    return row


def describe(row):
    change = row.get("relative_change")
    if change is not None:
        return f"{100 * change:+.3f} % on twice the intervals"
    return row.get("doubled_status", row["status"])


def main(folder="results/van_soest", workers=2, max_iter=400, keys=None):
    folder = Path(folder)
    save_table(run_over_points(folder, doubled, describe, workers, max_iter, keys=keys), folder / "mesh_doubling.csv",
               keys)
    print(f"wrote {folder / 'mesh_doubling.csv'}")


if __name__ == "__main__":
    ap = point_run_parser(__doc__)
    ap.add_argument("--max-iter", type=int, default=400)
    a = ap.parse_args()
    reported(ap, main, a.folder, a.workers, a.max_iter, point_keys(a.points))
