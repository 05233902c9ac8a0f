"""Observed convergence order of each transcription under mesh refinement matches theory.

Problem with a known answer: min 1/2 int_0^2 (x^2 + u^2) dt, dx/dt = u, x(0) = 1;
optimal cost 1/2 tanh(2) (x = cosh(2 - t)/cosh(2)).
"""
import numpy as np
import pytest

from ocp import IpoptSolver, OptimalControlProblem, scheme_from_name

EXACT = 0.5 * np.tanh(2.0)


def objective_error(scheme, intervals):
    ocp = OptimalControlProblem("lq")
    ph = ocp.add_phase(2.0, intervals, scheme)
    x = ph.state("x", initial=1.0)
    u = ph.control("u")
    ph.dynamics({x: u})
    ocp.minimize(ph.integral(0.5 * (x ** 2 + u ** 2)))
    sol = IpoptSolver(tol=1e-14).solve(ocp)
    assert sol.success, sol.status
    return abs(sol.objective - EXACT)


@pytest.mark.parametrize("name", ["trapezoidal", "hermite-simpson", "radau1", "radau2", "radau3",
                                  "legendre1", "legendre2"])
def test_observed_order_matches_theory(name):
    scheme = scheme_from_name(name)
    errors = [objective_error(scheme, n) for n in (4, 8, 16)]
    observed = np.log2(errors[1] / errors[2])
    assert observed == pytest.approx(scheme.order, abs=0.3), (name, errors)
    assert errors[2] < errors[1] < errors[0]
