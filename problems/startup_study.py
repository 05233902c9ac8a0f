"""The Raasch et al. (1997) start-up study: the optimal excitations and the four-group
phase-controlled strategy, their crank progress, forces, on/off timing and energy flow.

``run_startup`` writes to ``results/raasch/``.  Each strategy's optimum is stored as its NLP
vector (``solutions/<strategy>.json``); a later run with the same settings re-solves from it (a few
iterations, the optimum confirmed) instead of repeating the continuation, so the outputs can be
regenerated in about a minute.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from .startup import STRATEGIES, StartupProblem, StartupSettings
from .two_leg_crank import MUSCLE_SETS


class _StoredFailure:
    """A failed solve read back from disk (with ``skip_failed``): reported, not solved again."""

    def __init__(self, stored):
        self.strategy, self.success, self.status = stored["strategy"], False, stored["status"]
        self.history = stored.get("stages", [])

    def summary(self):
        return {"strategy": self.strategy, "success": False, "status": f"{self.status} (stored)",
                "stages": self.history}


def _solve_or_reuse(problem, strategy, path, force, skip_failed, log, optimal=None):
    """``optimal``: a converged optimal solution, from which the four-group strategy is continued
    (:meth:`StartupProblem.solve_four_group_from`) instead of solved from the ramp guess."""
    if path.exists() and not force:
        stored = json.loads(path.read_text())
        # compared as JSON sees them (tuples come back as lists)
        if stored.get("settings") == json.loads(json.dumps(asdict(problem.settings))):
            if not stored.get("success"):
                if skip_failed:
                    log(f"start-up ({strategy}): stored failure kept ({stored['status']})")
                    return _StoredFailure(stored)
            else:
                res = problem.resolve(stored, strategy, log=log)
                if res.success:
                    if "multipliers" not in stored:  # stored before multipliers were: add them
                        path.write_text(json.dumps(dict(res.to_dict(), stages=stored.get("stages", []))))
                    return res
                log(f"start-up ({strategy}): the stored optimum did not re-solve ({res.status}); solving anew")
    if strategy == "four_group" and optimal is not None and optimal.success:
        res = problem.solve_four_group_from(optimal, log=log)
    else:
        res = problem.solve(strategy=strategy, log=log)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(res.to_dict() if res.success else
                               {"settings": asdict(problem.settings), "strategy": strategy, "success": False,
                                "status": res.status, "stages": res.history}))
    return res


def run_startup(settings: StartupSettings | None = None, out="results/raasch", force=False, skip_failed=False,
                log=print):
    """Solve (or re-solve from stored optima) both strategies and write tables, figures and
    ``summary.json``; returns the summary.  ``skip_failed``: a stored failure of the same settings
    is reported instead of solved again."""
    settings = settings or StartupSettings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    problem = StartupProblem(settings)
    results = {}
    for strategy in STRATEGIES:
        results[strategy] = _solve_or_reuse(problem, strategy, out / "solutions" / f"{strategy}.json", force,
                                            skip_failed, log, optimal=results.get("optimal"))
    load = problem.model.load
    summary = {
        "settings": asdict(settings),
        "model": {
            "muscle_sets": list(MUSCLE_SETS), "fmax_scale": 1.25,
            "activation_time_constants_s": [problem.model.muscles.activation_dynamics.tau_act,
                                            problem.model.muscles.activation_dynamics.tau_deact],
            "effective_crank_inertia_kgm2": problem.model.crank_inertia_kgm2,
            "friction_torque_Nm": load.friction_torque_Nm,
            "load_source": (f"Monark-type ergometer: {load.rim_travel_per_crank_rev_m} m of rim per crank "
                            f"revolution (Monark's calibration), band {load.friction_force_N} N (Raasch et al.); "
                            f"flywheel {load.flywheel_inertia_kgm2} kg m^2 is our estimate (not published), "
                            f"x gear ratio^2 ({load.gear_ratio:.3f})^2 at the crank, plus both crank arms"),
        },
        "strategies": {},
    }
    tables = {}
    for strategy, res in results.items():
        s = res.summary()
        if res.success:
            tr = res.trajectory()
            tables[strategy] = dict(trajectory=tr, energy=res.first_cycle_energy(), on_off=res.on_off())
            s["resimulation"] = rs = res.resimulate()
            s["resimulation"]["relative_error"] = abs(rs["simulated_crank_progress_rad"] / rs["optimal_crank_progress_rad"] - 1)
            s["energy_balance_J"] = res.energy_balance()
        summary["strategies"][strategy] = s
    if all(results[k].success for k in STRATEGIES):
        summary["four_group_progress_relative_to_optimal"] = (results["four_group"].crank_progress_rad
                                                             / results["optimal"].crank_progress_rad)
    _write_tables(tables, out)
    from .startup_figures import make_figures
    make_figures(tables, out)
    summary["time_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    log(_report(summary))
    return summary


def _write_tables(tables, out):
    vel, forces, onoff, energy = [], [], [], []
    for strategy, t in tables.items():
        tr = t["trajectory"]
        vel.append(pd.DataFrame({"strategy": strategy, "time_s": tr.time_s, "crank_deg": tr.crank_deg,
                                 "crank_velocity_rad_s": tr.crank_velocity_rad_s}))
        first = tr[np.radians(tr.crank_deg - tr.crank_deg.iloc[0]) <= 2 * math.pi]
        forces.append(pd.DataFrame({"strategy": strategy, "time_s": first.time_s, "crank_deg": first.crank_deg,
                                    "right_tangential_force_N": first.right_tangential_force_N,
                                    "right_radial_force_N": first.right_radial_force_N,
                                    "left_tangential_force_N": first.left_tangential_force_N,
                                    "left_radial_force_N": first.left_radial_force_N}))
        onoff.append(t["on_off"].assign(strategy=strategy))
        energy.append(t["energy"].assign(strategy=strategy))
    if not tables:
        return
    pd.concat(vel).to_csv(out / "crank_velocity.csv", index=False, float_format="%.6g")
    pd.concat(forces).to_csv(out / "pedal_forces_first_cycle.csv", index=False, float_format="%.6g")
    pd.concat(onoff).to_csv(out / "excitation_on_off.csv", index=False, float_format="%.6g")
    pd.concat(energy).to_csv(out / "first_cycle_energy.csv", index=False, float_format="%.6g")


def _report(summary):
    lines = ["start-up (Raasch et al. 1997):"]
    for k, s in summary["strategies"].items():
        if s["success"]:
            rs = s["resimulation"]
            lines.append(f"  {k}: {s['crank_progress_rev']:.3f} rev in {summary['settings']['duration_s']:g} s, "
                         f"final {s['final_crank_velocity_rad_s']:.2f} rad/s, solve {s['solve_time_s']:.0f} s; "
                         f"re-simulated to {rs['t_end_s']:.2f} s: {rs['simulated_crank_progress_rad']:.3f} rad vs "
                         f"{rs['optimal_crank_progress_rad']:.3f} rad" + ("" if rs["completed"] else f" ({rs['stopped']})"))
        else:
            lines.append(f"  {k}: FAILED ({s['status']})")
    if "four_group_progress_relative_to_optimal" in summary:
        lines.append(f"  four-group / optimal crank progress: {summary['four_group_progress_relative_to_optimal']:.3f}")
    return "\n".join(lines)
