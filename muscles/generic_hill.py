"""Generic Hill-type muscle (Zajac 1989) with fibre damping, for Raasch et al. 1997.

The dimensionless curves are the analytic fits of De Groote, Kinney, Rao & Fregly (2016,
Ann Biomed Eng 44:2922) to the generic curves; a fibre damping term beta*v (Schutte 1993;
beta = 0.01 as in De Groote et al.) makes force-velocity invertible.  All curves are smooth,
so the same form serves collocation and re-simulation.

Velocity convention: normalised fibre velocity v = v_M / (v_max l_opt), positive lengthening.
Default activation: first order, tau 11/68 ms (Raasch 1997).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _math as m
from .activation import FirstOrderActivation
from .validation import broadcast_parameters, check_hill_parameters, check_pennation, check_positive

# De Groote et al. 2016 curve constants
_FL_B = np.array([[0.815, 1.055, 0.162, 0.063], [0.433, 0.717, -0.030, 0.200], [0.100, 1.000, 0.354, 0.000]])
_FV_D = (-0.318, -8.149, -0.374, 0.886)
_TENDON = dict(c1=0.200, c2=0.995, c3=0.250, kT=35.0)
_PASSIVE = dict(kPE=4.0, e0=0.6)


@dataclass(frozen=True)
class GenericHillMuscles:
    names: tuple
    max_isometric_force: np.ndarray  # [N]
    optimal_fiber_length: np.ndarray  # [m]
    tendon_slack_length: np.ndarray  # [m]
    pennation_angle_at_optimal: np.ndarray = 0.0  # [rad]
    max_contraction_velocity: np.ndarray = 10.0  # [l_opt/s]
    fiber_damping: float = 0.01
    activation_dynamics: FirstOrderActivation = field(default_factory=FirstOrderActivation)

    def __post_init__(self):
        broadcast_parameters(self)
        check_hill_parameters(self)
        check_pennation(self.names, self.pennation_angle_at_optimal)
        check_positive(self.names, "max_contraction_velocity", self.max_contraction_velocity, "l_opt/s")

    @property
    def n(self):
        return len(self.names)

    @property
    def fiber_width(self):
        return self.optimal_fiber_length * np.sin(self.pennation_angle_at_optimal)

    # curves -------------------------------------------------------------------
    @staticmethod
    def tendon_force_length(norm_tendon_length):
        t = _TENDON
        return t["c1"] * m.exp(t["kT"] * (norm_tendon_length - t["c2"])) - t["c3"]

    @staticmethod
    def active_force_length(norm_fiber_length):
        out = 0
        for b1, b2, b3, b4 in _FL_B:
            out = out + b1 * m.exp(-0.5 * (norm_fiber_length - b2) ** 2 / (b3 + b4 * norm_fiber_length) ** 2)
        return out

    @staticmethod
    def passive_force_length(norm_fiber_length):
        p = _PASSIVE
        return (m.exp(p["kPE"] * (norm_fiber_length - 1) / p["e0"]) - 1) / (np.exp(p["kPE"]) - 1)

    @staticmethod
    def force_velocity(norm_fiber_velocity):
        d1, d2, d3, d4 = _FV_D
        x = d2 * norm_fiber_velocity + d3
        return d1 * m.log(x + m.sqrt(x * x + 1)) + d4

    @staticmethod
    def force_velocity_inverse(fv):
        d1, d2, d3, d4 = _FV_D
        return (m.sinh((fv - d4) / d1) - d3) / d2

    def cos_pennation(self, fiber_length):
        return m.sqrt(1 - (self.fiber_width / fiber_length) ** 2)

    # model --------------------------------------------------------------------
    def fiber_force_norm(self, activation, norm_fiber_length, norm_fiber_velocity):
        return (activation * self.active_force_length(norm_fiber_length) * self.force_velocity(norm_fiber_velocity)
                + self.passive_force_length(norm_fiber_length) + self.fiber_damping * norm_fiber_velocity)

    def tendon_force_norm(self, norm_fiber_length, mt_length):
        """Tendon force / F_max of the compliant tendon at fibre length l_M/l_opt and l_MT [m]."""
        lm = norm_fiber_length * self.optimal_fiber_length
        return self.tendon_force_length((mt_length - lm * self.cos_pennation(lm)) / self.tendon_slack_length)

    def equilibrium_residual(self, activation, norm_fiber_length, norm_fiber_velocity, mt_length, smooth=True):
        """(fibre force) cos(phi) - tendon force, normalised by F_max (compliant tendon)."""
        lm = norm_fiber_length * self.optimal_fiber_length
        return (self.fiber_force_norm(activation, norm_fiber_length, norm_fiber_velocity) * self.cos_pennation(lm)
                - self.tendon_force_norm(norm_fiber_length, mt_length))

    def rigid_tendon_force(self, activation, mt_length, mt_velocity):
        """Tendon force [N] with a rigid tendon: fibre kinematics follow from l_MT and v_MT."""
        along = mt_length - self.tendon_slack_length
        lm = m.sqrt(along ** 2 + self.fiber_width ** 2)
        cos_phi = along / lm
        v_norm = mt_velocity * cos_phi / (self.max_contraction_velocity * self.optimal_fiber_length)
        f = self.fiber_force_norm(activation, lm / self.optimal_fiber_length, v_norm)
        return f * cos_phi * self.max_isometric_force

    def fiber_velocity(self, activation, fiber_length, mt_length, iterations=50):
        """Fibre velocity [m/s] of the compliant-tendon model (Newton on the monotonic equilibrium)."""
        lm_norm = np.asarray(fiber_length, float) / self.optimal_fiber_length
        a = np.asarray(activation, float)
        v = np.zeros(np.broadcast(a, lm_norm, np.asarray(mt_length)).shape)
        for _ in range(iterations):
            r = self.equilibrium_residual(a, lm_norm, v, mt_length)
            h = 1e-7
            dr = (self.equilibrium_residual(a, lm_norm, v + h, mt_length) - r) / h
            step = r / dr
            v = v - step
            if np.max(np.abs(step)) < 1e-13:
                break
        return v * self.max_contraction_velocity * self.optimal_fiber_length
