"""Re-simulate stored sprint points (results/van_soest/points) solved before the check recorded
whether one cycle returns to its start, exactly as a sweep now does it: one cycle from the
collocation's start (``sprint_study._resimulated``, its end state's distance from its start in
``resimulated_cycle_gap``), and where that misses the NLP's power or does not return
(``SprintStudySettings.resimulation_state_tolerance``), the exact model's periodic orbit under the
same STIM by multiple shooting (``_periodic_orbit_checked``, written as ``periodic_orbit``).
Points that have the record are left alone.  Then ``make run`` rewrites the tables and figures.

Run: .venv/bin/python tools/periodic_orbit_check.py [--workers 2] [--points no_activation_dynamics_150rpm,...]
(about 6 s a point, 20 s more for each that needs its orbit: 4 min for the 38 committed points).
"""
from __future__ import annotations

import json
from pathlib import Path

from stored_point_runs import differs_from_stored, point_keys, point_run_parser, reported, resolved, run_over_points


def check(path):
    from problems.sprint_study import SprintStudySettings, _periodic_orbit_checked, _resimulated
    from problems.sweep import write_point

    d = json.loads(Path(path).read_text())
    row = {"model": d.get("model"), "cadence_rpm": d.get("cadence_rpm")}
    if not d.get("success") or "resimulated_cycle_gap" in d:
        return dict(row, status="left alone (failed, or checked already)")
    found = resolved(path)
    if found is None:
        return dict(row, status="left alone (smooth switches)")
    prob, on_off, row, d = found
    why = differs_from_stored(on_off, d)
    if why:
        return dict(row, status=why)
    before = d.get("resimulated_on_off_power_W")
    _resimulated(d, on_off, prob.settings)
    _periodic_orbit_checked(d, on_off, prob.settings, SprintStudySettings())
    write_point(Path(path).parent, Path(path).stem, d)
    return dict(row, on_off_power_W=d["on_off_power_W"], one_cycle_W=d["resimulated_on_off_power_W"],
                one_cycle_before_W=before, cycle_gap=d["resimulated_cycle_gap"], **d.get("periodic_orbit", {}))


def describe(row):
    if "cycle_gap" not in row:
        return row["status"]
    one = (f"one cycle {100 * (row['one_cycle_W'] / row['on_off_power_W'] - 1):+.2f} %, ends {row['cycle_gap']:.2g} "
           f"from its start")
    if "converged" not in row:
        return one
    if "power_W" not in row:
        return f"{one}; the orbit's shooting stopped: {row.get('failed')}"
    return (f"{one}; periodic orbit {100 * (row['power_W'] / row['on_off_power_W'] - 1):+.3f} % "
            f"({'converged' if row['converged'] else 'NOT converged'}, {row['newton_steps']} Newton steps, "
            f"|mu| {row['largest_floquet_multiplier']:.3g}, {row['time_s']:.0f} s)")


def main(argv=None):
    ap = point_run_parser(__doc__)
    a = ap.parse_args(argv)
    table = reported(ap, run_over_points, a.folder, check, describe, a.workers, keys=point_keys(a.points))
    print(table.drop(columns=[c for c in ("status",) if c in table and table[c].isna().all()]).to_string(index=False))


if __name__ == "__main__":
    main()
