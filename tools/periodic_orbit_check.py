"""Add the periodic-orbit check to stored sprint points (results/van_soest/points) solved before it
existed: where one cycle re-simulated from the collocation's start misses the NLP's power by more
than the study's tolerance (or stops), the exact model's periodic orbit under the same STIM is
found by multiple shooting and written into the point as ``periodic_orbit``, exactly as a sweep
now does it (``sprint_study._periodic_orbit_checked``).  Points that pass by one cycle, or already
have the check, are left alone.  Then ``make run`` rewrites the tables and figures.

Run: .venv/bin/python tools/periodic_orbit_check.py [--workers 2] [--points no_activation_dynamics_150rpm,...]
(about 20-40 s a point that needs it).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from stored_point_runs import add_points_option, point_keys, resolved, run_over_points


def check(path, tolerance):
    from problems.sprint_study import SprintStudySettings, _periodic_orbit_checked
    from problems.sweep import write_point

    d = json.loads(Path(path).read_text())
    single = d.get("resimulated_on_off_power_W")
    row = {"model": d.get("model"), "cadence_rpm": d.get("cadence_rpm")}
    if not d.get("success") or "periodic_orbit" in d or (
            single is not None and abs(single / d["on_off_power_W"] - 1) <= tolerance):
        return dict(row, status="left alone (failed, already checked, or within the tolerance by one cycle)")
    found = resolved(path)
    if found is None:
        return dict(row, status="left alone (smooth switches)")
    prob, on_off, row, d = found
    if not on_off.success or abs(on_off.mean_power_legs - d["on_off_power_W"]) > 1e-6 * abs(d["on_off_power_W"]):
        return dict(row, status=f"left alone: its optimum solved again gives "
                                f"{on_off.mean_power_legs if on_off.success else on_off.status} "
                                f"(stored {d['on_off_power_W']:.4f} W)")
    _periodic_orbit_checked(d, on_off, prob.settings, SprintStudySettings(resimulation_tolerance=tolerance))
    write_point(Path(path).parent, Path(path).stem, d)
    return dict(row, on_off_power_W=d["on_off_power_W"], one_cycle_W=single, **d["periodic_orbit"])


def describe(row):
    if "converged" not in row:
        return row["status"]
    if "power_W" not in row:
        return f"the orbit's shooting stopped: {row.get('failed')}"
    return (f"one cycle {100 * (row['one_cycle_W'] / row['on_off_power_W'] - 1):+.2f} %, periodic orbit "
            f"{100 * (row['power_W'] / row['on_off_power_W'] - 1):+.3f} % ({'converged' if row['converged'] else 'NOT converged'}"
            f", {row['newton_iterations']} Newton iterations, |mu| {row['largest_floquet_multiplier']:.3g}, "
            f"{row['time_s']:.0f} s)")


def main(argv=None):
    from problems.sprint_study import SprintStudySettings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="results/van_soest")
    ap.add_argument("--workers", type=int, default=2)
    add_points_option(ap)
    a = ap.parse_args(argv)
    try:
        table = run_over_points(a.folder, check, describe, a.workers, SprintStudySettings().resimulation_tolerance,
                                keys=point_keys(a.points))
    except ValueError as exc:  # an unknown point: say which
        ap.error(str(exc))
    print(table.drop(columns=[c for c in ("status",) if c in table and table[c].isna().all()]).to_string(index=False))


if __name__ == "__main__":
    main()
