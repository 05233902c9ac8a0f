"""Transcription schemes: where variables live inside one mesh interval and which defects tie them.

Each scheme describes one interval in normalised time tau in [0, 1]:
- ``state_tau``: state nodes owned by the interval (the interval end belongs to the next one);
- ``control_tau``: control/algebraic nodes owned by the interval (the phase end is added for
  schemes with ``control_at_end``);
- the defects are built by :mod:`ocp.transcription`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as npleg


def _lagrange_matrices(nodes):
    """For Lagrange basis on `nodes`: derivative matrix C[r, j] = l_r'(nodes[j]), end values D[r] = l_r(1),
    quadrature weights B[r] (copies: the cached arrays must not be changed by callers)."""
    return tuple(m.copy() for m in _lagrange_matrices_cached(tuple(float(x) for x in nodes)))


@lru_cache(maxsize=64)  # every phase of every build asks for the same few (~5 ms each)
def _lagrange_matrices_cached(nodes):
    n = len(nodes)
    C = np.zeros((n, n))
    D = np.zeros(n)
    B = np.zeros(n)
    for r in range(n):
        coeffs = np.poly1d([1.0])
        for s in range(n):
            if s != r:
                coeffs = coeffs * np.poly1d([1.0, -nodes[s]]) / (nodes[r] - nodes[s])
        D[r] = coeffs(1.0)
        dcoeffs = np.polyder(coeffs)
        C[r, :] = dcoeffs(nodes)
        B[r] = np.polyint(coeffs)(1.0)
    return C, D, B


def legendre_points(degree):
    x = npleg.leggauss(degree)[0]
    return 0.5 * (x + 1)


def radau_points(degree):
    """Right Radau (Gauss-Radau IIA) points on (0, 1], last point 1."""
    if degree == 1:
        return np.array([1.0])
    # roots of P_{d-1}(x) - P_d(x) in [-1, 1] mapped with x -> (1 - x)/2 reversed gives left; use right form
    c = np.zeros(degree + 1)
    c[degree - 1] = 1.0
    c[degree] = -1.0  # P_{d-1} - P_d: roots include x = 1? no: P_{d-1}(1) - P_d(1) = 0 -> x = 1 is a root
    roots = np.sort(np.real(npleg.legroots(c)))
    return 0.5 * (roots + 1)


@lru_cache(maxsize=32)  # asked for at every node set of every build
def _points(kind, degree):
    return radau_points(degree) if kind == "radau" else legendre_points(degree)


@dataclass(frozen=True)
class Collocation:
    """Orthogonal collocation of given degree at Legendre or Radau points.

    Controls and algebraic variables live at the collocation points (so a smooth control is
    represented to the same order as the states).  Expected convergence order of the
    objective: Legendre 2d, Radau 2d - 1.
    """

    points: str = "radau"
    degree: int = 3

    def __post_init__(self):
        if self.points not in ("radau", "legendre"):
            raise ValueError(f"collocation points must be 'radau' or 'legendre', got '{self.points}'.")
        if not (1 <= self.degree <= 9):
            raise ValueError(f"collocation degree must be 1..9, got {self.degree}.")

    @property
    def name(self):
        return f"{self.points}{self.degree}"

    @property
    def tau(self):
        return _points(self.points, self.degree).copy()

    @property
    def state_tau(self):
        tau = self.tau
        return np.concatenate([[0.0], tau[:-1] if self.points == "radau" else tau])

    @property
    def control_tau(self):
        return self.tau

    control_at_end = False

    @property
    def order(self):
        return 2 * self.degree - 1 if self.points == "radau" else 2 * self.degree

    def matrices(self):
        return _lagrange_matrices(np.concatenate([[0.0], self.tau]))


@dataclass(frozen=True)
class Trapezoidal:
    """Trapezoidal rule: states and controls at mesh points; order 2."""

    name = "trapezoidal"
    state_tau = np.array([0.0])
    control_tau = np.array([0.0])
    control_at_end = True
    order = 2


@dataclass(frozen=True)
class HermiteSimpson:
    """Separated Hermite-Simpson: states and controls at mesh points and midpoints; order 4."""

    name = "hermite-simpson"
    state_tau = np.array([0.0, 0.5])
    control_tau = np.array([0.0, 0.5])
    control_at_end = True
    order = 4


def scheme_from_name(name: str):
    """'radau3', 'legendre2', 'trapezoidal', 'hermite-simpson' -> scheme object."""
    key = name.lower().replace("_", "-")
    if key in ("trapezoidal", "trap"):
        return Trapezoidal()
    if key in ("hermite-simpson", "hs"):
        return HermiteSimpson()
    for points in ("radau", "legendre"):
        if key.startswith(points):
            return Collocation(points, int(key[len(points):] or 3))
    raise ValueError(f"unknown transcription '{name}': use radauN, legendreN, trapezoidal or hermite-simpson.")
