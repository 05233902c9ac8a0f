"""Elementwise maths that works on numpy arrays and on CasADi symbols alike.

Muscle curves are written once with these helpers; a numpy input gives a numpy
output, a CasADi SX/MX/DM input gives a CasADi expression.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*values) -> bool:
    return any(isinstance(v, _CASADI_TYPES) for v in values)


def _pick(name, *values):
    return getattr(ca, name) if is_symbolic(*values) else getattr(np, name)


def exp(x):
    return _pick("exp", x)(x)


def log(x):
    return _pick("log", x)(x)


def sqrt(x):
    return _pick("sqrt", x)(x)


def sin(x):
    return _pick("sin", x)(x)


def cos(x):
    return _pick("cos", x)(x)


def tanh(x):
    return _pick("tanh", x)(x)


def arcsin(x):
    return ca.asin(x) if is_symbolic(x) else np.arcsin(x)


def sinh(x):
    return _pick("sinh", x)(x)


def where(condition, if_true, if_false):
    """Elementwise choice; exact, not smooth (use in the exact forms only)."""
    if is_symbolic(condition, if_true, if_false):
        return ca.if_else(condition, if_true, if_false)
    return np.where(condition, if_true, if_false)


def minimum(a, b):
    return ca.fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def maximum(a, b):
    return ca.fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def clip(x, lo, hi):
    return minimum(maximum(x, lo), hi)


def smooth_max0(x, width):
    """Smooth max(x, 0): 0.5 (x + sqrt(x^2 + w^2)). Off by at most w/2 (at x = 0)."""
    return 0.5 * (x + sqrt(x * x + width * width))


def softplus(x, width):
    """Smooth max(x, 0) with exponential tails: w log(1 + exp(x/w)); off by w ln 2 at x = 0.

    Written in the overflow-safe form max(x,0) + w log(1 + exp(-|x|/w)).
    """
    if is_symbolic(x):
        return ca.fmax(x, 0) + width * ca.log(1 + ca.exp(-ca.fabs(x) / width))
    x = np.asarray(x, dtype=float)
    return np.maximum(x, 0) + width * np.log1p(np.exp(-np.abs(x) / width))


def smooth_step(x, width):
    """Smooth Heaviside step 0.5 (1 + tanh(x / w))."""
    return 0.5 * (1 + tanh(x / width))


def as_column(values):
    """Parameters as a float array; CasADi treats a 1-D numpy array as a column."""
    return np.asarray(values, dtype=float)
