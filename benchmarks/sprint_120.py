"""Benchmark: the isokinetic sprint at 120 rpm by collocation vs the method of van Soest & Casius.

Baseline (same run, same exact model): forward simulation of the leg with scipy (Radau, hard
STIM switches, from the reference foot motion with passive muscles, power of the last of
``--cycles`` revolutions) and an evolutionary search over the 16 on/off crank angles with
``scipy.optimize.differential_evolution`` on 2 worker processes, stopped at a fixed wall-time
budget.  Most random patterns tear the leg apart (the forward simulation fails at a singular
posture), so the search, like the collocation, starts from the first-guess pattern
``GUESS_PATTERN_DEG``: the population is that pattern plus normal perturbations (sd ``--spread-deg``)
within +-90 deg of it.  Collocation: ``IsokineticSprint.solve_cold()`` from a cold start (free STIM and on/off on the
cold mesh, on/off remeshed), then the free-STIM bound; timed apart.
Both optima are then evaluated by the same forward simulation (5 revolutions) so that the powers
compare like with like.  Also timed: one new cadence (125 rpm) continued from the committed 120 rpm
point, bound and re-simulation included (``one_new_cadence``: what ``cyclingocp sprint --cadence
125`` does next to the stored sweep).

Writes results/benchmarks/sprint_120.json and .png.  Run: .venv/bin/python benchmarks/sprint_120.py
(about 1 min of collocation plus the baseline budget, 10 min by default).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from problems.sprint import GUESS_PATTERN_DEG, IsokineticSprint, ForwardSimulationError, SprintSettings

_PROBLEM = None


def _problem():
    global _PROBLEM  # one model per worker process, built on first use
    if _PROBLEM is None:
        _PROBLEM = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    return _PROBLEM


def angles_of(x, names):
    return {m: (float(x[2 * i]), float(x[2 * i + 1])) for i, m in enumerate(names)}


class ForwardObjective:
    """-(mean crank power, two legs) [W] of 16 on/off angles [deg].  A pattern whose simulation stops
    (the foot spins or the knee overextends) scores 1000 (1 - the fraction of the simulation it
    survived): worse than any feasible pattern, and graded so that the search can move towards
    feasibility.  The budget holds within a generation too: past ``deadline`` (``time.time()``) a
    pattern is not simulated (scores 1000, so it replaces no member of the population), and a
    simulation is stopped after ``evaluation_cap_s`` and scored as one that stopped there (a pattern
    near a singular posture took the stiff integrator minutes, and the search's last generation,
    whose budget was checked only between generations, overran a 600 s budget by over 20 min)."""

    def __init__(self, cycles, deadline=None, evaluation_cap_s=None):
        self.cycles, self.deadline, self.evaluation_cap_s = cycles, deadline, evaluation_cap_s

    def __call__(self, x):
        prob = _problem()
        now = time.time()
        if self.deadline is not None and now > self.deadline:
            return 1000.0
        ends = [d for d in (self.deadline, self.evaluation_cap_s and now + self.evaluation_cap_s) if d]
        try:
            return -prob.settings.legs * prob.forward_power(angles_of(x, prob.model.names), cycles=self.cycles,
                                                            deadline=min(ends) if ends else None)
        except ForwardSimulationError as exc:
            return 1000.0 * (1.0 - exc.t / (self.cycles * prob.period))


def plot(result, path):
    """Best power found vs wall time: the evolutionary search against the collocation solve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b, c = result["baseline"], result["collocation"]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    t = [0.0] + [h["time_s"] for h in b["history"]]
    pw = [max(b["guess_pattern_power_W"], 0.0)] + [max(h["best_power_W"], 0.0) for h in b["history"]]
    ax.step(t, pw, where="post", label=f"forward simulation + differential evolution ({b['evaluations']} evaluations)")
    ax.plot([c["time_s"]], [c["on_off_power_W"]], "o", color="C3", label="direct collocation (cold start)")
    ax.set_xlabel("wall time [s] (2 cores)")
    ax.set_ylabel("best mean crank power, two legs [W]")
    ax.set_title("Sprint at 120 rpm: 16 on/off crank angles")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def one_new_cadence(cadence_rpm=125.0, stored=Path("results/van_soest/points/standard_120rpm.json")):
    """What ``cyclingocp sprint --cadence 125`` does beside the committed sweep: the point continued
    from its nearest stored neighbour (120 rpm), with its free-STIM bound and re-simulation."""
    from problems.sprint_study import solve_point

    t = time.perf_counter()
    r = solve_point({"model": "standard", "cadence_rpm": cadence_rpm, "intervals": 60},
                    seed=dict(json.loads(stored.read_text()), key=stored.stem))
    if not r.get("success"):
        raise SystemExit(f"{cadence_rpm:g} rpm from {stored.name} failed: {r.get('status')}")
    steps = r.get("continuation", [])
    return {"cadence_rpm": cadence_rpm, "seeded_by": stored.stem, "time_s": time.perf_counter() - t,
            "on_off_s": sum(st.get("build_and_solve_time_s", 0.0) for st in steps),
            "continuation_steps": len(steps), "iterations": sum(st.get("iterations", 0) for st in steps),
            "free_bound_s": r.get("free_bound_solve_s"), "on_off_power_W": r["on_off_power_W"],
            "resimulated_on_off_power_W": r["resimulated_on_off_power_W"], "free_power_W": r["free_power_W"]}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/benchmarks/sprint_120.json")
    p.add_argument("--replot", action="store_true", help="only redraw the figure from an existing --out file")
    p.add_argument("--budget-s", type=float, default=600.0, help="wall-time budget of the baseline search [s]")
    p.add_argument("--cycles", type=int, default=2, help="revolutions per baseline evaluation (power of the last)")
    p.add_argument("--popsize", type=int, default=5, help="differential_evolution popsize (x 16 individuals)")
    p.add_argument("--evaluation-cap-s", type=float, default=60.0,
                   help="wall time [s] after which one baseline simulation is stopped (scored as failed there)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--spread-deg", type=float, default=20.0, help="sd of the initial population around the guess")
    args = p.parse_args(argv)
    if args.replot:
        plot(json.loads(Path(args.out).read_text()), Path(args.out).with_suffix(".png"))
        return

    t0 = time.perf_counter()
    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    free, on_off = prob.solve_cold()  # free STIM and on/off on the cold mesh, on/off remeshed
    t_on_off = time.perf_counter() - t0
    if not on_off.success:
        raise SystemExit(f"collocation failed: {on_off.status}")
    bound = prob.solve_free_bound(on_off)
    t_colloc = time.perf_counter() - t0
    t_free = free.solve_time + sum(st.get("build_and_solve_time_s", 0.0) for st in free.stages)
    t_cold_mesh = sum(h.get("build_and_solve_time_s", 0.0) for h in on_off.order_history)  # with the order update
    t_remesh = on_off.solve_time + sum(st.get("build_and_solve_time_s", 0.0) for st in on_off.stages[1:])
    stages_s = {  # building included; the bound is a check of the on/off optimum, not part of it
        "model_and_guess_s": t_on_off - t_free - t_cold_mesh - t_remesh, "free_stim_s": t_free,
        "on_off_cold_mesh_s": t_cold_mesh, "on_off_remesh_s": t_remesh, "free_bound_s": bound.solve_time}
    colloc = {"time_s": t_colloc, "on_off_time_s": t_on_off, "stages_s": stages_s,
              "cold_intervals": prob.settings.cold_intervals, "intervals": prob.settings.intervals,
              "on_off_power_W": on_off.mean_power_legs,
              "free_bound_status": bound.status, "free_bound_power_W": bound.mean_power_legs if bound.success else None,
              "on_off_deg": on_off.on_off_angles()}
    print(f"collocation: on/off {t_on_off:.0f} s ({colloc['on_off_power_W']:.1f} W), with the bound {t_colloc:.0f} s",
          flush=True)
    continued = one_new_cadence()
    print(f"125 rpm continued from the stored 120 rpm point: {continued['time_s']:.0f} s, "
          f"{continued['on_off_power_W']:.1f} W", flush=True)

    prob = _problem()
    names = prob.model.names
    history = []
    tb = time.perf_counter()
    evaluations = [0]

    def stop(intermediate_result):
        evaluations[0] = int(intermediate_result.nfev)
        history.append({"time_s": time.perf_counter() - tb, "evaluations": int(intermediate_result.nfev),
                        "best_power_W": float(-intermediate_result.fun)})
        print(f"  baseline {history[-1]['time_s']:5.0f} s, {history[-1]['evaluations']} evaluations, best "
              f"{history[-1]['best_power_W']:.1f} W", flush=True)
        return time.perf_counter() - tb > args.budget_s

    centre = np.array([GUESS_PATTERN_DEG[m] for m in names], float).ravel()
    bounds = [(c - 90.0, c + 90.0) for c in centre]
    rng = np.random.default_rng(args.seed)
    population = centre + rng.normal(0.0, args.spread_deg, (args.popsize * 16, 16))
    population[0] = centre
    population = np.clip(population, [b[0] for b in bounds], [b[1] for b in bounds])
    guess_power = -ForwardObjective(args.cycles)(centre)
    print(f"baseline start: the guess pattern gives {guess_power:.1f} W", flush=True)
    objective = ForwardObjective(args.cycles, deadline=time.time() + args.budget_s - (time.perf_counter() - tb),
                                 evaluation_cap_s=args.evaluation_cap_s)
    de = differential_evolution(objective, bounds, init=population, maxiter=100000, tol=0.0,
                                seed=args.seed, workers=2, updating="deferred", polish=False, callback=stop)
    t_base = time.perf_counter() - tb
    best = angles_of(de.x, names)
    check_cycles = 5
    try:  # the search's best may itself be a pattern whose simulation stops (none feasible within the budget)
        base_power, base_stopped = prob.settings.legs * prob.forward_power(best, cycles=check_cycles), None
    except ForwardSimulationError as exc:
        base_power, base_stopped = None, str(exc)
    colloc_forward = prob.settings.legs * prob.forward_power(colloc["on_off_deg"], cycles=check_cycles)
    result = {
        "cadence_rpm": 120.0,
        "collocation": {**colloc, "forward_power_W": colloc_forward},
        "baseline": {"method": "scipy Radau forward simulation + differential_evolution over 16 on/off angles",
                     "budget_s": args.budget_s, "evaluation_cap_s": args.evaluation_cap_s,
                     "guess_pattern_power_W": guess_power,
                     "initial_spread_deg": args.spread_deg, "time_s": t_base, "evaluations": int(de.nfev),
                     "cycles_per_evaluation": args.cycles, "popsize": args.popsize, "seed": args.seed,
                     "best_power_W_search": float(-de.fun), "forward_power_W": base_power,
                     "forward_simulation_stopped": base_stopped, "on_off_deg": best,
                     "history": history},
        "one_new_cadence_continued": continued,
        "forward_check_cycles": check_cycles,
        "ratio_time_baseline_over_collocation": t_base / t_colloc,
        "power_baseline_over_collocation": None if base_power is None else base_power / colloc_forward,
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(), "cores": 2},
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    plot(result, out.with_suffix(".png"))
    found = f"{base_power:.1f} W" if base_power is not None else f"no pattern that completes the cycles ({base_stopped})"
    print(f"baseline: {t_base:.0f} s, {de.nfev} evaluations, {found}; collocation {t_colloc:.0f} s, "
          f"{colloc_forward:.1f} W (forward simulation of both); wrote {out}")


if __name__ == "__main__":
    main()
