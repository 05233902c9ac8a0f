"""What came out: a solved trajectory with status, resampling, expression sampling and table export.

A failed solve is *sealed*: its trajectory cannot be read (SolveFailedError names the IPOPT
status) until the caller explicitly calls :meth:`Solution.unseal` to inspect it.
"""
from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pandas as pd

from .problem import as_sx
from .schemes import Collocation


class SolveFailedError(RuntimeError):
    pass


# IPOPT statuses that CasADi reports as a success but that are not an optimum: "Feasible_Point_Found"
# (a point satisfying the constraints, optimality not checked; CasADi 3.x sets stats["success"]
# for it).  Seen as the held stage of the sprint's mesh rebalance
NOT_AN_OPTIMUM = ("Feasible_Point_Found",)


def _lagrange_eval(nodes, values, x):
    """Evaluate the interpolating polynomial through (nodes, values[:, i]) at points x."""
    out = np.zeros((values.shape[0], len(x)))
    for r, xr in enumerate(nodes):
        basis = np.ones(len(x))
        for s, xs in enumerate(nodes):
            if s != r:
                basis *= (x - xs) / (xr - xs)
        out += values[:, r:r + 1] * basis
    return out


class PhaseSolution:
    def __init__(self, owner, phase, data):
        self._owner = owner
        self.phase = phase
        self.name = phase.name
        self.start_time = data["start_time"]
        self.duration = data["duration"]
        self.state_time = data["state_time"]
        self.control_time = data["control_time"]
        self._values = data["values"]
        self._kinds = {v.name: v.kind for v in phase.variables}
        self._piecewise = {v.name for v in phase.variables if v.piecewise_constant}
        self._sizes = {v.name: v.size for v in phase.variables}
        N = phase.intervals
        self._intervals = N
        rel_s = (self.state_time - self.start_time) / self.duration * N
        rel_c = (self.control_time - self.start_time) / self.duration * N
        at_end = isinstance(phase.scheme, Collocation) is False
        self._node_sets = {"state": self._sets(rel_s, True), "control": self._sets(rel_c, at_end)}

    def _sets(self, rel, include_end):
        sets = []
        for k in range(self._intervals):
            if include_end:  # nodes on [k, k + 1], both ends
                idx = np.nonzero((rel >= k - 1e-9) & (rel <= k + 1 + 1e-9))[0]
            else:  # collocation controls: nodes in (k, k + 1]; the node at k belongs to interval k - 1
                idx = np.nonzero((rel > k + 1e-9) & (rel <= k + 1 + 1e-9))[0]
            sets.append((idx, rel[idx] - k))
        return sets

    @property
    def names(self):
        return list(self._values)

    def nodes(self, name):
        """(times, values) of a variable at its own nodes, values shaped (size, n_nodes)."""
        self._owner._check_sealed()
        kind = self._kinds[name]
        t = self.state_time if kind == "state" else self.control_time
        return t, self._values[name]

    def interpolate(self, name, times):
        """A variable at arbitrary times [s] (piecewise polynomial of the scheme); shape (size, n) or (n,)."""
        self._owner._check_sealed()
        if name not in self._values:
            raise KeyError(f"phase '{self.name}' has no variable '{name}'; it has {self.names}.")
        kind = "state" if self._kinds[name] == "state" else "control"
        vals = self._values[name]
        t = np.atleast_1d(np.asarray(times, float))
        rel = (t - self.start_time) / self.duration * self._intervals
        # a mesh point goes to the interval it starts (for a collocation control or algebraic that is
        # the next polynomial extrapolated to its tau = 0; taking the ending interval's node instead,
        # exact, sent the sprint's cold on/off and mesh-doubling solves on other, longer IPOPT paths)
        k = np.clip(np.floor(rel).astype(int), 0, self._intervals - 1)
        out = np.zeros((vals.shape[0], len(t)))
        for kk in np.unique(k):
            sel = k == kk
            idx, tau = self._node_sets[kind][kk]
            if name in self._piecewise:
                out[:, sel] = vals[:, idx[:1]]
            elif len(idx) == 1:
                out[:, sel] = vals[:, idx]
            else:
                out[:, sel] = _lagrange_eval(tau, vals[:, idx], rel[sel] - kk)
        return out[0] if vals.shape[0] == 1 else out

    def grid(self, grid="control"):
        if isinstance(grid, str):
            if grid == "control":
                return self.control_time
            if grid == "state":
                return self.state_time
            if grid == "mesh":
                return self.start_time + self.duration * np.linspace(0, 1, self._intervals + 1)
            raise ValueError(f"grid must be 'control', 'state', 'mesh' or an array of times, got '{grid}'.")
        return np.asarray(grid, float)

    def sample(self, expr, grid="control"):
        """Evaluate any expression of this phase's symbols on a grid: returns (times, values).

        values has shape (n,) for a scalar expression, else (numel, n)."""
        self._owner._check_sealed()
        t = self.grid(grid)
        ph = self.phase
        ocp = self._owner.problem
        syms = [ph.time] + [v.symbol for v in ph.variables]
        syms += [p.symbol for p in ocp.parameters] + [c.symbol for c in ocp.constants]
        signals = self._owner._signals[ph.index]
        syms += [g.symbol for g in signals]
        expr = as_sx(expr)
        f = ca.Function("sample", syms, [ca.vec(expr)])
        args = [t[None, :]]
        for v in ph.variables:
            args.append(np.atleast_2d(self.interpolate(v.name, t)).reshape(v.size, len(t)))
        for p in ocp.parameters:
            args.append(np.repeat(self._owner.parameters[p.name][:, None], len(t), 1))
        constants = self._owner.constants
        for c in ocp.constants:
            args.append(np.repeat(constants[c.name][:, None], len(t), 1))
        for g in signals:
            args.append(g.values(t))
        fm = f.map(len(t))
        val = np.array(fm(*args))
        return t, (val[0] if val.shape[0] == 1 else val)

    def to_dataframe(self, grid="control"):
        """All variables of the phase on a grid as a DataFrame (column per scalar, 'time' first)."""
        t = self.grid(grid)
        cols = {"time": t}
        for name in self.names:
            vals = np.atleast_2d(self.interpolate(name, t))
            if vals.shape[0] == 1:
                cols[name] = vals[0]
            else:
                for i in range(vals.shape[0]):
                    cols[f"{name}[{i}]"] = vals[i]
        df = pd.DataFrame(cols)
        df.insert(1, "phase", self.name)
        return df


class Solution:
    """Result of a solve.  ``success`` is False when IPOPT did not report an optimum (also where
    CasADi calls a feasible point a success, NOT_AN_OPTIMUM)."""

    def __init__(self, problem, transcription, w, stats, objective, constants_value):
        self.problem = problem
        self.status = stats.get("return_status", "unknown")
        self.success = bool(stats.get("success", False)) and self.status not in NOT_AN_OPTIMUM
        # constraints satisfied, optimum or not: where a feasible point is all a caller needs (a seed)
        self.feasible = self.success or self.status in NOT_AN_OPTIMUM
        self.iterations = int(stats.get("iter_count", -1))
        self.wall_time = float(stats.get("t_wall_total", np.nan))
        self.stats = stats
        self._objective = float(objective)
        self._sealed = not self.success
        self._w = np.asarray(w, float).ravel()
        self._transcription = transcription
        self._constants = constants_value
        # what the solve saw, kept so that later changes to the problem do not alter this solution
        self.constants = transcription.constants_of(constants_value)
        self._signals = {ph.index: [replace(g) for g in ph.signals] for ph in problem.phases}
        t0, durations, params, phases = transcription.unpack(self._w)
        self.start_time = t0
        self.durations = durations
        self.parameters = params
        self.phases = [PhaseSolution(self, ph, d) for ph, d in zip(problem.phases, phases)]

    def __repr__(self):
        obj = f"{self._objective:.6g}" if not self._sealed else "sealed"
        return (f"<Solution {self.problem.name}: {self.status}, {self.iterations} iterations, "
                f"{self.wall_time:.3f} s, objective {obj}>")

    def _check_sealed(self):
        if self._sealed:
            raise SolveFailedError(
                f"the solve of '{self.problem.name}' failed (IPOPT status: {self.status}, "
                f"{self.iterations} iterations); its trajectory is not an optimum. Call "
                f"solution.unseal() to inspect it anyway.")

    @property
    def transcription(self):
        """The NLP this solution solved (its variable layout, scales and Lagrangian gradient)."""
        return self._transcription

    @property
    def nlp_vector(self):
        """The scaled NLP variables as solved: store them to start a later solve of the same
        problem exactly here (``solver.solve(problem, guess=vector)``)."""
        return self._w.copy()

    def unseal(self):
        self._sealed = False
        return self

    @property
    def sealed(self):
        return self._sealed

    @property
    def objective(self):
        self._check_sealed()
        return self._objective

    @property
    def end_time(self):
        return self.start_time + sum(self.durations)

    def phase(self, key):
        if isinstance(key, int):
            return self.phases[key]
        for p in self.phases:
            if p.name == key:
                return p
        raise KeyError(f"no phase '{key}'; phases are {[p.name for p in self.phases]}.")

    def parameter(self, name):
        self._check_sealed()
        v = self.parameters[name]
        return float(v[0]) if v.size == 1 else v

    def value(self, expr):
        """Value of a boundary expression (placeholders, parameters, constants) at the solution."""
        self._check_sealed()
        tr = self._transcription
        f_vals = ca.Function("placeholders", [tr.w, tr.constants_mx], tr.placeholder_values)
        vals = f_vals(self._w, self._constants)
        vals = list(vals) if isinstance(vals, (list, tuple)) else [vals]
        syms, nums = list(tr.placeholder_symbols), [np.array(v) for v in vals]
        for ps in self.phases:  # boundary placeholders created after the problem was transcribed
            for sym, name, where in ps.phase.boundary_placeholders:
                if not any(ca.is_equal(sym, s) for s in syms):
                    t, v = ps.nodes(name)
                    syms.append(sym)
                    nums.append(v[:, 0] if where == "initial" else v[:, -1])
        expr = as_sx(expr)
        f = ca.Function("value", syms, [expr], {"allow_free": True})
        if f.has_free():
            raise ValueError(f"value(): the expression uses symbols unknown to this solution: {f.free_sx()}; "
                             "integrals must be declared before solving.")
        out = np.array(f(*nums))
        return out.item() if out.size == 1 else out.ravel()

    def sample(self, expr, phase=0, grid="control"):
        return self.phase(phase).sample(expr, grid)

    def interpolate(self, name, times, phase=0):
        return self.phase(phase).interpolate(name, times)

    def at_times(self, name, times, tol=1e-12):
        """A variable at times [s] anywhere in the solution's span, each from the phase whose nodes
        own it: a time on a phase boundary (within ``tol`` s) takes the next phase's start for a
        state and the ending phase's last node for a collocation control or algebraic (which
        jumps there, e.g. a fibre velocity at a switch).  Shape (size, n) or (n,)."""
        self._check_sealed()
        t = np.atleast_1d(np.asarray(times, float))
        owner = np.full(len(t), -1)
        for i, ps in enumerate(self.phases):
            if name not in ps._values:
                continue
            a, b = ps.start_time, ps.start_time + ps.duration
            if ps._kinds[name] != "state" and isinstance(ps.phase.scheme, Collocation):
                mine = (t > a + tol) & (t <= b + tol)
            else:
                mine = (t >= a - tol) & (t < b - tol)
            owner[(owner < 0) & mine] = i
        # what is left: the solution's first and last instants (and any time outside its span)
        named = [i for i, ps in enumerate(self.phases) if name in ps._values]
        if not named:
            raise KeyError(f"no phase has a variable '{name}'.")
        owner[(owner < 0) & (t <= self.phases[named[0]].start_time + tol)] = named[0]
        owner[owner < 0] = named[-1]
        out = None
        for i in np.unique(owner):
            sel = owner == i
            v = np.atleast_2d(self.phases[i].interpolate(name, t[sel]))
            if out is None:
                out = np.zeros((v.shape[0], len(t)))
            out[:, sel] = v
        return out[0] if out.shape[0] == 1 else out

    def to_dataframe(self, grid="control"):
        """All phases stacked into one DataFrame."""
        self._check_sealed()
        return pd.concat([p.to_dataframe(grid) for p in self.phases], ignore_index=True)

    def summary(self):
        return {"status": self.status, "success": self.success, "iterations": self.iterations,
                "wall_time_s": self.wall_time, "objective": self._objective if self.success else None}
