"""Martin & Nichols (2018): 38 gait2392 muscles driven through pedalling kinematics at 120 rpm.

This module holds the study's data (Table 1, the experimental set-up) and the comparison of the
toolkit's cycling kinematics with what the paper reports.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from muscles.geometry import gait2392_path
from muscles.thelen2003 import gait2392
from .bike import Bike, LegGeometry, close_leg

DATA = Path(__file__).parent.parent / "muscles" / "data"
# the paper's joint extension phases [crank deg]: (start, end); extension = joint angle decreasing
# for hip flexion and ankle dorsiflexion, increasing for the knee
EXTENSION_PHASES = {"hip": (357.0, 184.0), "knee": (339.0, 166.0), "ankle": (51.0, 261.0)}


def table1() -> pd.DataFrame:
    return pd.read_csv(DATA / "martin_nichols2018_table1.csv", comment="#")


def setup() -> pd.DataFrame:
    return pd.read_csv(DATA / "martin_nichols2018_setup.csv", comment="#")


def _circ(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _extremum(theta_deg, y, kind):
    """Crank angle [deg] of the max or min of a periodic sampled curve, refined by a parabola."""
    i = int(np.argmax(y) if kind == "max" else np.argmin(y))
    n = len(y)
    y0, y1, y2 = y[(i - 1) % n], y[i], y[(i + 1) % n]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    step = theta_deg[1] - theta_deg[0]
    return float((theta_deg[i] + shift * step) % 360.0)


def kinematics_check(bike: Bike | None = None, leg: LegGeometry | None = None, samples=1440,
                     trajectory=None) -> pd.DataFrame:
    """Model vs paper: joint extension phases and each muscle's shortening window and length range.

    Uses the bike's leg closure, or a JointTrajectory (t = 0 at top dead centre) if given."""
    theta = np.linspace(0, 360, samples, endpoint=False)
    if trajectory is not None:
        q = trajectory.angles(theta / 360.0 * trajectory.period)
    else:
        qh, qk, qa = close_leg(bike or Bike(), leg or LegGeometry.gait2392(), np.radians(theta))
        q = {"hip": qh, "knee": qk, "ankle": qa}
    rows = []
    for joint, (start, end) in EXTENSION_PHASES.items():
        # extension: hip flexion angle decreases, knee angle increases, ankle (dorsiflexion +) decreases
        first, last = ("max", "min") if joint in ("hip", "ankle") else ("min", "max")
        for what, kind, paper in (("extension_start_deg", first, start), ("extension_end_deg", last, end)):
            model = _extremum(theta, q[joint], kind)
            rows.append({"item": joint, "quantity": what, "paper": paper, "model": model,
                         "difference": float(_circ(model - paper)), "unit": "deg"})
    for _, r in table1().iterrows():
        name = r.opensim_name
        mus = gait2392(name)
        lmt = gait2392_path(name).length(q)
        rel = 100 * lmt / float(mus.resting_mt_length[0])
        for what, value_model, paper, unit in (
                ("shortening_start_deg", _extremum(theta, lmt, "max"), r.short_start, "deg"),
                ("shortening_end_deg", _extremum(theta, lmt, "min"), r.short_end, "deg"),
                ("length_min_pct", float(rel.min()), r.len_min, "% resting"),
                ("length_max_pct", float(rel.max()), r.len_max, "% resting"),
                ("length_excursion_pct", float(rel.max() - rel.min()), r.len_max - r.len_min, "% resting")):
            diff = _circ(value_model - paper) if unit == "deg" else value_model - paper
            rows.append({"item": r.muscle, "quantity": what, "paper": float(paper), "model": float(value_model),
                         "difference": float(diff), "unit": unit})
    return pd.DataFrame(rows)


def check_summary(check: pd.DataFrame) -> dict:
    """Median and worst absolute differences per kind of quantity."""
    out = {}
    groups = {"joint extension phases [deg]": check.quantity.str.startswith("extension"),
              "muscle shortening windows [deg]": check.quantity.str.startswith("shortening"),
              "muscle length min/max [% resting]": check.quantity.isin(["length_min_pct", "length_max_pct"]),
              "muscle length excursion [% resting]": check.quantity == "length_excursion_pct"}
    for label, sel in groups.items():
        d = check[sel].difference.abs()
        worst = check[sel].loc[d.idxmax()]
        out[label] = {"median_abs": float(d.median()), "worst_abs": float(d.max()),
                      "worst": f"{worst['item']} {worst['quantity']}"}
    return out
