"""Open-loop stability of the stored sprint optima (results/van_soest/points) and what it does to
their re-simulation.

For each stored on/off point (phases), solved again at its own cadence from its stored seed (the
same NLP, started at the optimum): the mean crank power re-simulated in the exact model by single
shooting over one cycle (``SprintSolution.resimulate``, the check of SPEC 5), phase by phase, each
phase from the optimum's own state (``resimulate_by_phase``), and on the exact model's periodic
orbit under the optimal STIM (``periodic_orbit``: multiple shooting, Newton), with that orbit's
Floquet multipliers.  Writes
``orbit_stability.csv`` and ``orbit_stability.png`` next to the points folder.

Run: .venv/bin/python tools/orbit_stability.py [--folder results/van_soest] [--workers 2] [--points standard_60rpm,...]
(about 10 min for the 38 committed points on 2 quiet cores).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stored_point_runs import point_keys, point_run_parser, reported, resolved, run_over_points, save_table


def analyse(path):
    found = resolved(path)
    if found is None:
        return None
    prob, sol, row, point = found
    if not sol.success:
        return row
    p = sol.mean_power
    orbit = sol.periodic_orbit()
    mu = orbit.multipliers
    legs = prob.settings.legs
    row.update({"on_off_power_W": legs * p, "stored_on_off_power_W": point["on_off_power_W"],
                "single_shooting_power_W": legs * sol.resimulate(),
                "multiple_shooting_power_W": legs * sol.resimulate_by_phase(),
                "periodic_orbit_power_W": legs * orbit.mean_power if orbit.converged else None,
                "periodic_orbit_newton_iterations": orbit.newton_steps,
                "periodic_orbit_state_difference_rms": orbit.state_difference_rms,
                "largest_floquet_multiplier": float(np.abs(mu[0])),
                "second_floquet_multiplier": float(np.abs(mu[1]))})
    for k in ("single_shooting", "multiple_shooting", "periodic_orbit"):
        q = row[f"{k}_power_W"]
        row[f"{k}_error"] = None if q is None else q / row["on_off_power_W"] - 1
    return row


def describe(row):
    mu = row.get("largest_floquet_multiplier")
    if mu is None:
        return row["status"]
    orbit = row["periodic_orbit_error"]
    return (f"|mu| {mu:.3g}, one cycle {100 * row['single_shooting_error']:+.2f} %, phase by phase "
            f"{100 * row['multiple_shooting_error']:+.3f} %, periodic orbit "
            + ("not found" if orbit is None else f"{100 * orbit:+.3f} %"))


def figure(table, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for model, g in table.groupby("model"):
        g = g.sort_values("cadence_rpm")
        a.semilogy(g.cadence_rpm, g.largest_floquet_multiplier, "o-", label=model.replace("_", " "))
        line, = b.plot(g.cadence_rpm, 100 * g.single_shooting_error, "o-", label=f"{model.replace('_', ' ')}: one cycle")
        b.plot(g.cadence_rpm, 100 * g.multiple_shooting_error, "x--", color=line.get_color(),
               label=f"{model.replace('_', ' ')}: phase by phase")
        b.plot(g.cadence_rpm, 100 * g.periodic_orbit_error.astype(float), "s:", ms=4, color=line.get_color(),
               label=f"{model.replace('_', ' ')}: periodic orbit")
    a.axhline(1.0, color="k", lw=0.8)
    a.set(xlabel="cadence [rpm]", ylabel="largest |Floquet multiplier|",
          title="open-loop stability of the optimal cycle")
    for y in (-0.5, 0.5):
        b.axhline(y, color="k", lw=0.8, ls=":")
    b.set(xlabel="cadence [rpm]", ylabel="re-simulated − NLP power [%]", title="re-simulation, exact model")
    a.legend(fontsize=8)
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(folder="results/van_soest", workers=2, keys=None):
    folder = Path(folder)
    table = save_table(run_over_points(folder, analyse, describe, workers, keys=keys), folder / "orbit_stability.csv",
                       keys)
    figure(table.dropna(subset=["largest_floquet_multiplier"]), folder / "orbit_stability.png")
    print(f"wrote {folder / 'orbit_stability.csv'} and orbit_stability.png")


if __name__ == "__main__":
    ap = point_run_parser(__doc__)
    a = ap.parse_args()
    reported(ap, main, a.folder, a.workers, point_keys(a.points))
