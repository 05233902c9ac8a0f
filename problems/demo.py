"""The foundation's end-to-end job: one gait2392 muscle (vas_lat_r, Thelen, tau 10/40 ms) on a
sinusoidal length change, maximal net work per cycle with free excitation and with one
onset/offset; results re-simulated with an independent integrator."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from muscles import gait2392
from .kinematics import sinusoid
from .workloop import WorkLoop, WorkLoopSettings


def run_demo(out="results/demo", muscle="vas_lat_r", frequency_hz=2.0, amplitude=0.04, tau_act=0.010,
             tau_deact=0.040, intervals=60, log=print):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    mus = gait2392(muscle)
    l0 = float(mus.resting_mt_length[0])
    kin = sinusoid(l0, amplitude, frequency_hz)
    settings = WorkLoopSettings(tau_act=tau_act, tau_deact=tau_deact, intervals=intervals)
    wl = WorkLoop(mus, kin, settings)
    log(f"[1/3] {muscle}: l_MT = {l0 * 1000:.1f} mm x (1 + {amplitude:g} sin(2 pi {frequency_hz:g} t)), "
        f"tau {tau_act * 1000:g}/{tau_deact * 1000:g} ms, {intervals} intervals, solving ...")
    results = wl.solve()
    summary = {"muscle": muscle, "model": "Thelen2003 (OpenSim 4.x form; smooth for collocation)",
               "model_file": "muscles/data/gait2392_thelen2003muscle.osim",
               "mt_length_mean_m": l0, "relative_amplitude": amplitude, "frequency_hz": frequency_hz,
               "cycle_s": kin.period, "tau_act_s": tau_act, "tau_deact_s": tau_deact,
               "mesh_intervals": intervals, "transcription": settings.scheme, "formulations": {}}
    for kind, res in results.items():
        entry = res.summary()
        if res.success and kind != "free_uniform_mesh":
            log(f"[2/3] re-simulating the {kind} optimum with scipy (Radau, exact OpenSim-form model) ...")
            w_sim = res.resimulate()
            entry["resimulated_work_J"] = w_sim
            entry["resimulation_relative_difference"] = (w_sim - res.work) / res.work
        summary["formulations"][kind] = entry
    ok = results["free"].success and results["on_off"].success
    if ok:
        summary["on_off_over_free"] = results["on_off"].work / results["free"].work
    summary["total_time_s"] = time.perf_counter() - t_start
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    for kind in ("free", "on_off"):
        if results[kind].success:
            results[kind].trajectory().to_csv(out / f"trajectory_{kind}.csv", index=False)
    log("[3/3] writing figures ...")
    if ok:
        plot_work_loops(results, out / "work_loop.png", muscle)
    for kind, e in summary["formulations"].items():
        if kind == "free_uniform_mesh":
            continue
        if e["success"]:
            timing = (f", onset {e['onset_deg']:.1f} deg, offset {e['offset_deg']:.1f} deg"
                      if kind == "on_off" else "")
            log(f"  {kind:7s} work {e['work_J']:.4f} J, mean power {e['mean_power_W']:.3f} W{timing}; "
                f"IPOPT {e['ipopt_status']} in {e['iterations']} it, re-simulated {e['resimulated_work_J']:.4f} J")
        else:
            log(f"  {kind:7s} FAILED: IPOPT {e['ipopt_status']}")
    log(f"wrote {out}/summary.json ({summary['total_time_s']:.1f} s)")
    return summary


def plot_work_loops(results, path, muscle):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    styles = {"free": dict(color="0.35", lw=2.5, label="free excitation (bound)"),
              "on_off": dict(color="C3", lw=1.5, ls="--", label="one onset/offset")}
    for kind in ("free", "on_off"):
        res = results[kind]
        tr = res.trajectory(721).sort_values("time_s")
        st = styles[kind]
        axes[0].plot(tr.mt_length_m * 1000, tr.tendon_force_N, **st)
        phase_deg = np.mod(tr.time_s, res.problem.period) / res.problem.period * 360
        order = np.argsort(phase_deg.values)
        axes[1].plot(phase_deg.values[order], tr.excitation.values[order], color=st["color"], lw=1.2,
                     ls=st.get("ls", "-"), label=f"excitation, {kind}")
        axes[1].plot(phase_deg.values[order], tr.activation.values[order], color=st["color"], lw=2.5, alpha=0.5,
                     label=f"activation, {kind}")
    axes[0].set_xlabel("muscle-tendon length [mm]")
    axes[0].set_ylabel("tendon force [N]")
    axes[0].set_title(f"{muscle}: work loop (counter-clockwise = positive work)")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("cycle [deg] (length = mean at 0, maximal at 90)")
    axes[1].set_ylabel("excitation / activation [-]")
    axes[1].set_xlim(0, 360)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
