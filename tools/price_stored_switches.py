"""Price the coincident switches of the stored sprint points (results/van_soest/points).

Points solved before ``switch_sensitivities`` was stored lack it.  Each stored phase optimum is
solved again at its own cadence from its stored seed (the same NLP, started at the optimum with
its multipliers); where that reproduces the stored power within 1e-4 (relative), its
``SprintSolution.switch_sensitivities()`` are written into the point's JSON.  Points whose re-solve
fails or moves are left alone and listed.  Then ``make run`` writes coincident_switches.csv.

Run: .venv/bin/python tools/price_stored_switches.py [--folder results/van_soest/points]
(about 2 min for the 16 points stored on 2026-12-16).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from problems.sprint import IsokineticSprint, SprintSettings, StoredOnOff
from problems.sprint_study import MODELS
from problems.sweep import load_point, write_point


def main(folder="results/van_soest/points", max_iter=400, again=False):
    skipped = []
    for path in sorted(Path(folder).glob("*.json")):
        d = load_point(folder, path.stem)
        seed = (d or {}).get("on_off_seed")
        if d is None or not d.get("success") or seed is None or seed.get("formulation", "phases") != "phases":
            continue
        if "switch_sensitivities" in d and not (again and "switch_sensitivities_from" in d):
            continue
        t = time.perf_counter()
        prob = IsokineticSprint(SprintSettings(cadence_rpm=d["cadence_rpm"], activation_dynamics=MODELS[d["model"]],
                                               max_iter=max_iter))
        sol = prob.solve_on_off_continued(StoredOnOff.from_dict(seed), update_order=False)
        if not sol.success or abs(sol.mean_power_legs - d["on_off_power_W"]) > 1e-4 * abs(d["on_off_power_W"]):
            got = f"{sol.mean_power_legs:.4f} W" if sol.success else sol.status
            skipped.append(f"{path.stem}: re-solve {got} (stored {d['on_off_power_W']:.4f} W)")
            print(f"not priced, {skipped[-1]}", flush=True)
            continue
        d["switch_sensitivities"] = sol.switch_sensitivities()
        d["switch_sensitivities_from"] = (f"re-solved from the stored seed at {d['cadence_rpm']:g} rpm: "
                                          f"{sol.solution.iterations} iterations, {sol.mean_power_legs:.4f} W")
        write_point(Path(folder), d["key"], d)
        print(f"{path.stem}: {len(d['switch_sensitivities'])} collapsed phase(s), {time.perf_counter() - t:.0f} s",
              flush=True)
    return skipped


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", default="results/van_soest/points")
    ap.add_argument("--again", action="store_true", help="price again the points this tool priced before")
    a = ap.parse_args()
    main(a.folder, again=a.again)
