"""Solve the second stage of stored sprint points (results/van_soest/points) again, as a sweep runs
it (``sprint_study.finish_point``): the on/off optimum rebuilt from its stored seed, the exact-model
checks (one cycle, the periodic orbit where that misses or does not return, and the mesh refined
where the exact power still misses: ``SprintStudySettings.refine_untrusted_mesh_factor``), the
free-STIM bound, trajectories and switch prices.  For points whose second stage predates a change
of it; a point whose optimum does not rebuild, or rebuilds to another power, is left alone.  Then
``make run`` (or ``cyclingocp sprint --sweep ... --stored-only``) rewrites the tables and figures.

Run: .venv/bin/python tools/second_stage_again.py --points standard_60rpm [--folder results/van_soest]
[--workers 2]   (20-60 s a point)
"""
from __future__ import annotations

import json
from pathlib import Path

from stored_point_runs import point_keys, point_run_parser, power_differs_from_stored, reported, run_over_points


def again(path):
    from problems.sprint_study import EXACT_MODEL_KEYS, SprintStudySettings, finish_point, point_args
    from problems.sweep import write_point

    d = json.loads(Path(path).read_text())
    row = {"model": d.get("model"), "cadence_rpm": d.get("cadence_rpm"), "on_off_power_before_W": d.get("on_off_power_W")}
    if not d.get("success") or d.get("on_off_seed") is None:
        return dict(row, status="left alone (failed, or no stored optimum)")
    study = SprintStudySettings()
    # what the exact model's checks wrote, dropped: found again as a sweep finds it
    point = {k: v for k, v in d.items() if k not in EXACT_MODEL_KEYS + ("mesh_refined",)}
    r = finish_point(point_args(study, d["model"], d["cadence_rpm"]), point, study)
    if not r.get("success"):
        return dict(row, status=f"left alone: {r.get('status')}")
    # (its bound and checks would be of another optimum than the stored one it is written over)
    rebuilt = r.get("rebuilt") or {}
    why = rebuilt and power_differs_from_stored(rebuilt.get("on_off_power_W"), rebuilt.get("status"), d)
    if why:
        return dict(row, status=why)
    write_point(Path(path).parent, Path(path).stem, r)
    refined = r.get("mesh_refined") or {}
    return dict(row, status=r["status"], on_off_power_W=r["on_off_power_W"], intervals=r["mesh"]["intervals"],
                exact_power_W=(r.get("periodic_orbit") or {}).get("power_W", r.get("resimulated_on_off_power_W")),
                free_power_W=r.get("free_power_W"), mesh_refined=refined.get("kept"))


def describe(row):
    if "on_off_power_W" not in row:
        return row["status"]
    exact = row["exact_power_W"]
    error = "-" if exact is None else f"{100 * (exact / row['on_off_power_W'] - 1):+.2f} %"
    return (f"{row['on_off_power_W']:.2f} W on {row['intervals']} intervals (was {row['on_off_power_before_W']:.2f}), "
            f"exact model {error}" + (f"; refined: {row['mesh_refined']}" if row.get("mesh_refined") else ""))


def main(argv=None):
    ap = point_run_parser(__doc__)
    a = ap.parse_args(argv)
    table = reported(ap, run_over_points, a.folder, again, describe, a.workers, keys=point_keys(a.points))
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
