"""Figures of the van Soest & Casius study (PNG, matplotlib without a screen)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LABELS = {"standard": "with activation dynamics", "no_activation_dynamics": "without activation dynamics"}


def _crank_axis(ax):
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 90))
    ax.set_xlabel("crank angle [deg] (0 = top dead centre)")


def _save(fig, ax, path, xlabel=None, ylabel=None, legend_loc="best"):
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if legend_loc == "outside":  # below the axes: both models' curves fill the plot
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
    else:
        ax.legend(fontsize=7, loc=legend_loc)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight" if legend_loc == "outside" else None)
    plt.close(fig)


def make_figures(results, table, summary, settings, out: Path):
    out = Path(out)
    ok = table[table.success]
    # power-cadence: points whose re-simulation misses the tolerance as open circles
    fig, ax = plt.subplots(figsize=(6, 5.2))
    tol = 100 * settings.resimulation_tolerance
    for m in settings.models:
        t = ok[ok.model == m].sort_values("cadence_rpm")
        if t.empty:
            continue
        good, bad = t[t.resimulation_ok], t[~t.resimulation_ok]
        orbit = good.resimulation_method == "periodic orbit"  # one cycle from the start did not return to it
        ax.plot(t.cadence_rpm, t.on_off_power_W, "-", lw=1)
        color = ax.lines[-1].get_color()
        ax.plot(good.cadence_rpm[~orbit], good.on_off_power_W[~orbit], "o", color=color, label=f"on/off, {LABELS[m]}")
        if orbit.any():
            ax.plot(good.cadence_rpm[orbit], good.on_off_power_W[orbit], "s", color=color, ms=5,
                    label=f"on/off, {LABELS[m]}, re-simulated on its periodic orbit (one cycle did not return)")
        ax.plot(t.cadence_rpm, t.free_power_W, ":", color=color, label=f"free STIM, {LABELS[m]}")
        if not bad.empty:
            ax.plot(bad.cadence_rpm, bad.on_off_power_W, "o", mfc="none", color=color,
                    label=f"on/off, re-simulation off by > {tol:g} %")
        # the local optima that another branch replaced (sprint_study.follow_branch)
        other = sorted((r["cadence_rpm"], r["other_branch"]["on_off_power_W"]) for r in results.values()
                       if r and r.get("model") == m and r.get("success") and r.get("other_branch"))
        if other:
            ax.plot(*zip(*other), "x", color=color, alpha=0.6, label=f"on/off, other local optimum, {LABELS[m]}")
        opt = summary["models"][m]
        # a star only for an optimum inside the solved cadences (at an edge it may lie beyond them)
        if opt.get("optimal_cadence_rpm") and not opt.get("optimum_at_sweep_edge"):
            ax.plot(opt["optimal_cadence_rpm"], opt["max_power_W"], "k*", ms=12)
    _save(fig, ax, out / "power_cadence.png", "cadence [rpm]", "mean crank power, two legs [W]", legend_loc="outside")
    # vasti on/off vs cadence
    fig, ax = plt.subplots(figsize=(6, 4))
    for m in settings.models:
        t = ok[ok.model == m].sort_values("cadence_rpm")
        if t.empty:
            continue
        on = np.unwrap(np.radians(t.vasti_on_deg.astype(float)))
        ax.plot(t.cadence_rpm, np.degrees(on), "o-", label=f"VAS on, {LABELS[m]}")
        off = np.unwrap(np.radians(t.vasti_off_deg.astype(float)))  # 4 deg at 180 rpm, 359.9 at 190
        ax.plot(t.cadence_rpm, np.degrees(off), "s--", color=ax.lines[-1].get_color(), label=f"VAS off, {LABELS[m]}")
    _save(fig, ax, out / "vasti_on_off_vs_cadence.png", "cadence [rpm]", "crank angle [deg]")
    # vasti CE velocity at each model's optimal cadence
    fig, ax = plt.subplots(figsize=(6, 4))
    v_opt = summary["vasti_ce_velocity_of_max_power_lopt_s"]
    for m in settings.models:
        c = summary["models"][m].get("optimal_cadence_rpm")
        r = next((r for r in results.values() if r and r.get("success") and r["model"] == m
                  and r["cadence_rpm"] == c), None)
        if r is None:
            continue
        tr = r["trajectory"]
        ax.plot(tr["crank_deg"], tr["VAS_ce_velocity_lopt_s"], ".", ms=2, label=f"{LABELS[m]} ({c:g} rpm)")
    ax.axhline(v_opt, color="k", ls="--", label=f"velocity of maximal CE power ({v_opt:.2f} l_opt/s)")
    _crank_axis(ax)
    _save(fig, ax, out / "vasti_ce_velocity.png", ylabel="VAS contractile-element velocity [l_opt/s] (shortening < 0)")
    # pedal forces at 120 rpm
    fig, ax = plt.subplots(figsize=(6, 4))
    for m in settings.models:
        r = results.get(f"{m}_120rpm")
        if not (r and r.get("success")):
            continue
        tr = r["trajectory"]
        ax.plot(tr["crank_deg"], tr["tangential_force_N"], ".", ms=2, label=f"tangential, {LABELS[m]}")
        ax.plot(tr["crank_deg"], tr["radial_force_N"], ".", ms=2, label=f"radial (outward +), {LABELS[m]}")
    _crank_axis(ax)
    _save(fig, ax, out / "pedal_forces_120rpm.png", ylabel="pedal force, one leg [N]")
    # power vs Hatze's rate constant (the homotopy to gamma = STIM at 120 rpm)
    rate = summary.get("hatze_rate_120rpm")
    if rate:
        fig, ax = plt.subplots(figsize=(6, 4))
        finite = [r for r in rate if r["hatze_m_per_s"] is not None]
        ax.semilogx([r["hatze_m_per_s"] for r in finite], [r["on_off_power_W"] for r in finite], "o-",
                    label="Hatze activation, rate constant m (standard m = 11.25 1/s)")
        for r in rate:
            if r["hatze_m_per_s"] is None:
                hard = r.get("switches", "smooth") != "smooth"
                ax.axhline(r["on_off_power_W"], color="k", ls="-" if hard else "--",
                           label=f"without activation dynamics (gamma = c STIM), {'hard' if hard else 'smooth'} switches")
        _save(fig, ax, out / "power_vs_hatze_rate_120rpm.png", "Hatze rate constant m [1/s]",
              "mean crank power at 120 rpm, two legs [W]")
