"""The van Soest & Casius (2000) sprint-cycling model: 8 muscles of one leg and their geometry.

Muscle parameters (F_max, l_CE,opt, l_SEE,slack) from Table 2 (``vansoest2000_muscles.csv``);
contraction and Hatze activation from :mod:`muscles.van_soest`.  Muscle-tendon length:
- SOL, GAS, VAS, RF, GLU, HAM: the quadratic regressions of the van Soest/Bobbert jumping model
  (``vansoest_bobbert_jumping_model.csv``), l = sum_j c0_j + c1_j phi_j + c2_j phi_j^2, joint
  angles as in :mod:`problems.pedalling_dynamics`;
- TA and ILI: constant moment arms of Table 2, l = c0 + d phi.  Their offsets c0 are not
  published; our rule (documented, settable): c0 puts l_MTC = l_SEE,slack + l_CE,opt (CE at its
  optimum with a slack SEE) at the middle of the joint's range over the crank cycle of the
  reference posture (:func:`reference_joint_range`).
Signs of the regressions were checked against anatomy: extensors (GLU, VAS, SOL) lengthen with
flexion (knee angle up, hip and ankle angles down), flexors the reverse.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd

from muscles.van_soest import VanSoestMuscles
from .pedalling_dynamics import LegSegments, PlanarLeg, SprintBike

DATA = Path(__file__).parent / "data"
MUSCLES_FILE = DATA / "vansoest2000_muscles.csv"
REGRESSION_FILE = DATA / "vansoest_bobbert_jumping_model.csv"
CONSTANTS_FILE = DATA / "vansoest2000_constants.csv"


def seat_height_factor(path=CONSTANTS_FILE) -> float:
    """Seat height / trochanteric height of van Soest & Casius (0.96, after Price and Donne)."""
    t = pd.read_csv(path, comment="#").set_index("name")
    return float(t.loc["seat_height_factor", "value"])
MUSCLE_ORDER = ("GLU", "HAM", "RF", "VAS", "GAS", "SOL", "TA", "ILI")
JOINTS = ("ankle", "knee", "hip")


def load_muscle_table(path=MUSCLES_FILE) -> pd.DataFrame:
    t = pd.read_csv(path, comment="#")
    need = ["muscle", "lce_opt_m", "Fmax_N", "lslack_m", "d_ankle_m", "d_knee_m", "d_hip_m"]
    missing = [c for c in need if c not in t.columns]
    if missing:
        raise ValueError(f"{Path(path).name}: muscle table lacks column(s) {missing}; needs {need}.")
    for c in ("lce_opt_m", "Fmax_N", "lslack_m"):
        bad = t.muscle[t[c].isna()].tolist()
        if bad:
            raise ValueError(f"{Path(path).name}: muscle(s) {bad} have no {c}.")
    return t.set_index("muscle")


@dataclass(frozen=True)
class MusclePath:
    """l_MTC = sum_j c0_j + c1_j phi_j + c2_j phi_j^2 over (ankle, knee, hip) [m, rad]."""

    name: str
    c0: tuple
    c1: tuple
    c2: tuple

    @property
    def joints(self):
        return tuple(j for j, a, b in zip(JOINTS, self.c1, self.c2) if a != 0 or b != 0)

    def length(self, joint_angles):
        phi = joint_angles
        return sum(self.c0[i] + self.c1[i] * phi[i] + self.c2[i] * phi[i] ** 2 for i in range(3))

    def moment_arms(self, joint_angles):
        """-dl/dphi_j: positive when the muscle's force rotates the joint towards larger angle."""
        return [-(self.c1[i] + 2 * self.c2[i] * joint_angles[i]) for i in range(3)]


def regression_paths(path=REGRESSION_FILE) -> dict:
    t = pd.read_csv(path, comment="#")
    out = {}
    for r in t.itertuples():
        out[r.muscle] = MusclePath(r.muscle, tuple(getattr(r, f"{j}_c0") for j in JOINTS),
                                   tuple(getattr(r, f"{j}_c1") for j in JOINTS),
                                   tuple(getattr(r, f"{j}_c2") for j in JOINTS))
    return out


@dataclass(frozen=True)
class VanSoestCasiusModel:
    """Everything the sprint problem needs: leg dynamics, 8 muscles and their paths."""

    leg: PlanarLeg
    muscles: VanSoestMuscles
    paths: tuple  # MusclePath per muscle, same order as muscles.names

    @property
    def names(self):
        return self.muscles.names

    def mtc_lengths(self, q):
        """Muscle-tendon lengths [m] (CasADi column) at generalised coordinates q."""
        return self._length_functions()[0](q)

    def mtc_length_jacobian(self, q):
        """d l_MTC / dq (muscles x 3)."""
        return self._length_functions()[1](q)

    def _length_functions(self):
        if "_lf" not in self.__dict__:
            q = ca.SX.sym("q", 3)
            j = self.leg.joint_angles(q)
            lmt = ca.vertcat(*[p.length([j[0], j[1], j[2]]) for p in self.paths])
            object.__setattr__(self, "_lf", (ca.Function("mtc_lengths", [q], [lmt]),
                                             ca.Function("mtc_length_jacobian", [q], [ca.jacobian(lmt, q)])))
        return self.__dict__["_lf"]


def reference_foot_angle(crank_angle, mean_deg=150.0, amplitude_deg=15.0):
    """Reference foot angle [rad] (pedal -> ankle, from +x) over the crank cycle: heel lowest near
    top dead centre, toes down near bottom dead centre.  A reference posture and a first guess,
    not a model input: the foot is a free degree of freedom of the sprint problem."""
    return np.radians(mean_deg + amplitude_deg * np.cos(crank_angle))


def reference_joint_range(leg: PlanarLeg, samples=73, **profile):
    """(min, max) of (ankle, knee, hip) [rad] over a crank cycle of the reference posture
    (:func:`reference_foot_angle`): the posture the TA/ILI length offsets refer to."""
    th = np.linspace(0, 2 * np.pi, samples)
    q = np.vstack([leg.bike.pedal(th), reference_foot_angle(th, **profile)])
    j = np.array(leg.joint_angles(q))
    return j.min(axis=1), j.max(axis=1)


def build_model(segments: LegSegments | None = None, bike: SprintBike | None = None, muscle_table=None,
                passive_joint_moments=False):
    """The model with our defaults: Table 1 segments, saddle by the 0.96 rule, Table 2 muscles."""
    segments = segments or LegSegments.from_csv()
    bike = bike or SprintBike.from_seat_height(segments, seat_height_factor=seat_height_factor())
    table = muscle_table if muscle_table is not None else load_muscle_table()
    unknown = [m for m in MUSCLE_ORDER if m not in table.index]
    if unknown:
        raise ValueError(f"muscle table lacks the van Soest & Casius muscle(s) {unknown}.")
    leg = PlanarLeg(segments, bike, passive_joint_moments=passive_joint_moments)
    regress = regression_paths()
    lo, hi = reference_joint_range(leg)
    mid = 0.5 * (lo + hi)
    paths = []
    for name in MUSCLE_ORDER:
        row = table.loc[name]
        if name in regress:
            paths.append(regress[name])
            continue
        d = [row.d_ankle_m, row.d_knee_m, row.d_hip_m]
        c1 = tuple(0.0 if pd.isna(x) else float(x) for x in d)
        target = float(row.lslack_m + row.lce_opt_m)
        c0 = target - sum(c1[i] * mid[i] for i in range(3))
        paths.append(MusclePath(name, (c0, 0.0, 0.0), c1, (0.0, 0.0, 0.0)))
    muscles = VanSoestMuscles(names=MUSCLE_ORDER, max_isometric_force=table.loc[list(MUSCLE_ORDER), "Fmax_N"].values,
                              optimal_fiber_length=table.loc[list(MUSCLE_ORDER), "lce_opt_m"].values,
                              tendon_slack_length=table.loc[list(MUSCLE_ORDER), "lslack_m"].values)
    return VanSoestCasiusModel(leg, muscles, tuple(paths))
