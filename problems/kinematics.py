"""Prescribed muscle-tendon kinematics for work-loop problems: l_MT(t) [m], v_MT(t) [m/s]."""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from muscles import _math as m


def fourier_fit(period, time, values, harmonics):
    """Least-squares Fourier coefficients (a0, (a_k), (b_k)) of one-period samples, and the worst residual."""
    w = 2 * np.pi / period
    cols = [np.ones_like(time)]
    for k in range(1, harmonics + 1):
        cols += [np.cos(k * w * time), np.sin(k * w * time)]
    B = np.array(cols).T
    c, *_ = np.linalg.lstsq(B, values, rcond=None)
    return (float(c[0]), tuple(c[1::2]), tuple(c[2::2])), float(np.max(np.abs(B @ c - values)))


@dataclass(frozen=True)
class FourierLength:
    """Periodic l_MT(t) = a0 + sum_k a_k cos(k w t) + b_k sin(k w t), w = 2 pi / period.

    Martin & Nichols represented each muscle's length with a 4th-order Fourier series; a
    sinusoid is the first-order case.  Works on numpy arrays and CasADi symbols.
    """

    period: float  # [s]
    a0: float  # mean length [m]
    cos_coeffs: tuple = ()
    sin_coeffs: tuple = ()

    def __post_init__(self):
        if not self.period > 0:
            raise ValueError(f"period must be > 0 s, got {self.period}.")
        if not self.a0 > 0:
            raise ValueError(f"mean muscle-tendon length must be > 0 m, got {self.a0}.")

    @classmethod
    def fit(cls, period, time, length, harmonics=24):
        """Least-squares Fourier series of sampled l_MT(t) over one period."""
        (a0, ak, bk), _ = fourier_fit(period, time, length, harmonics)
        return cls(period, a0, ak, bk)

    @property
    def omega(self):
        return 2 * np.pi / self.period

    def _harmonics(self, t):
        """cos(k w t), sin(k w t) for k = 1..K by the angle-addition recurrence: two trigonometric
        evaluations instead of 2K (the NLP evaluates these at every node and in its derivatives)."""
        n = max(len(self.cos_coeffs), len(self.sin_coeffs))
        c1, s1 = m.cos(self.omega * t), m.sin(self.omega * t)
        cs, ss = [c1], [s1]
        for _ in range(1, n):
            c, s_ = cs[-1], ss[-1]
            cs.append(c * c1 - s_ * s1)
            ss.append(s_ * c1 + c * s1)
        return cs, ss

    @cached_property
    def _symbolic(self):
        """(l_MT, v_MT) as one SX Function of t: building the series symbolically in Python costs
        ~10 ms per phase, calling the Function on a symbol is C++."""
        import casadi as ca

        t = ca.SX.sym("t")
        return ca.Function("mt_kinematics", [t], [self._length(t), self._velocity(t)])

    def length(self, t):
        """l_MT(t) [m]."""
        return self._symbolic(t)[0] if m.is_symbolic(t) else self._length(t)

    def velocity(self, t):
        """v_MT(t) [m/s], positive when lengthening."""
        return self._symbolic(t)[1] if m.is_symbolic(t) else self._velocity(t)

    def _length(self, t):
        cs, ss = self._harmonics(t)
        out = self.a0 + 0 * t
        for c, ck in zip(self.cos_coeffs, cs):
            out = out + c * ck
        for s_, sk in zip(self.sin_coeffs, ss):
            out = out + s_ * sk
        return out

    def _velocity(self, t):
        cs, ss = self._harmonics(t)
        w = self.omega
        out = 0 * t
        for k, (c, sk) in enumerate(zip(self.cos_coeffs, ss), 1):
            out = out - c * k * w * sk
        for k, (s_, ck) in enumerate(zip(self.sin_coeffs, cs), 1):
            out = out + s_ * k * w * ck
        return out

    def shortening_window(self, samples=3600):
        """(start, end) times [s] of the longest interval with v_MT < 0, within one cycle."""
        t = np.linspace(0, self.period, samples, endpoint=False)
        short = self.velocity(t) < 0
        if short.all() or not short.any():
            raise ValueError("the length change has no distinct shortening phase.")
        start = t[np.nonzero(short & ~np.roll(short, 1))[0][0]]
        end = t[np.nonzero(~short & np.roll(short, 1))[0][0]]
        return start, end


def sinusoid(mean_length, relative_amplitude, frequency_hz, phase_rad=0.0) -> FourierLength:
    """l_MT = L0 (1 + A sin(2 pi f t + phase)): the foundation demo's length change."""
    if not frequency_hz > 0:
        raise ValueError(f"frequency must be > 0 Hz, got {frequency_hz}.")
    amp = relative_amplitude * mean_length
    return FourierLength(1.0 / frequency_hz, mean_length, (amp * np.sin(phase_rad),), (amp * np.cos(phase_rad),))
