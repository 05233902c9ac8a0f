"""Thelen (2003) muscle exactly as OpenSim 4.x `Thelen2003Muscle` computes it, plus a smooth form.

Conventions (OpenSim's): lengths in m, forces in N, fibre velocity positive when
lengthening, normalised fibre velocity = v_M / (v_max l_opt), curves normalised by F_max.

Two forms of each curve:
- exact (``smooth=False``): the piecewise functions of OpenSim, used for checking and for
  re-simulation; they agree with OpenSim 4.6 to round-off (tests/test_thelen_opensim.py);
- smooth (``smooth=True``): kinks rounded for collocation.  The largest deviations are
  asserted in tests/test_thelen_smooth.py.

For collocation the model is written implicitly (De Groote et al. 2016): normalised fibre
length is a state, normalised fibre velocity a decision variable, and the force
equilibrium :meth:`ThelenMuscles.equilibrium_residual` a constraint.  The forward
force-velocity multiplier is the closed-form inverse of OpenSim's velocity equation, so
the NLP never inverts force-velocity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from . import _math as m
from .activation import ThelenActivation
from .opensim_model import GAIT2392, read_thelen_properties
from .validation import MuscleParameterError, broadcast_parameters, check_hill_parameters, check_pennation, check_positive

E3 = math.e ** 3
F_TOE = 0.33
K_TOE = 3.0


@dataclass(frozen=True)
class Smoothing:
    """Widths of the smooth forms (dimensionless, in the units of each curve's argument).

    With these defaults the smooth curves differ from OpenSim's exact ones by at most
    (normalised force, tests/test_thelen_smooth.py): tendon 4e-4, passive fibre 4.4e-4,
    force-velocity multiplier 8e-3 at a = 0.01 and 2.2e-3 at a = 1 (active force a f_V: < 2.2e-3).
    """

    tendon_strain: float = 2e-4  # softplus width at zero tendon strain
    passive_length: float = 5e-3  # softplus width at l_M/l_opt = 1
    velocity: float = 1e-3  # smooth-max width at v = 0 in normalised velocity


@dataclass(frozen=True)
class ThelenMuscles:
    """Parameters of one or more Thelen2003 muscles; every method is vectorised over muscles.

    Build from an OpenSim file with :meth:`from_osim`, or from values with :meth:`from_values`.
    """

    names: tuple
    max_isometric_force: np.ndarray  # F_max [N]
    optimal_fiber_length: np.ndarray  # l_opt [m]
    tendon_slack_length: np.ndarray  # l_slack [m]
    pennation_angle_at_optimal: np.ndarray  # phi_0 [rad]
    max_contraction_velocity: np.ndarray  # v_max [l_opt/s]
    FmaxTendonStrain: np.ndarray
    FmaxMuscleStrain: np.ndarray
    KshapeActive: np.ndarray
    KshapePassive: np.ndarray
    Af: np.ndarray
    Flen: np.ndarray
    activation_time_constant: np.ndarray  # [s]
    deactivation_time_constant: np.ndarray  # [s]
    minimum_activation: float = 0.01
    fv_linear_extrap_threshold: float = 0.95
    smoothing: Smoothing = field(default_factory=Smoothing)

    def __post_init__(self):
        broadcast_parameters(self)
        names = self.names
        check_hill_parameters(self)
        check_pennation(names, self.pennation_angle_at_optimal)
        check_positive(names, "max_contraction_velocity", self.max_contraction_velocity, "l_opt/s")
        for fname in ("FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af",
                      "activation_time_constant", "deactivation_time_constant"):
            check_positive(names, fname, getattr(self, fname))
        for name, flen in zip(names, self.Flen):
            if not flen > 1:
                raise MuscleParameterError(f"muscle '{name}': Flen must be > 1, got {flen}.")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_osim(cls, names, path=GAIT2392, **overrides):
        """Muscles by name from the Thelen2003Muscle entries of an .osim file (default gait2392).

        ``overrides`` replace properties for all muscles, e.g. ``activation_time_constant=0.01``.
        """
        if isinstance(names, str):
            names = [names]
        props = [read_thelen_properties(n, path) for n in names]
        kw = {}
        for f in fields(cls):
            if f.type == "np.ndarray":
                kw[f.name] = np.array([p[f.name] for p in props])
        kw["minimum_activation"] = props[0]["minimum_activation"]
        kw["fv_linear_extrap_threshold"] = props[0]["fv_linear_extrap_threshold"]
        kw.update(overrides)
        return cls(names=tuple(names), **kw)

    @classmethod
    def from_values(cls, name, max_isometric_force, optimal_fiber_length, tendon_slack_length,
                    pennation_angle_at_optimal=0.0, **kw):
        """One muscle from values; unspecified properties take OpenSim's class defaults."""
        defaults = dict(max_contraction_velocity=10.0, FmaxTendonStrain=0.033, FmaxMuscleStrain=0.6,
                        KshapeActive=0.45, KshapePassive=5.0, Af=0.25, Flen=1.8,
                        activation_time_constant=0.015, deactivation_time_constant=0.050)
        defaults.update(kw)
        return cls(names=(name,), max_isometric_force=max_isometric_force,
                   optimal_fiber_length=optimal_fiber_length, tendon_slack_length=tendon_slack_length,
                   pennation_angle_at_optimal=pennation_angle_at_optimal, **defaults)

    def with_values(self, **changes):
        return replace(self, **changes)

    # time constants stay numeric: the activation model validates them
    SYMBOLIC_FIELDS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                       "pennation_angle_at_optimal", "max_contraction_velocity", "FmaxTendonStrain",
                       "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af", "Flen")

    def parameter_vector(self):
        """The values of :attr:`SYMBOLIC_FIELDS` of one muscle, in that order."""
        if self.n != 1:
            raise ValueError(f"parameter_vector takes one muscle, got {self.n}.")
        return np.array([float(getattr(self, f)[0]) for f in self.SYMBOLIC_FIELDS])

    def with_symbolic_parameters(self, symbol):
        """A copy of this one muscle whose :attr:`SYMBOLIC_FIELDS` are the entries of the CasADi
        column ``symbol``: expressions built once serve every muscle, whose numbers
        (:meth:`parameter_vector`) are supplied when they are evaluated.  Not validated here —
        the numeric muscles are."""
        if self.n != 1 or symbol.numel() != len(self.SYMBOLIC_FIELDS):
            raise ValueError(f"with_symbolic_parameters: one muscle and a symbol of "
                             f"{len(self.SYMBOLIC_FIELDS)} entries needed.")
        copy = object.__new__(type(self))
        for f in fields(self):
            object.__setattr__(copy, f.name, getattr(self, f.name))
        for i, name in enumerate(self.SYMBOLIC_FIELDS):
            object.__setattr__(copy, name, symbol[i])
        return copy

    @property
    def n(self):
        return len(self.names)

    def __getitem__(self, name_or_index):
        """One muscle of the set as its own ThelenMuscles."""
        i = self.names.index(name_or_index) if isinstance(name_or_index, str) else int(name_or_index)
        kw = {f.name: (getattr(self, f.name)[i:i + 1] if f.type == "np.ndarray" else getattr(self, f.name))
              for f in fields(self) if f.name != "names"}
        return ThelenMuscles(names=(self.names[i],), **kw)

    @property
    def activation_dynamics(self) -> ThelenActivation:
        return ThelenActivation(self.activation_time_constant, self.deactivation_time_constant,
                                self.minimum_activation)

    @property
    def resting_mt_length(self):
        """l_slack + l_opt cos(phi_0) [m] (Martin & Nichols' 'resting length')."""
        return self.tendon_slack_length + self.optimal_fiber_length * m.cos(self.pennation_angle_at_optimal)

    @property
    def fiber_width(self):
        """Constant parallelogram height h = l_opt sin(phi_0) [m]."""
        return self.optimal_fiber_length * m.sin(self.pennation_angle_at_optimal)

    # ------------------------------------------------------------------ curves (normalised)
    @property
    def toe_strain(self):
        e0 = self.FmaxTendonStrain
        return 99.0 * e0 * E3 / (166.0 * E3 - 67.0)

    def tendon_force_length(self, strain, smooth=False):
        """Normalised tendon force f_T(strain), strain = l_T/l_slack - 1."""
        e_toe = self.toe_strain
        k_lin = 0.67 / (self.FmaxTendonStrain - e_toe)
        linear = k_lin * (strain - e_toe) + F_TOE
        if smooth:
            s = m.softplus(strain, self.smoothing.tendon_strain)
            toe = F_TOE * (m.exp(K_TOE * m.minimum(s, e_toe) / e_toe) - 1) / (E3 - 1)
            return m.where(strain > e_toe, linear, toe)
        toe = F_TOE * (m.exp(K_TOE * m.minimum(strain, e_toe) / e_toe) - 1) / (E3 - 1)
        return m.where(strain > e_toe, linear, m.where(strain > 0, toe, 0.0 * strain))

    def active_force_length(self, norm_fiber_length):
        return m.exp(-((norm_fiber_length - 1) ** 2) / self.KshapeActive)

    def passive_force_length(self, norm_fiber_length, smooth=False):
        kpe, e0 = self.KshapePassive, self.FmaxMuscleStrain
        x = norm_fiber_length - 1
        if smooth:
            x = m.softplus(x, self.smoothing.passive_length)
            return (m.exp(kpe * x / e0) - 1) / (m.exp(kpe) - 1)
        return m.where(x > 0, (m.exp(kpe * m.maximum(x, 0.0) / e0) - 1) / (m.exp(kpe) - 1), 0.0 * x)

    def _fv_constants(self, activation):
        k = 0.25 + 0.75 * activation  # velocity scale of Thelen's eq. 6
        c_ecc = (2 + 2 / self.Af) / (self.Flen - 1)
        thresh = self.fv_linear_extrap_threshold * self.Flen
        return k, c_ecc, thresh

    def force_velocity(self, norm_fiber_velocity, activation, smooth=False):
        """Forward force-velocity multiplier f_V(v, a): the exact inverse of OpenSim's v(F).

        Concentric (v <= 0): f_V = (k + v)/(k - v/Af), k = 0.25 + 0.75 a;
        eccentric (v > 0):   f_V = (k + c Flen v)/(k + c v), c = (2 + 2/Af)/(Flen - 1);
        linear beyond f_V < 0 and f_V > threshold*Flen, as OpenSim extrapolates.
        """
        v = norm_fiber_velocity
        af, flen = self.Af, self.Flen
        k, c, thresh = self._fv_constants(activation)
        if smooth:
            v_pos = m.smooth_max0(v, self.smoothing.velocity)
            v_neg = v - v_pos
        else:
            v_pos = m.maximum(v, 0.0)
            v_neg = m.minimum(v, 0.0)
        # concentric extrapolation below v = -k (f_V = 0), slope 1/(k (1 + 1/Af))
        conc = m.where(v_neg > -k, (k + v_neg) / (k - v_neg / af), (k + v_neg) / (k * (1 + 1 / af)))
        # eccentric extrapolation above the velocity where f_V reaches thresh
        v_e0 = k * (thresh - 1) / (c * (flen - thresh))
        slope_e0 = c * k * (flen - 1) / (k + c * v_e0) ** 2
        ecc = m.where(v_pos < v_e0, (k + c * flen * v_pos) / (k + c * v_pos), thresh + slope_e0 * (v_pos - v_e0))
        return conc + ecc - 1

    def norm_fiber_velocity_from_force(self, activation, active_fl, active_force_norm):
        """OpenSim's calcdlceN: normalised fibre velocity from a, f_L and the active force a f_L f_V."""
        a, afl, fm = activation, activation * active_fl, active_force_norm
        af, flen = self.Af, self.Flen
        k = 0.25 + 0.75 * a
        thresh = self.fv_linear_extrap_threshold
        asy_e = afl * flen

        def b_of(f):
            return m.where(f <= afl, afl + f / af, (2 + 2 / af) * (afl * flen - f) / (flen - 1))

        def db_of(f):
            return m.where(f <= afl, 1 / af + 0 * f, -(2 + 2 / af) / (flen - 1) + 0 * f)

        inside = (fm > 0) * (fm < asy_e * thresh) if not m.is_symbolic(fm) else None
        v_in = k * (fm - afl) / b_of(m.clip(fm, 1e-300, asy_e * thresh))
        f0 = m.where(fm <= 0, 0.0 * fm, thresh * asy_e)
        b0, db0 = b_of(f0), db_of(f0)
        v0 = k * (f0 - afl) / b0
        slope = k / b0 - k * (f0 - afl) / b0 ** 2 * db0
        v_out = v0 + slope * (fm - f0)
        if inside is None:
            import casadi as ca
            inside = ca.logic_and(fm > 0, fm < asy_e * thresh)
        return m.where(inside, v_in, v_out)

    # ------------------------------------------------------------------ geometry
    def cos_pennation(self, fiber_length):
        h = self.fiber_width
        return m.sqrt(1 - (h / fiber_length) ** 2)

    def tendon_length(self, fiber_length, mt_length):
        return mt_length - fiber_length * self.cos_pennation(fiber_length)

    # ------------------------------------------------------------------ full model
    def compute(self, activation, fiber_length, mt_length, smooth=False):
        """Everything OpenSim reports at one state (explicit model: fibre velocity follows).

        Inputs broadcast against the muscle axis (last axis).  Returns a dict with
        tendon_force [N], fiber_velocity [m/s], norm_fiber_velocity, active_fiber_force [N],
        passive_fiber_force [N], pennation_angle [rad], tendon_length [m], tendon_strain,
        active_force_length_multiplier, passive_force_multiplier, force_velocity_multiplier.
        """
        lopt, fmax = self.optimal_fiber_length, self.max_isometric_force
        a = m.clip(activation, self.minimum_activation, 1.0)
        lm_norm = fiber_length / lopt
        cos_phi = self.cos_pennation(fiber_length)
        lt = mt_length - fiber_length * cos_phi
        strain = lt / self.tendon_slack_length - 1
        ft = self.tendon_force_length(strain, smooth)
        fl = self.active_force_length(lm_norm)
        fpe = self.passive_force_length(lm_norm, smooth)
        active = ft / cos_phi - fpe  # a f_L f_V
        v_norm = self.norm_fiber_velocity_from_force(a, fl, active)
        return {
            "tendon_force": ft * fmax,
            "fiber_velocity": v_norm * self.max_contraction_velocity * lopt,
            "norm_fiber_velocity": v_norm,
            "active_fiber_force": active * fmax,
            "passive_fiber_force": fpe * fmax,
            "pennation_angle": m.arcsin(self.fiber_width / fiber_length),
            "tendon_length": lt,
            "tendon_strain": strain,
            "active_force_length_multiplier": fl,
            "passive_force_multiplier": fpe,
            "force_velocity_multiplier": active / (a * fl),
        }

    def fiber_velocity(self, activation, fiber_length, mt_length):
        """Fibre velocity [m/s, + lengthening] from activation, fibre length [m], MT length [m]."""
        return self.compute(activation, fiber_length, mt_length)["fiber_velocity"]

    def tendon_force(self, fiber_length, mt_length, smooth=False):
        """Tendon force [N] from fibre length [m] and muscle-tendon length [m]."""
        strain = self.tendon_length(fiber_length, mt_length) / self.tendon_slack_length - 1
        return self.tendon_force_length(strain, smooth) * self.max_isometric_force

    def equilibrium_residual(self, activation, norm_fiber_length, norm_fiber_velocity, mt_length, smooth=True):
        """Implicit force equilibrium, normalised by F_max (zero on the model's manifold):

        (a f_L(l) f_V(v, a) + f_PE(l)) cos(phi) - f_T(strain).
        """
        lm = norm_fiber_length * self.optimal_fiber_length
        cos_phi = self.cos_pennation(lm)
        strain = (mt_length - lm * cos_phi) / self.tendon_slack_length - 1
        fiber = (activation * self.active_force_length(norm_fiber_length)
                 * self.force_velocity(norm_fiber_velocity, activation, smooth)
                 + self.passive_force_length(norm_fiber_length, smooth))
        return fiber * cos_phi - self.tendon_force_length(strain, smooth)

    def norm_tendon_force(self, norm_fiber_length, mt_length, smooth=True):
        lm = norm_fiber_length * self.optimal_fiber_length
        strain = (mt_length - lm * self.cos_pennation(lm)) / self.tendon_slack_length - 1
        return self.tendon_force_length(strain, smooth)

    def rigid_tendon_force(self, activation, mt_length, mt_velocity, smooth=False):
        """Tendon force [N] with a rigid tendon (length l_slack): the fibre follows l_MT and v_MT.

        l_M cos(phi) = l_MT - l_slack with constant width h, so l_M = sqrt((l_MT - l_slack)^2 + h^2)
        and v_M = v_MT cos(phi).  Force = (a f_L f_V + f_PE) cos(phi) F_max.
        """
        along = mt_length - self.tendon_slack_length
        lm = m.sqrt(along ** 2 + self.fiber_width ** 2)
        cos_phi = along / lm
        v_norm = mt_velocity * cos_phi / (self.max_contraction_velocity * self.optimal_fiber_length)
        lnorm = lm / self.optimal_fiber_length
        fiber = (activation * self.active_force_length(lnorm) * self.force_velocity(v_norm, activation, smooth)
                 + self.passive_force_length(lnorm, smooth))
        return fiber * cos_phi * self.max_isometric_force

    def explicit_rhs(self, excitation, activation, fiber_length, mt_length):
        """d/dt of (activation, fibre length [m]) of OpenSim's explicit model, for re-simulation."""
        dadt = self.activation_dynamics.derivative(excitation, activation)
        return dadt, self.fiber_velocity(activation, fiber_length, mt_length)


def gait2392(names, **overrides) -> ThelenMuscles:
    """Shorthand: gait2392 Thelen2003 muscles by OpenSim name (e.g. 'vas_lat_r')."""
    return ThelenMuscles.from_osim(names, GAIT2392, **overrides)
