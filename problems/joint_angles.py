"""Measured joint angles over one crank cycle: CSV or OpenSim .mot/.sto -> JointTrajectory."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .bike import JointTrajectory

ALIASES = {"hip": ("hip", "hip_flexion_r", "hip_flexion", "hip_deg"),
           "knee": ("knee", "knee_angle_r", "knee_angle", "knee_deg"),
           "ankle": ("ankle", "ankle_angle_r", "ankle_angle", "ankle_deg")}


class KinematicsFileError(ValueError):
    pass


def _read_table(path: Path) -> pd.DataFrame:
    text = path.read_text().splitlines()
    if path.suffix.lower() in (".mot", ".sto"):
        try:
            start = next(i for i, line in enumerate(text) if line.strip().lower() == "endheader") + 1
        except StopIteration:
            raise KinematicsFileError(f"{path.name}: no 'endheader' line; not an OpenSim .mot/.sto file.")
        in_degrees = not any(line.strip().lower() == "indegrees=no" for line in text[:start])
        df = pd.read_csv(path, sep=r"\s+", skiprows=start)
        df.attrs["in_degrees"] = in_degrees
        return df
    df = pd.read_csv(path, comment="#")
    df.attrs["in_degrees"] = True
    return df


def load_joint_angles(path, cadence_rpm=120.0, harmonics=12, closure_tolerance_deg=5.0) -> JointTrajectory:
    """Hip, knee, ankle angles (OpenSim conventions, degrees unless a .mot says inDegrees=no) over one
    crank cycle, with a 'crank_angle_deg' column (0 = TDC) or a 'time' column spanning one cycle.

    Fails clearly on missing columns, NaNs, non-monotonic crank angle or time, a cadence <= 0, or a
    cycle whose end does not return to its start (within closure_tolerance_deg)."""
    path = Path(path)
    if not cadence_rpm > 0:
        raise KinematicsFileError(f"cadence must be > 0 rpm, got {cadence_rpm}.")
    if not path.exists():
        raise FileNotFoundError(f"kinematics file not found: {path}")
    df = _read_table(path)
    cols = {c.lower(): c for c in df.columns}
    found = {}
    for joint, names in ALIASES.items():
        hit = next((cols[n] for n in names if n in cols), None)
        if hit is None:
            raise KinematicsFileError(f"{path.name}: no {joint} column; expected one of {names} "
                                      f"(found {list(df.columns)}).")
        found[joint] = hit
    period = 60.0 / cadence_rpm
    if "crank_angle_deg" in cols:
        x = df[cols["crank_angle_deg"]].to_numpy(float)
        what = "crank_angle_deg"
        t = (x - x[0]) / 360.0 * period
        span_ok = 300.0 <= x[-1] - x[0] <= 360.0
    elif "time" in cols:
        x = df[cols["time"]].to_numpy(float)
        what = "time"
        t = x - x[0]
        span_ok = 0.8 * period <= t[-1] <= period * 1.0001
    else:
        raise KinematicsFileError(f"{path.name}: needs a 'crank_angle_deg' or a 'time' column.")
    data = {j: df[c].to_numpy(float) for j, c in found.items()}
    for name, values in [(what, x)] + list(data.items()):
        if np.isnan(values).any():
            rows = np.nonzero(np.isnan(values))[0][:5] + 1
            raise KinematicsFileError(f"{path.name}: column '{name}' has NaN values (data rows {list(rows)}).")
    if np.any(np.diff(x) <= 0):
        i = int(np.nonzero(np.diff(x) <= 0)[0][0]) + 1
        raise KinematicsFileError(f"{path.name}: '{what}' is not increasing at data row {i + 1}.")
    if not span_ok:
        raise KinematicsFileError(f"{path.name}: '{what}' must span one crank cycle at {cadence_rpm:g} rpm "
                                  f"(got {x[0]:g} to {x[-1]:g}).")
    to_rad = np.radians if df.attrs.get("in_degrees", True) else (lambda v: v)
    angles = {j: to_rad(v) for j, v in data.items()}
    # does the cycle close? compare the end with the start, extrapolating the last step
    for j, q in angles.items():
        gap = abs(np.degrees(q[-1] - q[0])) if t[-1] >= period * 0.999 else \
            abs(np.degrees(q[-1] + (q[-1] - q[-2]) / (t[-1] - t[-2]) * (period - t[-1]) - q[0]))
        if gap > closure_tolerance_deg:
            raise KinematicsFileError(f"{path.name}: the {j} angle does not return to its start over the cycle "
                                      f"(off by {gap:.1f} deg > {closure_tolerance_deg:g}); supply exactly one "
                                      f"crank cycle.")
    keep = t < period * (1 - 1e-9)
    return JointTrajectory.fit(period, t[keep], {j: q[keep] for j, q in angles.items()}, harmonics)
