"""Muscle-tendon geometry for cycling: polynomial fits of OpenSim's paths.

`data/gait2392_cycling_geometry.csv` (Martin & Nichols' model) and
`data/gait10dof18musc_cycling_geometry.csv` (OpenSim's planar 9-muscle-per-leg demonstration
model, whose muscle set matches Raasch et al. 1997's nine sets) hold OpenSim's l_MT and moment
arms (exported by tools/opensim_geometry_export.py).  Each muscle's length is fitted with a polynomial of only the
joints it crosses (as in current predictive-simulation work); moment arms are its exact
derivatives r_j = -dl_MT/dq_j, fitted jointly with the length.  The polynomial degree is the
lowest that meets the accuracy targets on configurations held out of the fit.

Angles in rad with OpenSim's conventions (hip flexion +, knee flexion -, ankle dorsiflexion +).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from .opensim_model import MuscleNotFoundError

DATA = Path(__file__).parent / "data"
GEOMETRY_FILE = DATA / "gait2392_cycling_geometry.csv"
GAIT10DOF18MUSC_GEOMETRY_FILE = DATA / "gait10dof18musc_cycling_geometry.csv"
JOINTS = ("hip", "knee", "ankle")
TARGET_LENGTH_RMS = 0.3e-3  # m, selection target (the tests require < 0.5 mm)
TARGET_MOMENT_ARM_RMS = 1.5e-3  # m (tests: < 2 mm)


@dataclass(frozen=True)
class PolynomialPath:
    muscle: str
    joints: tuple
    exponents: np.ndarray  # (terms, joints)
    coefficients: np.ndarray  # (terms,)
    center: np.ndarray  # rad
    scale: np.ndarray  # rad
    holdout_length_rms: float = np.nan  # m
    holdout_moment_arm_rms: float = np.nan  # m, over the joints crossed

    @property
    def degree(self):
        return int(self.exponents.sum(axis=1).max())

    def _x(self, angles):
        return [(angles[j] - c) / s for j, c, s in zip(self.joints, self.center, self.scale)]

    def length(self, angles):
        """l_MT [m] from a dict {'hip': q, 'knee': q, 'ankle': q} (rad; arrays or CasADi symbols)."""
        x = self._x(angles)
        out = 0.0
        for e, c in zip(self.exponents, self.coefficients):
            term = c
            for xi, p in zip(x, e):
                if p:
                    term = term * xi ** int(p)
            out = out + term
        return out

    def moment_arms(self, angles):
        """{joint: -dl_MT/dq_joint [m]} for the joints crossed (others are zero)."""
        x = self._x(angles)
        out = {}
        for k, j in enumerate(self.joints):
            d = 0.0
            for e, c in zip(self.exponents, self.coefficients):
                if e[k] == 0:
                    continue
                term = c * e[k] / self.scale[k]
                for i, (xi, p) in enumerate(zip(x, e)):
                    pw = int(p) - (1 if i == k else 0)
                    if pw:
                        term = term * xi ** pw
                d = d + term
            out[j] = -d
        return out

    def lengthening_velocity(self, angles, angular_velocities):
        """v_MT [m/s] = -sum_j r_j qdot_j."""
        ma = self.moment_arms(angles)
        return -sum(ma[j] * angular_velocities[j] for j in self.joints)


def _exponents(n_joints, degree):
    return np.array([e for e in itertools.product(range(degree + 1), repeat=n_joints) if sum(e) <= degree])


def _design(x, exps, scale):
    """Rows for lengths and for moment arms (-d/dq) of each joint."""
    n = x.shape[0]
    A = np.ones((n, len(exps)))
    for t, e in enumerate(exps):
        for i, p in enumerate(e):
            A[:, t] *= x[:, i] ** p
    D = []
    for k in range(x.shape[1]):
        Dk = np.zeros((n, len(exps)))
        for t, e in enumerate(exps):
            if e[k] == 0:
                continue
            col = e[k] / scale[k] * np.ones(n)
            for i, p in enumerate(e):
                col *= x[:, i] ** (p - (1 if i == k else 0))
            Dk[:, t] = -col
        D.append(Dk)
    return A, D


def fit_path(table: pd.DataFrame, muscle: str, max_degree=9) -> PolynomialPath:
    g = table[table.muscle == muscle]
    if g.empty:
        raise MuscleNotFoundError(f"no geometry for muscle '{muscle}' in this table; it has "
                                  f"{sorted(table.muscle.unique())}.")
    fit, hold = g[g.set == "fit"], g[g.set == "holdout"]
    joints = tuple(j for j in JOINTS if fit[f"moment_arm_{j}_m"].abs().max() > 1e-6)
    cols = {"hip": "hip_flexion_deg", "knee": "knee_angle_deg", "ankle": "ankle_angle_deg"}
    q_fit = np.radians(fit[[cols[j] for j in joints]].to_numpy())
    q_hold = np.radians(hold[[cols[j] for j in joints]].to_numpy())
    center = 0.5 * (q_fit.max(0) + q_fit.min(0))
    scale = 0.5 * (q_fit.max(0) - q_fit.min(0))
    xf, xh = (q_fit - center) / scale, (q_hold - center) / scale
    best = None
    for degree in range(2, max_degree + 1):
        exps = _exponents(len(joints), degree)
        A, D = _design(xf, exps, scale)
        M = np.vstack([A] + D)
        y = np.concatenate([fit.mt_length_m.to_numpy()] + [fit[f"moment_arm_{j}_m"].to_numpy() for j in joints])
        coef, *_ = np.linalg.lstsq(M, y, rcond=None)
        Ah, Dh = _design(xh, exps, scale)
        e_len = np.sqrt(np.mean((Ah @ coef - hold.mt_length_m.to_numpy()) ** 2))
        e_ma = np.sqrt(np.mean(np.concatenate([(Dk @ coef - hold[f"moment_arm_{j}_m"].to_numpy()) ** 2
                                               for Dk, j in zip(Dh, joints)])))
        cand = PolynomialPath(muscle, joints, exps, coef, center, scale, float(e_len), float(e_ma))
        if best is None or e_len / TARGET_LENGTH_RMS + e_ma / TARGET_MOMENT_ARM_RMS < \
                best.holdout_length_rms / TARGET_LENGTH_RMS + best.holdout_moment_arm_rms / TARGET_MOMENT_ARM_RMS:
            best = cand
        if e_len < TARGET_LENGTH_RMS and e_ma < TARGET_MOMENT_ARM_RMS:
            return cand
    return best


@lru_cache(maxsize=2)
def geometry_table(path=GEOMETRY_FILE) -> pd.DataFrame:
    return pd.read_csv(path, comment="#")


@lru_cache(maxsize=128)
def path_of(muscle: str, path=GEOMETRY_FILE) -> PolynomialPath:
    """The fitted path of one muscle of a geometry table (fitted once per process)."""
    return fit_path(geometry_table(path), muscle)


def gait2392_path(muscle: str) -> PolynomialPath:
    """The fitted path of one gait2392 muscle (e.g. 'vas_lat_r')."""
    return path_of(muscle, GEOMETRY_FILE)


def gait10dof18musc_path(muscle: str) -> PolynomialPath:
    """The fitted path of one gait10dof18musc muscle (e.g. 'vasti_r')."""
    return path_of(muscle, GAIT10DOF18MUSC_GEOMETRY_FILE)


def fit_report(path=GEOMETRY_FILE) -> pd.DataFrame:
    """Per muscle of a geometry table: joints, polynomial degree, held-out length and moment-arm RMS [mm]."""
    rows = []
    for name in geometry_table(path).muscle.unique():
        p = path_of(name, path)
        rows.append({"muscle": name, "joints": "+".join(p.joints), "degree": p.degree,
                     "length_rms_mm": 1e3 * p.holdout_length_rms, "moment_arm_rms_mm": 1e3 * p.holdout_moment_arm_rms})
    return pd.DataFrame(rows)
