"""Activation dynamics: excitation u (neural input, 0..1) -> activation a (0..1).

Each model has `derivative(excitation, activation, smooth=False)`, evaluated on
numpy arrays or CasADi symbols.  Time constants are in seconds.  The choice of
activation dynamics is independent of the contraction model (SPEC 2.4).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _math as m


def _check_tau(tau_act, tau_deact, who):
    for label, value in (("tau_act", tau_act), ("tau_deact", tau_deact)):
        if np.any(np.asarray(value, dtype=float) <= 0):
            raise ValueError(f"{who}: {label} must be > 0 s (got {value}).")


@dataclass(frozen=True)
class FirstOrderActivation:
    """Zajac-type first order: da/dt = (u - a)(c1 u + c2), c1 = 1/tau_act - 1/tau_deact, c2 = 1/tau_deact.

    Used by Raasch et al. 1997 (tau 11/68 ms).  Smooth in u and a: no smoothing needed.
    """

    tau_act: float = 0.011
    tau_deact: float = 0.068

    def __post_init__(self):
        _check_tau(self.tau_act, self.tau_deact, "FirstOrderActivation")

    def derivative(self, excitation, activation, smooth=False):
        c1 = 1.0 / np.asarray(self.tau_act) - 1.0 / np.asarray(self.tau_deact)
        c2 = 1.0 / np.asarray(self.tau_deact)
        return (excitation - activation) * (c1 * excitation + c2)


@dataclass(frozen=True)
class ThelenActivation:
    """Thelen 2003 / OpenSim `MuscleFirstOrderActivationDynamicModel`.

    tau = tau_act (0.5 + 1.5 a) when u > a, else tau_deact / (0.5 + 1.5 a); da/dt = (u - a)/tau.
    As in OpenSim, activation is clamped to [minimum_activation, 1]; excitation is used as given
    (checked against OpenSim 4.6 in the reference fixture).  The smooth form replaces the switch on
    u > a by a tanh blend of width `switch_width`; the rate is continuous at u = a in both forms
    (it is zero there), so the blend only rounds the kink.
    """

    tau_act: float = 0.010
    tau_deact: float = 0.040
    minimum_activation: float = 0.01
    switch_width: float = 1e-4

    def __post_init__(self):
        _check_tau(self.tau_act, self.tau_deact, "ThelenActivation")

    def derivative(self, excitation, activation, smooth=False):
        tau_act = np.asarray(self.tau_act, dtype=float)
        tau_deact = np.asarray(self.tau_deact, dtype=float)
        if smooth:
            a = activation
            rate_up = 1.0 / (tau_act * (0.5 + 1.5 * a))
            rate_down = (0.5 + 1.5 * a) / tau_deact
            s = m.smooth_step(excitation - a, self.switch_width)
            return (excitation - a) * (s * rate_up + (1 - s) * rate_down)
        a = m.clip(activation, self.minimum_activation, 1.0)
        tau = m.where(excitation > a, tau_act * (0.5 + 1.5 * a), tau_deact / (0.5 + 1.5 * a))
        return (excitation - a) / tau


@dataclass(frozen=True)
class NoActivationDynamics:
    """Activation equals excitation (a = u): the 'no activation dynamics' variant."""

    def derivative(self, excitation, activation, smooth=False):
        raise TypeError("NoActivationDynamics has no state: use activation = excitation.")


@dataclass(frozen=True)
class HatzeActivation:
    """Hatze (1977) as in van Soest & Bobbert 1993: free calcium gamma [mol/l] and active state q.

    d gamma/dt = m (c STIM - gamma);   q = (q0 + (rho gamma)^nu) / (1 + (rho gamma)^nu),
    rho = eta (k - 1) / (k / lce_rel - 1).  Constants from vansoest_bobbert_muscle_constants.csv.
    """

    m: float = 11.25
    c: float = 1.373e-4
    q0: float = 0.005
    k: float = 2.9
    eta: float = 52700.0
    nu: float = 3.0

    def __post_init__(self):
        if self.m <= 0 or self.c <= 0:
            raise ValueError("HatzeActivation: m and c must be > 0.")
        if not (0 < self.q0 < 1):
            raise ValueError("HatzeActivation: q0 must lie in (0, 1).")

    def derivative(self, stim, gamma, smooth=False):
        return self.m * (self.c * stim - gamma)

    def steady_gamma(self, stim):
        """gamma without activation dynamics: gamma = c STIM."""
        return self.c * stim

    def active_state(self, gamma, lce_rel):
        rho = self.eta * (self.k - 1) / (self.k / lce_rel - 1)
        x = (rho * gamma) ** self.nu
        return (self.q0 + x) / (1 + x)

    # Without activation dynamics (gamma = c STIM) q is a steep sigmoid of STIM: at optimal fibre
    # length q = 0.5 at STIM 0.14 and q > 0.96 above STIM 0.4, and dq/dSTIM = 0 at STIM = 0.  A
    # free-STIM optimum is then flat in STIM where it is on and has no gradient where it is off.
    # The drive u = (q(STIM, l_opt) - q0) / (1 - q0), the active state STIM gives at optimal fibre
    # length rescaled to [0, u_max], is the same control (one-to-one with STIM) in which q is linear
    # at l_opt and a mild Moebius map elsewhere.
    def max_drive(self):
        """u_max, the drive of STIM = 1 (just below 1)."""
        a = (self.eta * self.c) ** self.nu
        return a / (1 + a)

    def drive_of_stim(self, stim):
        """u of STIM in [0, 1] without activation dynamics (gamma = c STIM)."""
        x = (self.eta * self.c * stim) ** self.nu
        return x / (1 + x)

    def stim_of_drive(self, drive):
        """STIM of u in [0, u_max] (the inverse of :meth:`drive_of_stim`)."""
        return (m.maximum(drive, 0.0) / (1 - drive)) ** (1.0 / self.nu) / (self.eta * self.c)

    def active_state_of_drive(self, drive, lce_rel):
        """q of the drive u at relative fibre length: as :meth:`active_state` of c STIM, smooth in u
        (no root of u on the way)."""
        r = ((self.k - 1) / (self.k / lce_rel - 1)) ** self.nu  # (rho(l_CE) / rho(l_opt))^nu
        return (self.q0 * (1 - drive) + r * drive) / ((1 - drive) + r * drive)

    def drive_of_active_state(self, q, lce_rel):
        """The drive that gives active state q in [q0, 1) at relative fibre length (the inverse of
        :meth:`active_state_of_drive` in u); above u_max where q exceeds what STIM = 1 gives."""
        r = ((self.k - 1) / (self.k / lce_rel - 1)) ** self.nu
        return (q - self.q0) / (q - self.q0 + r * (1 - q))
