"""Direct-collocation optimal control on CasADi + IPOPT.  Knows nothing of muscles or bikes.

- :mod:`ocp.problem` — what to solve (phases, variables, dynamics, constraints, objective)
- :mod:`ocp.schemes` — transcriptions: Radau/Legendre collocation, trapezoidal, Hermite-Simpson
- :mod:`ocp.transcription` — turning a problem into an NLP
- :mod:`ocp.solver` — how to solve (IPOPT)
- :mod:`ocp.solution` — what came out (status, sample, interpolate, DataFrame)
- :mod:`ocp.simulate` — re-simulation of a solution with scipy's solve_ivp
"""
import os

# One BLAS thread (unless the user set it): MUMPS's dense kernels on these sparse NLPs gain nothing
# from a second thread, which spun on the other core (a Hatze-rate step at 120 rpm alone: the same
# 17 s of IPOPT, with 13.6 s of system time on the other core; two such solves side by side, as in
# a 2-worker sweep: 17.4 -> 16.2 s each).  It acts only if OpenBLAS is not loaded yet (numpy
# imported first: no effect).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .problem import Free, OptimalControlProblem, Phase  # noqa: E402
from .schemes import Collocation, HermiteSimpson, Trapezoidal, scheme_from_name
from .solution import Solution, SolveFailedError
from .solver import IpoptSolver
from .transcription import Transcription

__all__ = ["Free", "OptimalControlProblem", "Phase", "Collocation", "HermiteSimpson", "Trapezoidal",
           "scheme_from_name", "Solution", "SolveFailedError", "IpoptSolver",
           "Transcription"]
