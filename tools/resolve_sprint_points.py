"""Re-solve every stored sprint point from its own stored on/off optimum, and rewrite its file.

For a change of the model that moves the optima a little (a sweep skips points already solved, so
their stored numbers would otherwise come from the old model): each point is one warm continuation
step of zero rpm from itself, then the free-STIM bound, re-simulation and energy balance as in a
sweep.  A point that fails to re-solve keeps its old file and is reported.

    .venv/bin/python tools/resolve_sprint_points.py [results/van_soest] [--model standard]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from problems.sprint_study import SprintStudySettings, solve_point
from problems.sweep import _write_atomic


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="results/van_soest")
    ap.add_argument("--model", default=None, help="only the points of this model")
    a = ap.parse_args(argv)
    study = SprintStudySettings()
    for f in sorted(Path(a.out, "points").glob("*.json")):
        old = json.loads(f.read_text())
        if not old.get("success") or (a.model and old["model"] != a.model):
            continue
        args = {"model": old["model"], "cadence_rpm": old["cadence_rpm"], "intervals": study.intervals}
        new = solve_point(args, seed=dict(old, key=old["key"]), study=study)
        new["key"] = old["key"]
        if new.get("success"):
            new["resolved_from_own_optimum"] = {"previous_on_off_power_W": old["on_off_power_W"]}
            _write_atomic(f, new)
            print(f"{f.name}: {old['on_off_power_W']:.2f} -> {new['on_off_power_W']:.2f} W "
                  f"(re-simulated {new['resimulated_on_off_power_W']:.2f} W), {new['time_s']:.0f} s", flush=True)
        else:
            print(f"{f.name}: did not re-solve ({new.get('status')}); kept the stored point", flush=True)


if __name__ == "__main__":
    main()
