"""Solve the free-STIM bound of stored sprint points again (results/van_soest/points) and write it
into each point's JSON: for the model without activation dynamics the bound is now solved in the
drive u (HatzeActivation.drive_of_stim, one-to-one with STIM), where it converges; in STIM 10 of
its 19 stored bounds ran out of their 600 iterations.

Each point's on/off optimum is solved again from its stored seed (the same NLP, started at its
optimum: 0 iterations where it reproduces the stored power), then its bound exactly as a sweep
solves it (``SprintStudySettings.bound_max_iter``).  A point whose optimum does not reproduce
within 1e-6 (relative) is left alone and listed.  The old bound stays in the point as
``free_bound_before``.  Then ``make run`` rewrites the tables and figures.

Run: .venv/bin/python tools/resolve_stored_bounds.py [--model no_activation_dynamics] [--workers 2]
(about 2 min for the 19 points without activation dynamics, 2 workers).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from stored_point_runs import differs_from_stored, resolved, run_over_points


def bound_of(path, study_bound_max_iter):
    from problems.sprint import IsokineticSprint
    from problems.sweep import write_point

    found = resolved(path)
    if found is None:
        return None
    prob, on_off, row, d = found
    why = differs_from_stored(on_off, d)
    if why:
        return dict(row, status=why)
    t = time.perf_counter()
    bound = IsokineticSprint(replace(prob.settings, max_iter=study_bound_max_iter), prob.model).solve_free_bound(on_off)
    before = {k: d.get(k) for k in ("free_power_W", "free_bound_status", "free_bound_solve_s")}
    d.update(free_bound_status=bound.status, free_bound_solve_s=bound.solve_time,
             free_power_W=bound.mean_power_legs if bound.success else None, free_bound_before=before)
    real = Path(path).resolve()  # (path may be a link: write the point itself)
    write_point(real.parent, real.stem, d)
    row.update(status=bound.status, iterations=bound.solution.iterations, time_s=time.perf_counter() - t,
               on_off_power_W=d["on_off_power_W"], free_power_W=d["free_power_W"], before_W=before["free_power_W"],
               before_status=before["free_bound_status"])
    return row


def describe(row):
    if "free_power_W" not in row:
        return row["status"]
    got = f"{row['free_power_W']:.1f} W" if row["free_power_W"] is not None else "-"
    was = f"{row['before_W']:.1f} W" if row["before_W"] is not None else row["before_status"]
    return f"{row['status']} ({row['iterations']} iterations, {row['time_s']:.1f} s): {got}; before {was}"


def main(argv=None):
    from problems.sprint_study import SprintStudySettings

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--folder", default="results/van_soest")
    p.add_argument("--model", default="no_activation_dynamics", choices=["standard", "no_activation_dynamics"])
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    folder = Path(args.folder)
    # only this model's points, through a folder of links (run_over_points walks <folder>/points)
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "points").mkdir()
        for path in sorted((folder / "points").glob(f"{args.model}_*.json")):
            (Path(tmp) / "points" / path.name).symlink_to(path.resolve())
        table = run_over_points(tmp, bound_of, describe, args.workers, SprintStudySettings().bound_max_iter)
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
