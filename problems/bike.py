"""Bike and rider: joint angles over the crank cycle by closing the leg-crank linkage.

Planar (sagittal) right leg of gait2392: the hip centre is fixed relative to the crank centre
(saddle position), the foot's pedal point follows the pedal spindle, the foot angle follows a
prescribed profile over the crank cycle, and hip and knee angles close the linkage.  The knee
keeps gait2392's Yamaguchi-Zajac translation (the tibia origin moves with flexion), so the
thigh length varies slightly with knee angle exactly as in the OpenSim model.

Conventions: x forward, y up, crank centre at the origin; crank angle 0 = right pedal at top
dead centre, increasing in the pedalling direction (pedal forward at 90 deg); joint angles in
OpenSim's conventions (hip flexion +, knee 0 extended and negative in flexion, ankle
dorsiflexion +).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from muscles import _math as m

DATA = Path(__file__).parent / "data"
LEG_FILE = Path(__file__).parent.parent / "muscles" / "data" / "gait2392_leg_geometry.csv"
CALIBRATION_FILE = DATA / "bike_calibration.json"


class GeometryError(ValueError):
    pass


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class LegGeometry:
    """Sagittal leg of gait2392 (exported from OpenSim by tools/opensim_geometry_export.py)."""

    knee_coeffs_x: tuple  # tibia origin in the femur frame vs knee angle [rad]: polynomial, highest first
    knee_coeffs_y: tuple
    ankle_in_tibia: tuple  # [m]
    pedal_in_foot: tuple  # pedal contact point relative to the ankle, foot frame [m]
    scale_thigh: float = 1.0
    scale_shank: float = 1.0
    scale_foot: float = 1.0

    @classmethod
    @lru_cache(maxsize=1)
    def gait2392(cls, pedal_below_mtp=0.0):
        g = pd.read_csv(LEG_FILE, comment="#")
        tilt = np.radians(-3.0)  # the export was made with Martin & Nichols' pelvic tilt
        q = np.radians(g.knee_angle_deg.to_numpy())
        H, K = g[["hip_x", "hip_y"]].to_numpy(), g[["knee_x", "knee_y"]].to_numpy()
        A, M = g[["ankle_x", "ankle_y"]].to_numpy(), g[["mtp_x", "mtp_y"]].to_numpy()
        k = np.array([_rot(-tilt) @ (K[i] - H[i]) for i in range(len(q))])
        a = np.array([_rot(-(tilt + q[i])) @ (A[i] - K[i]) for i in range(len(q))])
        p = np.array([_rot(-(tilt + q[i])) @ (M[i] - A[i]) for i in range(len(q))])
        cx, cy = np.polyfit(q, k[:, 0], 6), np.polyfit(q, k[:, 1], 6)
        pedal = p.mean(0) + np.array([0.0, -pedal_below_mtp])
        return cls(tuple(cx), tuple(cy), tuple(a.mean(0)), tuple(pedal))

    def knee_in_femur(self, q_knee):
        return (np.polyval(self.knee_coeffs_x, q_knee) * self.scale_thigh,
                np.polyval(self.knee_coeffs_y, q_knee) * self.scale_thigh)

    def d_knee_in_femur(self, q_knee):
        return (np.polyval(np.polyder(self.knee_coeffs_x), q_knee) * self.scale_thigh,
                np.polyval(np.polyder(self.knee_coeffs_y), q_knee) * self.scale_thigh)

    @property
    def thigh_length(self):
        x, y = self.knee_in_femur(np.radians(-60.0))
        return float(np.hypot(x, y))

    @property
    def shank_length(self):
        return float(np.hypot(*self.ankle_in_tibia)) * self.scale_shank

    @property
    def foot_vector(self):
        return np.array(self.pedal_in_foot) * self.scale_foot

    def with_segment_lengths(self, thigh=None, shank=None, foot=None):
        """Scale segments to given lengths [m] (thigh at 60 deg knee flexion; foot = ankle to pedal)."""
        out = self
        if thigh is not None:
            out = replace(out, scale_thigh=thigh / replace(self, scale_thigh=1.0).thigh_length)
        if shank is not None:
            out = replace(out, scale_shank=shank / float(np.hypot(*self.ankle_in_tibia)))
        if foot is not None:
            out = replace(out, scale_foot=foot / float(np.hypot(*self.pedal_in_foot)))
        for name, v in (("thigh", thigh), ("shank", shank), ("foot", foot)):
            if v is not None and not v > 0:
                raise GeometryError(f"{name} length must be > 0 m, got {v}.")
        return out


def _load_calibration():
    if CALIBRATION_FILE.exists():
        return json.loads(CALIBRATION_FILE.read_text())["parameters"]
    return {}


_CAL = _load_calibration()


@dataclass(frozen=True)
class Bike:
    """Bike set-up and pedalling.  Defaults: 170 mm cranks, 120 rpm, and the saddle position and
    foot-angle profile calibrated to Martin & Nichols (tools/calibrate_cycling_kinematics.py writes
    problems/data/bike_calibration.json)."""

    crank_length: float = 0.170  # [m]
    cadence_rpm: float = 120.0
    hip_x: float = _CAL.get("hip_x", -0.20)  # hip centre relative to crank centre [m] (negative: behind)
    hip_y: float = _CAL.get("hip_y", 0.62)  # [m]
    foot_angle_mean_deg: float = _CAL.get("foot_angle_mean_deg", -15.0)  # ankle->pedal line vs horizontal, + toes up
    foot_angle_amplitude_deg: float = _CAL.get("foot_angle_amplitude_deg", 10.0)
    foot_angle_phase_deg: float = _CAL.get("foot_angle_phase_deg", 0.0)  # crank angle of the most toes-up foot
    # rider's pelvis orientation in the sagittal plane (rotation about z, x forward / y up, so
    # negative = anterior, i.e. leaning forward); hip flexion is the thigh relative to this pelvis
    pelvis_tilt_deg: float = _CAL.get("pelvis_tilt_deg", -3.0)

    def __post_init__(self):
        if not self.cadence_rpm > 0:
            raise GeometryError(f"cadence must be > 0 rpm, got {self.cadence_rpm}.")
        if not self.crank_length > 0:
            raise GeometryError(f"crank length must be > 0 m, got {self.crank_length}.")

    @property
    def period(self):
        """Duration of one crank revolution [s]."""
        return 60.0 / self.cadence_rpm

    def foot_angle(self, crank_angle):
        """Angle of the ankle->pedal line to the horizontal [rad] at crank angle [rad]."""
        return np.radians(self.foot_angle_mean_deg) + np.radians(self.foot_angle_amplitude_deg) * np.cos(
            crank_angle - np.radians(self.foot_angle_phase_deg))

    def pedal_position(self, crank_angle):
        return self.crank_length * np.sin(crank_angle), self.crank_length * np.cos(crank_angle)


def close_leg(bike: Bike, leg: LegGeometry, crank_angle):
    """Hip, knee and ankle angles [rad] at the given crank angles [rad] (arrays).

    Raises GeometryError naming the crank angle and the missing distance if the leg cannot
    reach the pedal (or is too long to bend to it)."""
    theta = np.atleast_1d(np.asarray(crank_angle, float))
    tilt = np.radians(bike.pelvis_tilt_deg)
    sx, sy = bike.pedal_position(theta)
    phi = bike.foot_angle(theta)
    p = leg.foot_vector
    alpha_p = np.arctan2(p[1], p[0])
    rp = np.hypot(*p)
    # ankle target: pedal point minus the foot vector at its absolute angle
    ax = sx - rp * np.cos(phi) - bike.hip_x
    ay = sy - rp * np.sin(phi) - bike.hip_y
    dist = np.hypot(ax, ay)
    a_t = np.array(leg.ankle_in_tibia) * leg.scale_shank
    L1, L2 = leg.thigh_length, np.hypot(*a_t)
    longest = np.hypot(*leg.knee_in_femur(0.0)) + L2
    if np.any(dist > longest):
        i = int(np.argmax(dist - longest))
        raise GeometryError(
            f"the leg cannot reach the pedal: at crank angle {np.degrees(theta[i]) % 360:.0f} deg the ankle would "
            f"be {1000 * (dist[i] - longest):.0f} mm beyond the fully extended leg; lower the saddle (hip_y) or "
            f"move it forward, or shorten the crank.")
    shortest = abs(L1 - L2) + 0.05
    if np.any(dist < shortest):
        i = int(np.argmin(dist))
        raise GeometryError(f"the saddle is too low: at crank angle {np.degrees(theta[i]) % 360:.0f} deg the knee "
                            f"would have to fold beyond its range; raise the saddle (hip_y).")
    # rigid two-link first guess (knee in front of the hip-ankle line), then Newton with the knee translation
    cos_k = np.clip((L1 ** 2 + L2 ** 2 - dist ** 2) / (2 * L1 * L2), -1, 1)
    q_knee = -(np.pi - np.arccos(cos_k))
    beta = np.arctan2(ay, ax)
    gamma = np.arccos(np.clip((L1 ** 2 + dist ** 2 - L2 ** 2) / (2 * L1 * dist), -1, 1))
    thigh_dir = beta + gamma  # absolute angle of hip->knee
    q_hip = thigh_dir + np.pi / 2 - tilt
    for _ in range(30):
        kx, ky = leg.knee_in_femur(q_knee)
        dkx, dky = leg.d_knee_in_femur(q_knee)
        t1, t2 = tilt + q_hip, tilt + q_hip + q_knee
        c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
        fx = c1 * kx - s1 * ky + c2 * a_t[0] - s2 * a_t[1] - ax
        fy = s1 * kx + c1 * ky + s2 * a_t[0] + c2 * a_t[1] - ay
        # Jacobian wrt (q_hip, q_knee)
        j11 = -s1 * kx - c1 * ky - s2 * a_t[0] - c2 * a_t[1]
        j21 = c1 * kx - s1 * ky + c2 * a_t[0] - s2 * a_t[1]
        j12 = c1 * dkx - s1 * dky - s2 * a_t[0] - c2 * a_t[1]
        j22 = s1 * dkx + c1 * dky + c2 * a_t[0] - s2 * a_t[1]
        det = j11 * j22 - j12 * j21
        dh = (j22 * fx - j12 * fy) / det
        dk = (-j21 * fx + j11 * fy) / det
        q_hip, q_knee = q_hip - dh, q_knee - dk
        if max(np.max(np.abs(dh)), np.max(np.abs(dk))) < 1e-13:
            break
    q_ankle = phi - alpha_p - tilt - q_hip - q_knee
    return q_hip, q_knee, q_ankle


@dataclass(frozen=True)
class JointTrajectory:
    """Periodic hip, knee and ankle angles as Fourier series of time (numpy or CasADi)."""

    period: float  # [s]
    coefficients: dict  # joint -> (a0, (a_k), (b_k)) [rad]

    @classmethod
    def fit(cls, period, time, angles: dict, harmonics=10):
        from .kinematics import fourier_fit

        coeffs, residual = {}, {}
        for j, q in angles.items():
            coeffs[j], residual[j] = fourier_fit(period, time, q, harmonics)
        out = cls(period, coeffs)
        object.__setattr__(out, "fit_error", residual)
        return out

    @property
    def joints(self):
        return tuple(self.coefficients)

    def angles(self, t):
        w = 2 * np.pi / self.period
        out = {}
        for j, (a0, ak, bk) in self.coefficients.items():
            v = a0 + 0 * t
            for k, (a, b) in enumerate(zip(ak, bk), 1):
                v = v + a * m.cos(k * w * t) + b * m.sin(k * w * t)
            out[j] = v
        return out

    def velocities(self, t):
        w = 2 * np.pi / self.period
        out = {}
        for j, (a0, ak, bk) in self.coefficients.items():
            v = 0 * t
            for k, (a, b) in enumerate(zip(ak, bk), 1):
                v = v + k * w * (-a * m.sin(k * w * t) + b * m.cos(k * w * t))
            out[j] = v
        return out


def pedalling_kinematics(bike: Bike | None = None, leg: LegGeometry | None = None, samples=720, harmonics=12):
    """Joint trajectories over one crank cycle at the bike's cadence (t = 0 at TDC)."""
    bike = bike or Bike()
    leg = leg or LegGeometry.gait2392()
    theta = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    qh, qk, qa = close_leg(bike, leg, theta)
    t = theta / (2 * np.pi) * bike.period
    return JointTrajectory.fit(bike.period, t, {"hip": qh, "knee": qk, "ankle": qa}, harmonics)
