"""Calibrate the default bike set-up to what Martin & Nichols (2018) report, and write
problems/data/bike_calibration.json (read by problems.bike.Bike as its defaults).

Free: hip (saddle) position relative to the crank centre, the foot-angle profile (mean,
amplitude, phase) and the rider's pelvis orientation.  Fixed: 170 mm cranks, gait2392 segments, pelvic tilt -3 deg.  Targets: the
joint extension phases (hip 357->184, knee 339->166, ankle 51->261 deg) and, per muscle, the
shortening start/end crank angles and min/max lengths of Table 1.  Weighted least squares
(10 deg ~ 2 % of resting length).  Run in the project's environment: .venv/bin/python tools/calibrate_cycling_kinematics.py
"""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from problems.bike import CALIBRATION_FILE, Bike, GeometryError, LegGeometry, close_leg
from problems.martin_nichols import check_summary, kinematics_check

NAMES = ["hip_x", "hip_y", "foot_angle_mean_deg", "foot_angle_amplitude_deg", "foot_angle_phase_deg",
         "pelvis_tilt_deg"]
# 10 deg of timing ~ 2 % of resting length in excursion; absolute min/max lengths count less: the
# paper's values are ~10 % below the model's for hip and knee muscles in every pose, which no
# joint angles explain (its resting-length normalisation or scaled parameters must differ)
WEIGHT = {"shortening": 1 / 10.0, "extension": 3 / 10.0, "length_excursion_pct": 1 / 2.0,
          "length_min_pct": 1 / 10.0, "length_max_pct": 1 / 10.0}


# joint ranges a cyclist uses (and the geometry fit covers) [deg]: leaving them costs 5 per degree
PHYSIOLOGICAL = {"hip": (5.0, 115.0), "knee": (-120.0, -20.0), "ankle": (-35.0, 25.0)}


def range_penalty(bike):
    q = close_leg(bike, LegGeometry.gait2392(), np.radians(np.arange(0, 360, 2.0)))
    out = []
    for (lo, hi), qj in zip(PHYSIOLOGICAL.values(), q):
        d = np.degrees(qj)
        out += [5 * max(lo - d.min(), 0.0), 5 * max(d.max() - hi, 0.0)]
    return np.array(out)


def residuals(x):
    bike = replace(Bike(), **dict(zip(NAMES, x)))
    try:
        c = kinematics_check(bike, samples=720)
        penalty = range_penalty(bike)
    except GeometryError:
        return np.full(2 * 3 + 5 * 38 + 6, 50.0)
    key = c.quantity.where(~c.quantity.str.startswith(("shortening", "extension")),
                           c.quantity.str.split("_").str[0])
    return np.concatenate([key.map(WEIGHT).to_numpy() * c.difference.to_numpy(), penalty])


# bounds on the set-up; the joint-range penalty keeps the angles physiological
LOWER = np.array([-0.45, 0.40, -65, 0, 0, -50])
UPPER = np.array([0.15, 0.80, 0, 40, 360, 15])


def main(samples=400, seed=1):
    # coarse random search (the extremum timings make the cost landscape rugged), then least squares
    rng = np.random.default_rng(seed)
    xs = LOWER + (UPPER - LOWER) * rng.random((samples, len(NAMES)))
    costs = np.array([0.5 * np.sum(residuals(x) ** 2) for x in xs])
    best = None
    for x0 in xs[np.argsort(costs)[:4]]:
        r = least_squares(residuals, x0, x_scale=[0.05, 0.05, 10, 10, 45, 10], bounds=(LOWER - [0, 0, 0, 0, 360, 0],
                          UPPER + [0, 0, 0, 0, 360, 0]), diff_step=1e-3)
        print(f"from {np.round(x0, 3)}: cost {r.cost:.2f} at {np.round(r.x, 4)}")
        if best is None or r.cost < best.cost:
            best = r
    params = dict(zip(NAMES, map(float, best.x)))
    params["foot_angle_phase_deg"] %= 360.0
    bike = replace(Bike(), **params)
    summary = check_summary(kinematics_check(bike))
    q = close_leg(bike, LegGeometry.gait2392(), np.radians(np.arange(0, 360, 1.0)))
    summary["joint ranges [deg]"] = {j: [float(np.degrees(v.min())), float(np.degrees(v.max()))]
                                     for j, v in zip(("hip", "knee", "ankle"), q)}
    CALIBRATION_FILE.parent.mkdir(parents=True, exist_ok=True)
    CALIBRATION_FILE.write_text(json.dumps({
        "generated_by": "tools/calibrate_cycling_kinematics.py", "parameters": params,
        "targets": "Martin & Nichols 2018: joint extension phases and Table 1 (shortening windows, length ranges)",
        "agreement": summary}, indent=2) + "\n")
    print(json.dumps(params, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
