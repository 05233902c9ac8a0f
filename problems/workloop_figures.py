"""Figures of the work-loop study (matplotlib, Agg)."""
from __future__ import annotations

import numpy as np


def _finish_crank_axes(fig, ax, path):
    """Common crank-angle axis, legend and file output of the power figures."""
    import matplotlib.pyplot as plt

    ax.set_xlim(0, 360)
    ax.set_xlabel("crank angle [deg] (0 = TDC)")
    ax.set_ylabel("power [W]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study_figures(results, net, leg, exp, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {r["label"]: r for r in results}
    crank = np.arange(360.0)
    # 1. work loops of VL and BFLH
    show = [k for k in ("VL", "BFLH") if k in by]
    if show:
        fig, axes = plt.subplots(1, len(show), figsize=(5 * len(show), 4), squeeze=False)
        for ax, k in zip(axes[0], show):
            r = by[k]
            L = np.array(r["mt_length_m"]) * 1000
            F = np.array(r["force_N"])
            ax.plot(np.append(L, L[0]), np.append(F, F[0]), color="C3")
            ax.set_xlabel("muscle-tendon length [mm]")
            ax.set_ylabel("tendon force [N]")
            ax.set_title(f"{k} work loop: {r['work_J']:.1f} J per cycle")
        fig.tight_layout()
        fig.savefig(out / "work_loops_VL_BFLH.png", dpi=110)
        plt.close(fig)
    # 2. power of VL and BFLH, BFLH split into hip and knee
    if show:
        fig, ax = plt.subplots(figsize=(7, 4))
        for k, c in zip(show, ("C0", "C3")):
            ax.plot(crank, by[k]["power_W"], color=c, lw=2, label=f"{k} muscle power")
        if "BFLH" in by:
            for j, ls in (("hip", "--"), ("knee", ":")):
                if j in by["BFLH"]["joint_power_W"]:
                    ax.plot(crank, by["BFLH"]["joint_power_W"][j], color="C3", ls=ls, label=f"BFLH at the {j}")
        ax.axhline(0, color="0.7", lw=0.8)
        _finish_crank_axes(fig, ax, out / "power_VL_BFLH.png")
    # 3. joint power by muscle for each joint
    fig, axes = plt.subplots(1, 3, figsize=(15, 4), sharey=True)
    for ax, j in zip(axes, ("hip", "knee", "ankle")):
        contrib = sorted(((r["label"], np.array(r["joint_power_W"][j])) for r in results if j in r["joint_power_W"]),
                         key=lambda kv: -np.abs(kv[1]).mean())
        for lab, v in contrib[:8]:
            ax.plot(crank, v, lw=1.2, label=lab)
        rest = sum((v for _, v in contrib[8:]), np.zeros(360))
        if len(contrib) > 8:
            ax.plot(crank, rest, color="0.6", lw=1, label=f"{len(contrib) - 8} others")
        ax.plot(crank, net[j], color="k", lw=2.2, label="net")
        ax.axhline(0, color="0.7", lw=0.8)
        ax.set_title(f"{j} joint power by muscle")
        ax.set_xlabel("crank angle [deg]")
        ax.set_xlim(0, 360)
        ax.legend(fontsize=7, ncol=2)
    axes[0].set_ylabel("power [W]")
    fig.tight_layout()
    fig.savefig(out / "joint_power_by_muscle.png", dpi=110)
    plt.close(fig)
    # 4. net joint and leg power with the experimental cycle averages marked
    fig, ax = plt.subplots(figsize=(8, 4.5))
    colors = {"hip": "C0", "knee": "C1", "ankle": "C2"}
    for j, v in net.items():
        ax.plot(crank, v, color=colors[j], lw=1.6, label=f"{j}: mean {v.mean():.0f} W")
        ax.axhline(exp["joint_power_avg_W"][j], color=colors[j], ls="--", lw=0.9)
    ax.plot(crank, leg, color="k", lw=2.4, label=f"leg: mean {leg.mean():.0f} W")
    ax.axhline(exp["leg_power_avg_W"], color="k", ls="--", lw=0.9, label="dashed: experimental cycle means")
    _finish_crank_axes(fig, ax, out / "joint_and_leg_power.png")
