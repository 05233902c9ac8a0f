"""Direct-collocation optimal control on CasADi + IPOPT.  Knows nothing of muscles or bikes.

- :mod:`ocp.problem` — what to solve (phases, variables, dynamics, constraints, objective)
- :mod:`ocp.schemes` — transcriptions: Radau/Legendre collocation, trapezoidal, Hermite-Simpson
- :mod:`ocp.transcription` — turning a problem into an NLP
- :mod:`ocp.solver` — how to solve (IPOPT)
- :mod:`ocp.solution` — what came out (status, sample, interpolate, DataFrame)
- :mod:`ocp.simulate` — re-simulation of a solution with scipy's solve_ivp
"""
from .problem import Free, OptimalControlProblem, Phase
from .schemes import Collocation, HermiteSimpson, Trapezoidal, scheme_from_name
from .solution import Solution, SolveFailedError
from .solver import IpoptSolver
from .transcription import Transcription

__all__ = ["Free", "OptimalControlProblem", "Phase", "Collocation", "HermiteSimpson", "Trapezoidal",
           "scheme_from_name", "Solution", "SolveFailedError", "IpoptSolver",
           "Transcription"]
