"""How to solve: IPOPT through CasADi's nlpsol, exact Hessian and MUMPS by default."""
from __future__ import annotations

import hashlib
import re
import time

import casadi as ca
import numpy as np

from .compiled import compiled, remember
from .compiled import enabled as compilation_enabled
from .hessian import NodeAssembly
from .solution import Solution
from .transcription import Transcription


# built NLP solvers by (settings, hash of the serialised MX NLP): problems of the same structure
# (continuation steps whose changes are constants and bounds) share one, so only the first pays
# the assembly and nlpsol (sprint walk step: ~2 s of build against 0.3-1 s of IPOPT)
_built: dict = {}
KEPT_BUILDS = 8
stats = {"built": 0, "shared": 0}


def structure_key(nlp) -> str:
    """Hash of a transcription's NLP (its ``nlp`` dict: f and g of the variables x and constants p):
    equal for transcriptions that differ only in bounds, guesses and constant values."""
    f = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    return hashlib.sha256(f.serialize().encode()).hexdigest()


class IpoptSolver:
    """IPOPT settings.  ``options`` are passed as ``ipopt.<name>`` (e.g. {'mu_strategy': 'adaptive'}).

    The transcription and the compiled NLP solver are cached on the problem, so solving again
    (a new guess, changed constants) costs no rebuild.  ``symbolic='MX'`` (default) keeps mapped
    function calls: cheap to build, slower to evaluate (optionally ``expand``-ed to SX by nlpsol);
    ``'SX'`` builds one SX graph: fast to evaluate, costlier to build when free phase times
    couple all nodes (work loop, 60 intervals: on/off build 1.8 s SX vs 0.07 s MX; fixed-time
    free-excitation solve 0.26 s SX vs 0.45 s MX in all).  ``assembled`` (default): the Jacobian
    and Hessian handed to IPOPT are assembled node by node (:mod:`ocp.hessian`), which needs no
    symbolic Hessian of the whole NLP and evaluates an MX NLP 2-6x faster; CasADi's own where the
    assembly does not apply.
    """

    def __init__(self, tol=1e-8, max_iter=3000, linear_solver="mumps", hessian="exact",
                 print_level=0, expand=False, mu_strategy="adaptive", symbolic="MX", options=None, warm_start=False,
                 assembled=True, compiled=False, share=None):
        if hessian not in ("exact", "limited-memory"):
            raise ValueError("hessian must be 'exact' or 'limited-memory'.")
        # the constraint Jacobian and exact Hessian assembled node by node (ocp.hessian) where that
        # applies, else CasADi's
        self.assembled = bool(assembled)
        # the assembly's node functions compiled to C (ocp.compiled; 10x faster to evaluate, cached
        # on disk, compiled once per model); off or failing: evaluated by CasADi
        self.compiled = bool(compiled)
        # built solvers shared between problems of one structure (structure_key): None, MX
        # transcriptions only; True, SX too (hashing an SX sprint NLP costs ~1.4 s against a ~6 s
        # build: worth it where one structure recurs, e.g. the steps of a homotopy in a constant)
        self.share = share
        self.tol, self.max_iter, self.linear_solver = tol, max_iter, linear_solver
        self.hessian, self.print_level, self.expand = hessian, print_level, expand
        self.symbolic = symbolic
        # adaptive barrier update: far fewer iterations on our stiff muscle problems than monotone
        self.options = {"mu_strategy": mu_strategy, **dict(options or {})}
        if warm_start:  # primal and dual start from a neighbouring optimum (continuation)
            self.options.setdefault("warm_start_init_point", "yes")

    def _key(self):
        return (self.tol, self.max_iter, self.linear_solver, self.hessian, self.print_level, self.expand, self.symbolic,
                self.assembled, self.compiled, tuple(sorted(self.options.items())))

    def build(self, problem):
        cache = getattr(problem, "_nlp_cache", None)
        if cache is None or cache[0] is not problem._transcription or cache[1] != self._key():
            t = time.perf_counter()
            if problem._transcription is None or problem._transcription.X is not getattr(ca, self.symbolic):
                problem._transcription = Transcription(problem, self.symbolic)
            tr = problem._transcription
            sharing = self.symbolic == "MX" if self.share is None else bool(self.share)
            shared = (self._key(), structure_key(tr.nlp)) if sharing else None
            if shared in _built:
                stats["shared"] += 1
                tr.node_assembly, solver = _built[shared]
                problem._nlp_cache = (tr, self._key(), solver, time.perf_counter() - t)
                return problem._nlp_cache
            opts = {"expand": self.expand and self.symbolic == "MX", "print_time": False, "error_on_fail": False,
                    "ipopt": {"tol": self.tol, "max_iter": self.max_iter, "linear_solver": self.linear_solver,
                              "hessian_approximation": self.hessian, "print_level": self.print_level,
                              "sb": "yes", **self.options}}
            # CasADi function names allow letters, digits and single underscores ('117.5rpm' is not one)
            name = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", f"solver_{problem.name}")).rstrip("_")
            nlp = tr.nlp
            if self.assembled:
                cached = getattr(tr, "node_assemblies", None)
                if cached is None:
                    cached = tr.node_assemblies = {}
                if self.compiled not in cached:
                    # IPOPT's f and g from a copy of the MX transcription with compiled node
                    # functions; every derivative it needs is the assembly's (the copy has none)
                    values = (Transcription(problem, "MX", node_function=compiled)
                              if self.compiled and self.symbolic == "MX" and compilation_enabled() else None)
                    na = NodeAssembly(tr, compiled=self.compiled, values=values)
                    if values is not None and (values.w.numel() != tr.w.numel() or values.lbg.size != tr.lbg.size):
                        raise RuntimeError("the compiled copy of the transcription differs from it in layout.")
                    cached[self.compiled] = ((na.hessian(), na.jacobian(), na.gradient(), (values or tr).nlp)
                                             if na.applies else None)
                assembly = tr.node_assembly = cached[self.compiled]
                if assembly is not None:
                    nlp = assembly[3]
                    if nlp is not tr.nlp:  # no derivatives of the compiled copy: none may be generated
                        opts.update(no_nlp_grad=True, calc_lam_p=False)
                    opts["jac_g"] = assembly[1]
                    if self.symbolic == "MX":
                        # CasADi's reverse sweep through MX maps costs 4x an assembled Jacobian; an SX
                        # gradient is cheap, and the sprint's cold free-STIM path (SX) is chaotic
                        # enough that the assembled one's rounding turned its convergence in 2000
                        # iterations into a failure
                        opts["grad_f"] = assembly[2]
                    if self.hessian == "exact":
                        opts["hess_lag"] = assembly[0]
            solver = ca.nlpsol(name, "ipopt", nlp, opts)
            stats["built"] += 1
            if shared is not None:
                remember(_built, shared, (getattr(tr, "node_assembly", None), solver), KEPT_BUILDS)
            problem._nlp_cache = (tr, self._key(), solver, time.perf_counter() - t)
        return problem._nlp_cache

    def accepts(self, problem, multipliers):
        """Whether (lam_x, lam_g) fit this problem's NLP (sizes), e.g. after a change of model."""
        return _fits(self.build(problem)[0], multipliers)

    def solve(self, problem, guess=None, multipliers=None) -> Solution:
        """Solve; ``guess`` may be a previous Solution (resampled onto this mesh) or a stored NLP
        vector.  ``multipliers``: (lam_x, lam_g) of a solve of an NLP of the same size (a neighbour
        in a continuation), passed to IPOPT as its start; use with ``warm_start=True``."""
        tr, _, solver, build_time = self.build(problem)
        w0 = tr.initial_guess(guess)
        consts = tr.constant_values()
        t = time.perf_counter()
        lbw, ubw = tr.bounds()
        start = {}
        if multipliers is not None:
            lam_x, lam_g = (np.asarray(m, float).ravel() for m in multipliers)
            if not _fits(tr, (lam_x, lam_g)):
                raise ValueError(f"multipliers of an NLP with {lam_x.size} variables and {lam_g.size} constraints "
                                 f"cannot start one with {w0.size} and {tr.lbg.size}.")
            start = {"lam_x0": lam_x, "lam_g0": lam_g}
        res = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=tr.lbg, ubg=tr.ubg, p=consts, **start)
        stats = dict(solver.stats())
        stats.setdefault("t_wall_total", time.perf_counter() - t)
        stats["build_time_s"] = build_time
        w = np.array(res["x"]).ravel()
        obj = float(res["f"]) * problem.objective[1]
        sol = Solution(problem, tr, w, stats, obj, consts)
        sol.multipliers = (np.array(res["lam_x"]).ravel(), np.array(res["lam_g"]).ravel())
        return sol


def _fits(tr, multipliers):
    """Whether (lam_x, lam_g) have the sizes of transcription ``tr``'s variables and constraints."""
    return len(multipliers[0]) == tr.w.shape[0] and len(multipliers[1]) == tr.lbg.size
