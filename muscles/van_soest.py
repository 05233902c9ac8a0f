"""van Soest & Bobbert (1993) Hill-type muscle with Hatze activation (van Soest & Casius 2000).

Constants come from data/vansoest_bobbert_muscle_constants.csv.  Lengths in m, CE velocity
v in l_opt/s (shortening negative), forces normalised by F_max.  No pennation (as in the model).

Force-velocity (CE), with F_isom the force-length factor, q the active state,
a_r = a_rel (times F_isom when l_CE > l_opt) and b_r = b_rel min(1, q/0.3):
- concentric (v <= 0):  F = q [ (F_isom + a_r) b_r / (b_r - v) - a_r ];
- eccentric (v > 0): hyperbola with asymptote fasympt q F_isom, continuous at v = 0, with
  dF/dv = slopfac x the concentric slope there.
The forward form (velocity -> force) is what collocation uses.  The inverse (force -> velocity,
:meth:`ce_velocity`) is continued linearly beyond 95 % of the way to the eccentric asymptote
(C1); the source's 'sloplin = 200' continuation is not specified precisely enough in our
sources to transcribe, so this is our stated choice.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _math as m
from .activation import HatzeActivation
from .validation import broadcast_parameters, check_hill_parameters

CONSTANTS_FILE = Path(__file__).parent / "data" / "vansoest_bobbert_muscle_constants.csv"


def read_constants(path=CONSTANTS_FILE) -> dict:
    out = {}
    with open(path) as f:
        for row in csv.DictReader(line for line in f if not line.startswith("#")):
            try:
                out[row["name"]] = float(row["value"])
            except ValueError:
                pass  # formula entries such as vfact
    return out


@dataclass(frozen=True)
class VanSoestConstants:
    width: float = 0.56
    arel: float = 0.41
    brel: float = 5.2  # [1/s]
    slopfac: float = 2.0
    fasympt: float = 1.5
    see_strain: float = 0.04
    pee_slack: float = 1.4  # [l_opt]
    vfact_q: float = 0.3  # b_rel scaled by min(1, q / vfact_q)
    fisom_floor: float = 1e-4

    @classmethod
    def from_file(cls, path=CONSTANTS_FILE):
        c = read_constants(path)
        missing = [k for k in ("width", "arel", "brel", "slopfac", "fasympt", "see_strain", "pee_slack") if k not in c]
        if missing:
            raise ValueError(f"{Path(path).name}: missing constant(s) {missing}.")
        return cls(**{k: c[k] for k in ("width", "arel", "brel", "slopfac", "fasympt", "see_strain", "pee_slack")})


def _hatze_from_file(path=CONSTANTS_FILE):
    c = read_constants(path)
    return HatzeActivation(m=c["m"], c=c["c"], q0=c["q0"], k=c["k"], eta=c["eta"], nu=c["nu"])


@dataclass(frozen=True)
class VanSoestMuscles:
    names: tuple
    max_isometric_force: np.ndarray  # [N]
    optimal_fiber_length: np.ndarray  # CE optimum length [m]
    tendon_slack_length: np.ndarray  # SEE slack length [m]
    constants: VanSoestConstants = field(default_factory=VanSoestConstants.from_file)
    activation_dynamics: HatzeActivation = field(default_factory=_hatze_from_file)
    smoothing_velocity: float = 0.01  # [l_opt/s], smooth switch at v = 0 in the smooth form
    smoothing_length: float = 1e-3  # [l_opt], softplus widths of SEE/PEE slack

    def __post_init__(self):
        broadcast_parameters(self)
        check_hill_parameters(self, "lce_opt", "SEE l_slack")

    @property
    def n(self):
        return len(self.names)

    # elastic elements ---------------------------------------------------------
    def see_force(self, see_length, smooth=False):
        """Normalised SEE force F/F_max = (l - l_slack)^2 / (strain l_slack)^2 beyond slack."""
        ls = self.tendon_slack_length
        x = see_length - ls
        x = m.softplus(x, self.smoothing_length * ls) if smooth else m.maximum(x, 0.0)
        return (x / (self.constants.see_strain * ls)) ** 2

    def pee_force(self, ce_length, smooth=False):
        c = self.constants
        lopt = self.optimal_fiber_length
        x = ce_length - c.pee_slack * lopt
        x = m.softplus(x, self.smoothing_length * lopt) if smooth else m.maximum(x, 0.0)
        k = 0.5 / ((1 + c.width - c.pee_slack) * lopt) ** 2
        return k * x ** 2

    def force_length(self, lce_rel, smooth=False):
        c = self.constants
        f = 1 - ((lce_rel - 1) / c.width) ** 2
        if smooth:
            return c.fisom_floor + m.softplus(f - c.fisom_floor, 1e-3)
        return m.maximum(f, c.fisom_floor)

    # contractile element ------------------------------------------------------
    def _hill(self, q, lce_rel, smooth=False):
        c = self.constants
        fisom = self.force_length(lce_rel, smooth)
        if smooth:
            s = m.smooth_step(lce_rel - 1, 1e-3)
            a_r = c.arel * (1 - s + s * fisom)
            b_r = c.brel * (1 - m.softplus(1 - q / c.vfact_q, 1e-3))
        else:
            a_r = m.where(lce_rel > 1, c.arel * fisom, c.arel + 0 * fisom)
            b_r = c.brel * m.minimum(1.0, q / c.vfact_q)
        f_asy = c.fasympt * fisom
        c_e = (f_asy - fisom) * b_r / (c.slopfac * (fisom + a_r))
        return fisom, a_r, b_r, f_asy, c_e

    def ce_force(self, q, lce_rel, v, smooth=False, linear_tails=False):
        """Normalised CE force from active state q, l_CE/l_opt and v [l_opt/s] (forward form).
        ``linear_tails``: beyond 95 % of the way to the eccentric asymptote (v = 19 c_e) follow
        the tangent line of :meth:`ce_velocity`'s continuation, and beyond the concentric
        zero-force velocity (-b_r F_isom / a_r) the tangent there (a negative force growing
        linearly).  Needed where q can drop at once to q0 (no activation dynamics): on the bare
        hyperbolas such a muscle has no velocity that balances a loaded SEE, and at velocities far
        from zero force dF/dv -> 0 leaves the equilibrium without a handle on v (collocation's
        multipliers ran to 1e17).  :meth:`ce_velocity` with the same flag is its inverse."""
        fisom, a_r, b_r, f_asy, c_e = self._hill(q, lce_rel, smooth)
        if smooth:
            v_pos = m.smooth_max0(v, self.smoothing_velocity)
            v_neg = v - v_pos
        else:
            v_pos, v_neg = m.maximum(v, 0.0), m.minimum(v, 0.0)
        conc = (fisom + a_r) * b_r / (b_r - v_neg) - a_r
        ecc = f_asy - (f_asy - fisom) * c_e / (v_pos + c_e)
        if linear_tails:
            v_thr = 19.0 * c_e
            line = f_asy - 0.05 * (f_asy - fisom) + (v_pos - v_thr) * (f_asy - fisom) / (400.0 * c_e)
            ecc = m.where(v_pos < v_thr, f_asy - (f_asy - fisom) * c_e / (m.minimum(v_pos, v_thr) + c_e), line)
            v_c, slope_c = self._concentric_tail(fisom, a_r, b_r)
            conc = m.where(v_neg > v_c, (fisom + a_r) * b_r / (b_r - m.maximum(v_neg, v_c)) - a_r,
                           slope_c * (v_neg - v_c))
        return q * (conc + ecc - fisom)

    def force_velocity_branch(self, q, lce_rel, v):
        """Where v [l_opt/s] lies on the curve of ``ce_force(..., linear_tails=True)``: +1 on the
        eccentric tail line, -1 on the concentric one, 0 on the hyperbolas (the original model,
        where the two curves are the same)."""
        fisom, a_r, b_r, f_asy, c_e = self._hill(q, lce_rel)
        v_c, _ = self._concentric_tail(fisom, a_r, b_r)
        v = np.asarray(v, float)
        return np.where(v > 19.0 * np.asarray(c_e), 1, np.where(v < np.asarray(v_c), -1, 0))

    @staticmethod
    def _concentric_tail(fisom, a_r, b_r):
        """Zero-force shortening velocity [l_opt/s] and the hyperbola's slope dF/dv there."""
        return -b_r * fisom / a_r, a_r ** 2 / (b_r * (fisom + a_r))

    def ce_velocity(self, q, lce_rel, force_norm, linear_tails=False):
        """Inverse: CE velocity [l_opt/s] from normalised CE force (explicit model, exact form).
        ``linear_tails``: a negative CE force follows :meth:`ce_force`'s concentric tail line (the
        eccentric line is always there)."""
        fisom, a_r, b_r, f_asy, c_e = self._hill(q, lce_rel)
        f = force_norm / q
        if linear_tails:
            v_c, slope_c = self._concentric_tail(fisom, a_r, b_r)
            conc = m.where(f < 0, v_c + f / slope_c, b_r - (fisom + a_r) * b_r / (m.maximum(f, 0.0) + a_r))
        else:
            conc = b_r - (fisom + a_r) * b_r / (f + a_r)
        f_thr = fisom + 0.95 * (f_asy - fisom)
        ecc_v = lambda ff: c_e * (ff - fisom) / (f_asy - ff)  # noqa: E731
        slope = c_e * (f_asy - fisom) / (f_asy - f_thr) ** 2
        ecc = m.where(f < f_thr, ecc_v(m.minimum(f, f_thr)), ecc_v(f_thr) + slope * (f - f_thr))
        return m.where(f <= fisom, conc, ecc)

    # activation ---------------------------------------------------------------
    def active_state(self, gamma, lce_rel):
        return self.activation_dynamics.active_state(gamma, lce_rel)

    def equilibrium_residual(self, q, ce_length, v, mtc_length, smooth=True):
        """CE + PEE force minus SEE force (normalised by F_max); v in l_opt/s."""
        lce_rel = ce_length / self.optimal_fiber_length
        return (self.ce_force(q, lce_rel, v, smooth) + self.pee_force(ce_length, smooth)
                - self.see_force(mtc_length - ce_length, smooth))

    def rigid_tendon_force(self, q, mtc_length, mtc_velocity, smooth=False):
        """Force [N] with a rigid SEE (length l_slack): l_CE = l_MTC - l_slack, v_CE = v_MTC."""
        lce = mtc_length - self.tendon_slack_length
        v = mtc_velocity / self.optimal_fiber_length
        f = self.ce_force(q, lce / self.optimal_fiber_length, v, smooth) + self.pee_force(lce, smooth)
        return f * self.max_isometric_force

    def ce_velocity_explicit(self, q, ce_length, mtc_length):
        """dl_CE/dt [m/s] of the explicit model: F_CE = F_SEE - F_PEE, then inverse F-V."""
        lce_rel = ce_length / self.optimal_fiber_length
        f_ce = self.see_force(mtc_length - ce_length) - self.pee_force(ce_length)
        return self.ce_velocity(q, lce_rel, f_ce) * self.optimal_fiber_length
