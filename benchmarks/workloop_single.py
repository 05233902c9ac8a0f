"""Benchmark: the single-muscle on/off work loop by collocation vs the method Martin & Nichols used.

Baseline (same run, same exact Thelen model from `muscles`): forward Euler at 24 kHz and an
exhaustive search of onset and offset on a 1 degree grid, vectorised with numpy over all
360 x 359 onset/offset pairs, 1 warm-up cycle + 1 measured cycle.
Collocation: `WorkLoop.solve_on_off()` from a cold start (building the problem included),
seeded only by the steady state of "stimulate while shortening".

Writes results/benchmarks/workloop_single.json.  Run: make benchmark (takes a few minutes).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from muscles import gait2392
from problems.kinematics import sinusoid
from problems.workloop import WorkLoop, WorkLoopSettings


def euler_grid_search(mus, kin, tau_act, tau_deact, rate_hz=24000.0, step_deg=1.0, cycles=2, log=print):
    """Forward Euler at `rate_hz` for every (onset, offset) pair on a `step_deg` grid; returns
    (best work [J], onset_deg, offset_deg, work matrix)."""
    P = kin.period
    n_steps = int(round(P * rate_hz))
    dt = P / n_steps
    on_deg = np.arange(0.0, 360.0, step_deg)
    dur_deg = np.arange(step_deg, 360.0, step_deg)
    onset, duration = [g.ravel() for g in np.meshgrid(on_deg, dur_deg, indexing="ij")]
    n = onset.size
    lopt = mus.optimal_fiber_length[0]
    fmax = mus.max_isometric_force[0]
    vscale = mus.max_contraction_velocity[0] * lopt
    amin = mus.minimum_activation
    a = np.full(n, amin)
    lm = np.full(n, lopt)
    act = mus.activation_dynamics
    work = np.zeros(n)
    t_cycle = np.arange(n_steps) * dt
    lmt_all, vmt_all = kin.length(t_cycle), kin.velocity(t_cycle)
    deg_all = t_cycle / P * 360.0
    report = max(n_steps * cycles // 10, 1)
    step = 0
    np.seterr(all="ignore")  # diverging pairs overflow; they are counted and excluded below
    for c in range(cycles):
        for k in range(n_steps):
            u = (np.mod(deg_all[k] - onset, 360.0) < duration).astype(float)
            a_c = np.clip(a, amin, 1.0)
            cos_phi = mus.cos_pennation(lm)
            ft = mus.tendon_force_length((lmt_all[k] - lm * cos_phi) / mus.tendon_slack_length[0] - 1)
            lnorm = lm / lopt
            active = ft / cos_phi - mus.passive_force_length(lnorm)
            v = mus.norm_fiber_velocity_from_force(a_c, mus.active_force_length(lnorm), active)
            if c == cycles - 1:
                work += ft * fmax * (-vmt_all[k]) * dt
            a = a + dt * act.derivative(u, a)
            lm = lm + dt * v * vscale
            step += 1
            if step % report == 0:
                log(f"  baseline: {100 * step / (n_steps * cycles):.0f} % of {n_steps * cycles} Euler steps "
                    f"x {n} onset/offset pairs")
    valid = np.isfinite(work)
    if not valid.any():
        raise RuntimeError("forward Euler diverged for every onset/offset pair")
    if not valid.all():
        log(f"  baseline: forward Euler diverged for {np.count_nonzero(~valid)} of {n} pairs (excluded)")
    best = int(np.argmax(np.where(valid, work, -np.inf)))
    return float(work[best]), float(onset[best]), float(np.mod(onset[best] + duration[best], 360.0)), work


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/benchmarks/workloop_single.json")
    p.add_argument("--step-deg", type=float, default=1.0, help="grid step of the baseline search [deg]")
    args = p.parse_args(argv)
    muscle, tau_act, tau_deact = "vas_lat_r", 0.010, 0.040
    mus = gait2392(muscle, activation_time_constant=tau_act, deactivation_time_constant=tau_deact)
    kin = sinusoid(float(mus.resting_mt_length[0]), 0.04, 2.0)

    # collocation, cold start, building included; best of 3 for the timing, the first run's answer
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        colloc = WorkLoop(mus, kin, WorkLoopSettings(tau_act=tau_act, tau_deact=tau_deact)).solve_on_off()
        times.append(time.perf_counter() - t0)
        if not colloc.success:
            raise SystemExit(f"collocation failed: {colloc.status}")
    timing = colloc.timing()
    print(f"collocation: {colloc.work:.5f} J, onset {timing['onset_deg']:.2f} deg, offset {timing['offset_deg']:.2f} deg, "
          f"{min(times):.3f} s (best of 3), IPOPT {colloc.status} in {colloc.solution.iterations} iterations")

    t0 = time.perf_counter()
    w_base, on_base, off_base, _ = euler_grid_search(mus, kin, tau_act, tau_deact, step_deg=args.step_deg)
    t_base = time.perf_counter() - t0
    print(f"baseline:    {w_base:.5f} J, onset {on_base:.0f} deg, offset {off_base:.0f} deg, {t_base:.1f} s")

    result = {
        "problem": f"{muscle}, Thelen2003 tau {tau_act * 1e3:g}/{tau_deact * 1e3:g} ms, l_MT +-4 % at 2 Hz, one onset/offset",
        "collocation_s": min(times), "collocation_runs_s": times,
        "baseline_s": t_base, "ratio": t_base / min(times),
        "work_collocation_J": colloc.work, "work_baseline_J": w_base,
        "work_relative_difference": (w_base - colloc.work) / colloc.work,
        "onset_deg_collocation": timing["onset_deg"], "offset_deg_collocation": timing["offset_deg"],
        "onset_deg_baseline": on_base, "offset_deg_baseline": off_base,
        "collocation": {"scheme": "radau3", "intervals": 60, "ipopt_status": colloc.status,
                        "iterations": colloc.solution.iterations},
        "baseline": {"method": "forward Euler 24 kHz, exhaustive onset x offset search",
                     "grid_deg": args.step_deg, "pairs": int((360 / args.step_deg) * (360 / args.step_deg - 1)),
                     "cycles": "1 warm-up + 1 measured"},
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(), "cores": 2},
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"ratio baseline/collocation = {result['ratio']:.0f}; wrote {out}")


if __name__ == "__main__":
    main()
