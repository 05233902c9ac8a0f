"""What to solve: phases, variables, dynamics, constraints and objective (no muscles, no bikes).

A problem is built step by step::

    ocp = OptimalControlProblem()
    ph = ocp.add_phase(duration=Free(0.1, 5.0, guess=1.0), intervals=40)
    x = ph.state("x", lower=-1, upper=1, initial=0.0)
    u = ph.control("u", lower=-1, upper=1)
    ph.dynamics({x: u})
    ocp.minimize(ph.duration)

Expressions are CasADi SX in the symbols returned by ``state``/``control``/``algebraic``/
``parameter``/``constant``/``signal``, the phase time ``ph.time``, and the boundary placeholders
``ph.initial(x)``, ``ph.final(x)``, ``ph.duration``, ``ph.start_time`` and ``ph.integral(expr)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .schemes import Collocation, scheme_from_name


@dataclass(frozen=True)
class Free:
    """A free scalar (phase duration, start time) with bounds and an initial guess.  ``scale``: the
    NLP variable is the value divided by it (a phase duration's default: its guess's magnitude, at
    least 1e-3).  A scale of its own lets neighbouring problems (a continuation) keep one NLP."""

    lower: float
    upper: float
    guess: float | None = None
    scale: float | None = None

    def __post_init__(self):
        if not self.lower <= self.upper:
            raise ValueError(f"Free: lower ({self.lower}) must not exceed upper ({self.upper}).")
        if self.scale is not None and not self.scale > 0:
            raise ValueError(f"Free: scale must be > 0, got {self.scale}.")

    @property
    def variable_scale(self):
        """What the NLP variable is scaled by: ``scale``, else the guess's magnitude, at least 1e-3."""
        return float(self.scale) if self.scale is not None else max(abs(self.initial_guess), 1e-3)

    @property
    def initial_guess(self):
        if self.guess is not None:
            return self.guess
        if np.isfinite(self.lower) and np.isfinite(self.upper):
            return 0.5 * (self.lower + self.upper)
        return self.lower if np.isfinite(self.lower) else (self.upper if np.isfinite(self.upper) else 0.0)


@dataclass
class Variable:
    """One (possibly vector) decision variable declared on a phase or the problem."""

    name: str
    kind: str  # state, control, algebraic, parameter, constant
    symbol: Any
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    guess: Any
    initial: tuple | None = None  # (lower, upper) at phase start
    final: tuple | None = None
    piecewise_constant: bool = False  # controls only: one value per mesh interval

    @property
    def size(self):
        return self.symbol.numel()


@dataclass
class Signal:
    """A known function of time sampled at the control nodes at solve time."""

    name: str
    symbol: Any
    function: Any
    held: bool = False  # one value over the whole phase (Phase.constant): needs no fixed node times

    @property
    def size(self):
        return self.symbol.numel()

    def values(self, times):
        t = np.asarray(times, float)
        if self.held:
            return np.repeat(np.asarray(self.function, float).reshape(self.size, 1), t.size, axis=1)
        vals = np.asarray(self.function(t), float)
        if vals.size != self.size * t.size or not np.all(np.isfinite(vals)):
            raise ValueError(f"signal '{self.name}': function(t) must give {self.size} finite value(s) per time "
                             f"for {t.size} times, got shape {vals.shape}"
                             f"{'' if np.all(np.isfinite(vals)) else ' with NaN/inf'}.")
        return vals.reshape(self.size, t.size)


def _vec(value, n, what):
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        return np.full(n, arr[0])
    if arr.size != n:
        raise ValueError(f"{what}: expected 1 or {n} values, got {arr.size}.")
    return arr


def as_sx(expr):
    """An expression (number, numpy array or SX) as CasADi SX."""
    return expr if isinstance(expr, ca.SX) else ca.SX(expr)


def _constraint_entry(expr, lower, upper, scale, what):
    """(vectorised expression, lower, upper, scale) with bounds broadcast to its size."""
    expr = ca.vec(as_sx(expr))
    n = expr.numel()
    return (expr, _vec(lower, n, f"{what} lower"), _vec(upper, n, f"{what} upper"), _vec(scale, n, f"{what} scale"))


def _bounds_pair(spec, n, what):
    """A boundary spec: a value (fixed) or a (lower, upper) pair."""
    if spec is None:
        return None
    if isinstance(spec, tuple) and len(spec) == 2:
        return _vec(spec[0], n, what), _vec(spec[1], n, what)
    v = _vec(spec, n, what)
    return v, v


class Phase:
    """A time interval with its own mesh, variables and dynamics."""

    def __init__(self, problem, index, name, duration, intervals, scheme, link):
        self.problem = problem
        self.index = index
        self.name = name
        if isinstance(scheme, str):
            scheme = scheme_from_name(scheme)
        self.scheme = scheme
        if int(intervals) < 1:
            raise ValueError(f"phase '{name}': intervals must be >= 1, got {intervals}.")
        self.intervals = int(intervals)
        if isinstance(duration, Free):
            if duration.lower < 0:
                raise ValueError(f"phase '{name}': duration lower bound must be >= 0.")
            self.duration_spec = duration
        else:
            if not float(duration) > 0:
                raise ValueError(f"phase '{name}': duration must be > 0 s, got {duration}.")
            self.duration_spec = float(duration)
        self.link = link
        self.variables: list[Variable] = []
        self.time = ca.SX.sym(f"t_{name}")
        self.duration = ca.SX.sym(f"T_{name}")
        self.start_time = ca.SX.sym(f"t0_{name}")
        self._dynamics: dict = {}
        self.path_constraints: list = []
        self.integrals: list = []  # (placeholder, integrand)
        self.boundary_placeholders: list = []  # (placeholder, symbol index, 'initial'|'final')
        self.signals: list[Signal] = []

    def bound_duration(self, lower, upper):
        """New bounds [s] of this phase's free duration, also after transcription: a transcription
        reads them at every solve, so the same NLP is solved again within other bounds (a trust
        region on the durations) without being built again.  The guess stays."""
        if not isinstance(self.duration_spec, Free):
            raise ValueError(f"phase '{self.name}': its duration is fixed; give it as Free(...) to bound it.")
        if not 0 <= lower <= upper:
            raise ValueError(f"phase '{self.name}': duration bounds must satisfy 0 <= lower <= upper, "
                             f"got {lower}, {upper}.")
        self.duration_spec = Free(float(lower), float(upper), self.duration_spec.guess, self.duration_spec.scale)

    # ---------------------------------------------------------------- declarations
    def _add(self, kind, name, size, lower, upper, scale, guess, initial=None, final=None):
        if any(v.name == name for v in self.variables):
            raise ValueError(f"phase '{self.name}': a variable named '{name}' already exists.")
        sym = ca.SX.sym(name, size)
        lo = _vec(lower, size, f"{name} lower")
        hi = _vec(upper, size, f"{name} upper")
        if np.any(lo > hi):
            raise ValueError(f"{name}: lower bound exceeds upper bound.")
        sc = _vec(scale, size, f"{name} scale")
        if np.any(sc <= 0):
            raise ValueError(f"{name}: scale must be > 0.")
        var = Variable(name, kind, sym, lo, hi, sc, guess,
                       _bounds_pair(initial, size, f"{name} initial"), _bounds_pair(final, size, f"{name} final"))
        self.variables.append(var)
        return sym

    def state(self, name, lower=-np.inf, upper=np.inf, *, size=1, scale=1.0, guess=None, initial=None, final=None):
        """A differential state.  ``initial``/``final``: a fixed value or a (lower, upper) pair."""
        return self._add("state", name, size, lower, upper, scale, guess, initial, final)

    def control(self, name, lower=-np.inf, upper=np.inf, *, size=1, scale=1.0, guess=None,
                piecewise_constant=False):
        """A control.  By default it has a value at every control node (same order as the states);
        ``piecewise_constant=True`` gives one value per mesh interval (natural for bang-bang
        controls, and exactly what a re-simulation with interval-wise constant input sees)."""
        if piecewise_constant and not isinstance(self.scheme, Collocation):
            raise ValueError(f"control '{name}': piecewise_constant needs a collocation scheme (radauN/legendreN), "
                             f"not {self.scheme.name}.")
        sym = self._add("control", name, size, lower, upper, scale, guess)
        self.variables[-1].piecewise_constant = bool(piecewise_constant)
        return sym

    def algebraic(self, name, lower=-np.inf, upper=np.inf, *, size=1, scale=1.0, guess=None):
        """A variable at the control nodes fixed by path constraints (e.g. fibre velocity)."""
        return self._add("algebraic", name, size, lower, upper, scale, guess)

    def signal(self, name, function, *, size=1):
        """A known input of time, e.g. a prescribed muscle-tendon length: ``function(t)`` (t an array
        of times [s], returns shape (n,) or (size, n)) is sampled at the control nodes when the
        problem is solved, so :meth:`set_signal` changes it without rebuilding the NLP.  Needs
        fixed node times: this phase and all before it of fixed duration, a fixed start time."""
        self._check_new_name(name)
        if not callable(function):
            raise TypeError(f"signal '{name}': function must be callable as function(times).")
        sig = Signal(name, ca.SX.sym(name, size), function)
        self.signals.append(sig)
        return sig.symbol

    def _check_new_name(self, name):
        if any(v.name == name for v in self.variables) or any(g.name == name for g in self.signals):
            raise ValueError(f"phase '{self.name}': a variable or signal named '{name}' already exists.")

    def constant(self, name, value, *, size=None):
        """A value held over this phase (the same at every node), not optimised: e.g. the
        excitation pattern of an on/off phase.  Unlike a problem constant it leaves phases of the
        same model with the same node function (only its value differs), and unlike a signal it
        needs no fixed node times.  :meth:`set_signal` changes it without rebuilding."""
        value = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        n = value.size if size is None else int(size)
        if value.size not in (1, n) or not np.all(np.isfinite(value)):
            raise ValueError(f"phase '{self.name}': constant '{name}' needs {n} finite value(s), got {value}.")
        self._check_new_name(name)
        sig = Signal(name, ca.SX.sym(name, n), np.broadcast_to(value, (n,)).copy(), held=True)
        self.signals.append(sig)
        return sig.symbol

    def set_signal(self, name, function):
        for g in self.signals:
            if g.name == name:
                if g.held:
                    value = np.atleast_1d(np.asarray(function, float)).ravel()
                    if value.size not in (1, g.size):
                        raise ValueError(f"phase constant '{name}' needs {g.size} value(s), got {value.size}.")
                    g.function = np.broadcast_to(value, (g.size,)).copy()
                    return
                g.function = function
                return
        raise KeyError(f"phase '{self.name}' has no signal '{name}'; it has {[g.name for g in self.signals]}.")

    def set_bounds(self, name, lower=None, upper=None):
        """New bounds for a variable; a built NLP takes them at the next solve (no rebuild)."""
        v = self.variable(name)
        lo = v.lower if lower is None else _vec(lower, v.size, f"{name} lower")
        hi = v.upper if upper is None else _vec(upper, v.size, f"{name} upper")
        if np.any(lo > hi):
            raise ValueError(f"{name}: lower bound exceeds upper bound.")
        v.lower, v.upper = lo, hi

    def set_guess(self, name, guess):
        """A new initial guess for a variable: a value, an array over its nodes or a function of time."""
        self.variable(name).guess = guess

    def of_kind(self, kind):
        return [v for v in self.variables if v.kind == kind]

    def variable(self, name):
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"phase '{self.name}' has no variable '{name}'; it has {[v.name for v in self.variables]}.")

    # ---------------------------------------------------------------- equations
    def dynamics(self, rates):
        """d(state)/dt for every state: ``{state_symbol: rate_expression}`` for scalar states, or a
        list of (state_symbol, rate_expression) pairs (vector symbols cannot be dictionary keys)."""
        for sym, rate in (rates.items() if isinstance(rates, dict) else rates):
            var = self._var_of(sym, "state")
            rate = as_sx(rate)
            if rate.shape != var.symbol.shape:
                rate = ca.reshape(rate, var.symbol.shape)
            self._dynamics[var.name] = rate

    def _var_of(self, sym, kind):
        for v in self.variables:
            if v.kind == kind and v.symbol.shape == sym.shape and ca.is_equal(v.symbol, sym):
                return v
        raise ValueError(f"phase '{self.name}': {sym} is not a {kind} of this phase.")

    def path_constraint(self, expr, lower=0.0, upper=0.0, scale=1.0):
        """lower <= expr/scale... evaluated at every control node; equality by default."""
        self.path_constraints.append(_constraint_entry(expr, lower, upper, scale, "path"))

    def integral(self, integrand):
        """Placeholder for the integral of ``integrand`` over the phase (quadrature of the scheme)."""
        integrand = as_sx(integrand)
        if integrand.numel() != 1:
            raise ValueError("integral: the integrand must be scalar (sum it first).")
        ph = ca.SX.sym(f"int{len(self.integrals)}_{self.name}")
        self.integrals.append((ph, integrand))
        return ph

    def _boundary(self, sym, where):
        var = self._var_of(sym, "state")
        for ph, name, w in self.boundary_placeholders:
            if name == var.name and w == where:
                return ph
        ph = ca.SX.sym(f"{where}_{var.name}_{self.name}", var.size)
        self.boundary_placeholders.append((ph, var.name, where))
        return ph

    def initial(self, state):
        """Placeholder for a state's value at the start of the phase."""
        return self._boundary(state, "initial")

    def final(self, state):
        """Placeholder for a state's value at the end of the phase."""
        return self._boundary(state, "final")

    # ---------------------------------------------------------------- helpers
    def signal_symbols(self):
        return ca.vertcat(*[g.symbol for g in self.signals]) if self.signals else ca.SX(0, 1)

    def symbols(self, kind):
        vs = self.of_kind(kind)
        return ca.vertcat(*[v.symbol for v in vs]) if vs else ca.SX(0, 1)

    def check(self):
        missing = [v.name for v in self.of_kind("state") if v.name not in self._dynamics]
        if missing:
            raise ValueError(f"phase '{self.name}': no dynamics given for state(s) {missing}.")

    def state_rates(self):
        return ca.vertcat(*[self._dynamics[v.name] for v in self.of_kind("state")]) if self.of_kind("state") \
            else ca.SX(0, 1)


class OptimalControlProblem:
    """A multi-phase optimal control problem.  Solve it with :class:`ocp.IpoptSolver`."""

    def __init__(self, name="ocp", start_time: float | Free = 0.0):
        self.name = name
        self.phases: list[Phase] = []
        self.parameters: list[Variable] = []
        self.constants: list[Variable] = []
        self.start_time_spec = start_time
        self.boundary_constraints: list = []
        self.objective = None
        self.periodic_states: dict = {}
        self._transcription = None
        # a variable for each phase's start time when earlier durations are free (sparser Hessian)
        self.lift_phase_times = True

    def add_phase(self, duration, intervals=30, scheme=None, name=None, link=True) -> Phase:
        """A phase that starts where the previous one ends.  ``link``: states with equal names
        are continuous across the boundary with the previous phase."""
        name = name or f"p{len(self.phases)}"
        if any(p.name == name for p in self.phases):
            raise ValueError(f"a phase named '{name}' already exists.")
        ph = Phase(self, len(self.phases), name, duration, intervals, scheme or Collocation("radau", 3), link)
        self.phases.append(ph)
        self._transcription = None
        return ph

    def parameter(self, name, lower=-np.inf, upper=np.inf, *, size=1, scale=1.0, guess=None):
        """A time-invariant decision variable shared by all phases."""
        sym = ca.SX.sym(name, size)
        var = Variable(name, "parameter", sym, _vec(lower, size, name), _vec(upper, size, name),
                       _vec(scale, size, name), guess)
        self.parameters.append(var)
        return sym

    def constant(self, name, value, *, size=None):
        """A named value that is not optimised and can change between solves without rebuilding."""
        value = np.atleast_1d(np.asarray(value, dtype=float))
        sym = ca.SX.sym(name, value.size if size is None else size)
        self.constants.append(Variable(name, "constant", sym, value, value, np.ones(value.size), value))
        return sym

    def set_constant(self, name, value):
        for c in self.constants:
            if c.name == name:
                c.guess = _vec(value, c.size, name)
                return
        raise KeyError(f"no constant named '{name}'.")

    def constraint(self, expr, lower=0.0, upper=0.0, scale=1.0):
        """A boundary/event constraint on placeholders, parameters and constants."""
        self.boundary_constraints.append(_constraint_entry(expr, lower, upper, scale, "constraint"))

    def minimize(self, expr, scale=1.0):
        self.objective = (as_sx(expr), float(scale))

    def maximize(self, expr, scale=1.0):
        self.minimize(-expr, scale)

    def periodic(self, offsets: dict | None = None, states=None):
        """States at the end of the last phase equal those at the start of the first phase,
        plus an optional offset per state name (e.g. ``{'crank_angle': 2*pi}``)."""
        first = self.phases[0]
        names = states or [v.name for v in first.of_kind("state")]
        for n in names:
            self.periodic_states[n] = (offsets or {}).get(n, 0.0)

    @property
    def start_time(self):
        return self.phases[0].start_time
