"""Figures of the Raasch et al. start-up study (PNG, matplotlib without a screen)."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .two_leg_crank import MUSCLE_SETS  # noqa: E402

LABELS = {"optimal": "optimal excitations", "four_group": "four-group phase control"}
STYLE = {"optimal": "-", "four_group": "--"}


def _finish(fig, ax, path):
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def make_figures(tables, out):
    out = Path(out)
    if not tables:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for k, t in tables.items():
        tr = t["trajectory"]
        ax.plot(tr.time_s, tr.crank_velocity_rad_s, STYLE[k], label=LABELS[k])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("crank angular velocity [rad/s]")
    _finish(fig, ax, out / "crank_velocity.png")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for k, t in tables.items():
        tr = t["trajectory"]
        first = tr[np.radians(tr.crank_deg - tr.crank_deg.iloc[0]) <= 2 * math.pi]
        ax.plot(first.crank_deg, first.right_tangential_force_N, STYLE[k], color="C0", label=f"tangential, {LABELS[k]}")
        ax.plot(first.crank_deg, first.right_radial_force_N, STYLE[k], color="C3", label=f"radial, {LABELS[k]}")
    ax.set_xlabel("right crank angle [deg] (0 = top dead centre; start at -90)")
    ax.set_ylabel("right pedal force on the crank [N]")
    _finish(fig, ax, out / "pedal_forces_first_cycle.png")

    if "optimal" in tables:
        tr = tables["optimal"]["trajectory"]
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for j, m in enumerate(MUSCLE_SETS):
            ax.fill_between(tr.crank_deg, j, j + 0.8 * tr[f"{m}_right_excitation"], step="post", color="C0", alpha=0.7,
                            label="excitation" if j == 0 else None)
            ax.plot(tr.crank_deg, j + 0.8 * tr[f"{m}_right_activation"], color="k", lw=0.8,
                    label="activation" if j == 0 else None)
        ax.set_yticks(np.arange(len(MUSCLE_SETS)) + 0.4)
        ax.set_yticklabels(MUSCLE_SETS)
        ax.set_xticks(np.arange(-90, tr.crank_deg.iloc[-1] + 1, 90))
        ax.set_xlabel("right crank angle [deg] (0 = top dead centre, unwrapped from the start)")
        ax.set_title("optimal start-up: right leg", fontsize=9)
        _finish(fig, ax, out / "excitation_by_crank_angle.png")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.38
    x = np.arange(len(MUSCLE_SETS))
    for i, (k, t) in enumerate(tables.items()):
        e = t["energy"].set_index("set").loc[list(MUSCLE_SETS)]
        xx = x + (i - 0.5) * width
        ax.bar(xx, e.to_crank_J, width, color="C0", alpha=1.0 if i == 0 else 0.5,
               label=f"to crank, {LABELS[k]}")
        ax.bar(xx, e.to_limb_J, width, bottom=np.where(np.sign(e.to_limb_J) == np.sign(e.to_crank_J), e.to_crank_J, 0),
               color="C2", alpha=1.0 if i == 0 else 0.5, label=f"to limb, {LABELS[k]}")
        ax.plot(xx, e.net_muscle_energy_J, "k_", ms=10, label="net" if i == 0 else None)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xticks(x)
    ax.set_xticklabels(MUSCLE_SETS)
    ax.set_ylabel("energy over the first revolution [J] (both legs)")
    _finish(fig, ax, out / "first_cycle_energy.png")
