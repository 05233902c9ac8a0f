"""Direct transcription of an :class:`OptimalControlProblem` into a CasADi NLP.

Each phase's right-hand side, path constraints and integrands are one SX
``casadi.Function`` evaluated on all nodes at once with ``Function.map``; the NLP is
assembled in MX and expanded to SX by the solver.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .compiled import remember
from .problem import Free, OptimalControlProblem, Phase
from .schemes import Collocation, HermiteSimpson, Trapezoidal, _lagrange_matrices


@dataclass
class PhaseLayout:
    state_grid: np.ndarray  # normalised [0, 1] times of state nodes
    control_grid: np.ndarray  # normalised times of control nodes
    interval_of_state: np.ndarray
    interval_of_control: np.ndarray


_NODE_IO = (["t", "x", "u", "z", "p", "c", "s"], ["xdot", "path", "quad"])
# a phase's node Function with common subexpressions removed, by the hash of its serialised form
# before: the phases of one model, and every build of it, share one Function (on/off sprint: cse
# of 16 phases x 2 transcriptions was 0.6 s of a 2 s build), so also one compiled library
_node_functions: dict = {}


def _node_function_of(raw: ca.Function, syms, outs) -> ca.Function:
    # problems often reuse one model term (e.g. muscle forces) in dynamics, constraints and objective
    key = hashlib.sha256(raw.serialize().encode()).hexdigest()
    F = _node_functions.get(key)
    if F is None:
        F = remember(_node_functions, key, ca.Function("rhs", syms, ca.cse(outs), *_NODE_IO))
    return F


def _grid(scheme, N, taus, at_end):
    g = [(k + t) / N for k in range(N) for t in taus]
    if at_end:
        g.append(1.0)
    return np.array(g)


class Transcription:
    """``symbolic="SX"`` builds the NLP as one SX graph (mapped functions are inlined):
    cheap to build at these sizes and fast to evaluate.  ``'MX'`` keeps the mapped calls, which
    builds faster, notably when free times couple every node (the default)."""

    def __init__(self, ocp: OptimalControlProblem, symbolic="MX", node_function=None):
        """``node_function``: applied to each phase's node Function before it is mapped over the
        nodes (e.g. ``ocp.compiled.compiled``; MX only: an SX graph inlines the calls)."""
        if symbolic not in ("SX", "MX"):
            raise ValueError("symbolic must be 'SX' or 'MX'.")
        self.X = ca.SX if symbolic == "SX" else ca.MX
        self._node_function = node_function if symbolic == "MX" else None
        if not ocp.phases:
            raise ValueError("the problem has no phase: add one with ocp.add_phase().")
        if ocp.objective is None:
            raise ValueError("the problem has no objective: call ocp.minimize() or ocp.maximize().")
        for ph in ocp.phases:
            ph.check()
        self.ocp = ocp
        self._w, self._bound_blocks = [], []
        self._g, self._lbg, self._ubg = [], [], []
        self._offset = 0
        self.linear_rows = []  # (first row, linear part) of constraint blocks
        self._rows = 0  # constraints so far (row offsets of the blocks the Hessian assembly needs)
        self.node_terms = []  # per phase: what ocp.hessian needs to assemble the Lagrangian's Hessian
        self.layouts: list[PhaseLayout] = []
        self._build()

    # ------------------------------------------------------------------ variables
    def _new_block(self, name, rows, cols, bounds, scale):
        """A (rows x cols) block of decision variables; ``bounds()`` gives its (lower, upper) in
        physical units, called anew at every solve so that changed bounds need no rebuild."""
        sym = self.X.sym(name, rows, cols)
        self._w.append(ca.vec(sym))
        sc = np.asarray(scale, float).reshape(rows, 1)
        start = self._offset
        self._offset += rows * cols
        self._bound_blocks.append((start, rows, cols, bounds, sc))
        value = ca.mtimes(ca.diag(ca.DM(sc.ravel())), sym) if rows else sym
        return value, (start, rows, cols, sc.ravel())

    def bounds(self):
        """(lbw, ubw) of the scaled decision variables from the problem's current bounds."""
        lbw, ubw = np.empty(self._offset), np.empty(self._offset)
        for start, rows, cols, fn, sc in self._bound_blocks:
            lo, hi = fn()
            for arr, out in ((lo, lbw), (hi, ubw)):
                arr = np.asarray(arr, float)
                arr = np.repeat(arr.reshape(rows, 1), cols, axis=1) if np.ndim(arr) <= 1 else arr
                out[start:start + rows * cols] = (arr / sc).ravel(order="F")
        return lbw, ubw

    def _constrain(self, expr, lower, upper, linear=None):
        """Append constraints; returns the row of the first.  ``linear``: the part of ``expr`` that
        is linear in the variables, for ocp.hessian's Jacobian (``True``: all of it)."""
        expr = ca.vec(expr)
        n = expr.numel()
        row = self._rows
        if linear is not None:
            self.linear_rows.append((row, expr if linear is True else ca.vec(linear)))
        self._rows += n
        self._g.append(expr)
        self._lbg.append(np.broadcast_to(np.asarray(lower, float).ravel(order="F"), (n,)) if np.size(lower) in (1, n)
                         else np.asarray(lower).ravel(order="F"))
        self._ubg.append(np.broadcast_to(np.asarray(upper, float).ravel(order="F"), (n,)) if np.size(upper) in (1, n)
                         else np.asarray(upper).ravel(order="F"))
        return row

    # ------------------------------------------------------------------ build
    def _build(self):
        ocp = self.ocp
        self.blocks = {}
        # start time
        if isinstance(ocp.start_time_spec, Free):
            s = ocp.start_time_spec
            t0, self.blocks["t0"] = self._new_block("t0", 1, 1, lambda s=s: (s.lower, s.upper), 1.0)
        else:
            t0 = self.X(float(ocp.start_time_spec))
        # NLP parameters: the problem's constants, then each phase's signals at its control nodes
        n_const = sum(c.size for c in ocp.constants)
        self._signal_layout = []  # (phase index, offset into p, rows, control times)
        n_p = n_const
        t_fixed = None if isinstance(ocp.start_time_spec, Free) else float(ocp.start_time_spec)
        for ph in ocp.phases:
            sch = ph.scheme
            cg = _grid(sch, ph.intervals, sch.control_tau, sch.control_at_end)
            fixed = t_fixed is not None and not isinstance(ph.duration_spec, Free)
            if ph.signals:
                if not fixed and not all(g.held for g in ph.signals):
                    raise ValueError(f"phase '{ph.name}' has signals {[g.name for g in ph.signals]} but its node "
                                     f"times are not fixed: signals need a fixed start time and fixed durations "
                                     f"of this phase and all before it (use the phase time ph.time in an "
                                     f"expression instead).")
                rows = sum(g.size for g in ph.signals)
                # held constants only (free node times): their values do not depend on the times
                times = t_fixed + ph.duration_spec * cg if fixed else np.zeros(len(cg))
                self._signal_layout.append((ph.index, n_p, rows, times))
                n_p += rows * len(cg)
            t_fixed = t_fixed + ph.duration_spec if fixed else None
        self.constants_mx = self.X.sym("p", n_p)
        self.param_values = []
        P_parts = []
        for p in ocp.parameters:
            val, self.blocks[("param", p.name)] = self._new_block(p.name, p.size, 1, lambda p=p: (p.lower, p.upper),
                                                                  p.scale)
            P_parts.append(val)
        P = ca.vertcat(*P_parts) if P_parts else self.X(0, 1)
        C = self.constants_mx[:n_const]

        placeholder_syms, placeholder_vals = [], []
        for p, val in zip(ocp.parameters, P_parts):
            placeholder_syms.append(p.symbol)
            placeholder_vals.append(val)
        offset = 0
        for c in ocp.constants:
            placeholder_syms.append(c.symbol)
            placeholder_vals.append(C[offset:offset + c.size])
            offset += c.size

        t_start = t0
        times_free = isinstance(ocp.start_time_spec, Free) and ocp.lift_phase_times
        self.phase_values = []
        for ph in ocp.phases:
            if times_free and ph.index > 0:
                # a lifted start time per phase: each node's time then depends on two variables
                # (this start, this duration) instead of t0 and every duration before it, which
                # keeps the Hessian sparse (on/off sprint, 16 phases: Hessian 2.3x cheaper per
                # evaluation); ocp.lift_phase_times = False keeps the chained sums
                lifted, self.blocks[("t_start", ph.index)] = self._new_block(
                    f"t_start_{ph.name}", 1, 1, lambda: (-np.inf, np.inf), 1.0)
                self._constrain(lifted - t_start, 0.0, 0.0, linear=True)
                t_start = lifted
            vals = self._build_phase(ph, t_start, P, C)
            self.phase_values.append(vals)
            placeholder_syms += [ph.start_time, ph.duration]
            placeholder_vals += [t_start, vals["T"]]
            for sym, integrand_val in vals["integrals"]:
                vals["node_terms"]["integral_placeholders"].append(len(placeholder_syms))
                placeholder_syms.append(sym)
                placeholder_vals.append(integrand_val)
            for sym, name, where in ph.boundary_placeholders:
                X = vals["X"][name]
                placeholder_syms.append(sym)
                placeholder_vals.append(X[:, 0] if where == "initial" else X[:, -1])
            t_start = t_start + vals["T"]
            times_free = ocp.lift_phase_times and (times_free or isinstance(ph.duration_spec, Free))

        # phase links and periodicity
        for prev, ph in zip(ocp.phases[:-1], ocp.phases[1:]):
            if not ph.link:
                continue
            a, b = self.phase_values[prev.index]["X"], self.phase_values[ph.index]["X"]
            for v in ph.of_kind("state"):
                if v.name in a:
                    self._constrain((b[v.name][:, 0] - a[v.name][:, -1]) / v.scale, 0.0, 0.0, linear=True)
        if ocp.periodic_states:
            first, last = self.phase_values[0]["X"], self.phase_values[-1]["X"]
            for name, off in ocp.periodic_states.items():
                if name not in first or name not in last:
                    raise ValueError(f"periodic state '{name}' must exist in the first and last phase.")
                sc = ocp.phases[0].variable(name).scale
                self._constrain((last[name][:, -1] - first[name][:, 0] - off) / sc, 0.0, 0.0, linear=True)

        # boundary constraints and objective on placeholders
        outs = [ocp.objective[0]] + [c[0] for c in ocp.boundary_constraints]
        fb = ca.Function("boundary", placeholder_syms, outs, {"allow_free": False}) if placeholder_syms else \
            ca.Function("boundary", [], outs)
        res = fb(*placeholder_vals)
        if not isinstance(res, (list, tuple)):
            res = [res]
        self.objective_expr = res[0]
        self.boundary_rows = self._rows
        for (expr, lo, hi, sc), val in zip(ocp.boundary_constraints, res[1:]):
            self._constrain(val / sc, lo / sc, hi / sc)
        self.boundary_function = fb
        self.placeholder_symbols = placeholder_syms
        self.placeholder_values = placeholder_vals

        self.w = ca.vertcat(*self._w)
        self.g = ca.vertcat(*self._g) if self._g else self.X(0, 1)
        self.lbg = np.concatenate(self._lbg) if self._lbg else np.zeros(0)
        self.ubg = np.concatenate(self._ubg) if self._ubg else np.zeros(0)
        self.f = ca.densify(self.objective_expr / ocp.objective[1])
        self.nlp = {"x": self.w, "f": self.f, "g": self.g, "p": self.constants_mx}

    def _build_phase(self, ph: Phase, t_start, P, C):
        sch, N = ph.scheme, ph.intervals
        sg = _grid(sch, N, sch.state_tau, True)
        cg = _grid(sch, N, sch.control_tau, sch.control_at_end)
        n_s, n_c = len(sg), len(cg)
        if isinstance(ph.duration_spec, Free):
            d = ph.duration_spec
            # (the bounds as they are at each solve: Phase.bound_duration)
            T, self.blocks[("T", ph.index)] = self._new_block(
                f"T_{ph.name}", 1, 1, lambda ph=ph: (ph.duration_spec.lower, ph.duration_spec.upper),
                d.variable_scale)
        else:
            T = self.X(ph.duration_spec)
        X, U, Z = {}, {}, {}
        for v in ph.variables:
            if v.kind == "state":
                def state_bounds(v=v):
                    lo = np.repeat(v.lower[:, None], n_s, axis=1)
                    hi = np.repeat(v.upper[:, None], n_s, axis=1)
                    if v.initial is not None:
                        lo[:, 0], hi[:, 0] = v.initial
                    if v.final is not None:
                        lo[:, -1], hi[:, -1] = v.final
                    return lo, hi
                X[v.name], self.blocks[(ph.index, v.name)] = self._new_block(f"{v.name}_{ph.name}", v.size, n_s,
                                                                            state_bounds, v.scale)
            elif v.piecewise_constant:
                block, self.blocks[(ph.index, v.name)] = self._new_block(
                    f"{v.name}_{ph.name}", v.size, N, lambda v=v: (v.lower, v.upper), v.scale)
                U[v.name] = block[:, [int(k) for k in self._control_intervals(sch, N, cg)]]
            elif v.kind in ("control", "algebraic"):
                target = U if v.kind == "control" else Z
                target[v.name], self.blocks[(ph.index, v.name)] = self._new_block(
                    f"{v.name}_{ph.name}", v.size, n_c, lambda v=v: (v.lower, v.upper), v.scale)
        states, controls, algs = ph.of_kind("state"), ph.of_kind("control"), ph.of_kind("algebraic")
        Xm = ca.vertcat(*[X[v.name] for v in states]) if states else self.X(0, n_s)
        Um = ca.vertcat(*[U[v.name] for v in controls]) if controls else self.X(0, n_c)
        Zm = ca.vertcat(*[Z[v.name] for v in algs]) if algs else self.X(0, n_c)
        xscale = np.concatenate([v.scale for v in states]) if states else np.zeros(0)

        path = ca.vertcat(*[p[0] for p in ph.path_constraints]) if ph.path_constraints else ca.SX(0, 1)
        quad = ca.vertcat(*[q[1] for q in ph.integrals]) if ph.integrals else ca.SX(0, 1)
        syms = [ph.time, ph.symbols("state"), ph.symbols("control"), ph.symbols("algebraic"),
                self._sx_params(), self._sx_constants(), ph.signal_symbols()]
        outs = [ph.state_rates(), path, quad]
        raw = ca.Function("rhs", syms, outs, *_NODE_IO)
        self._check_free(raw, ph)
        F = _node_function_of(raw, syms, outs)
        # state values at the control nodes (where the dynamics are evaluated)
        if isinstance(sch, Collocation):
            d = sch.degree
            stride = d if sch.points == "radau" else d + 1
            Xc = Xm[:, [k * stride + j for k in range(N) for j in range(1, d + 1)]]
        else:
            Xc = Xm
        # repmat, not scalar + row: CasADi 3.8.2's MX jacobian of such a sum can drop the scalar's
        # derivative at every node but the first when the scalar is a sum of several variables (a
        # late phase's start time chained over earlier durations; found in ocp.hessian's linear maps,
        # tests/test_node_assembly.py checks against forward derivatives)
        tc = ca.repmat(t_start, 1, n_c) + T * ca.DM(cg).T
        Fm = (self._node_function(F) if self._node_function else F).map(n_c)
        S = self.X(0, n_c)
        for index, off, rows, _ in self._signal_layout:
            if index == ph.index:
                S = ca.reshape(self.constants_mx[off:off + rows * n_c], rows, n_c)
        xdot, pathv, quadv = Fm(tc, Xc, Um, Zm, ca.repmat(P, 1, n_c), ca.repmat(C, 1, n_c), S)
        h = T / N
        iscale = ca.DM(1.0 / xscale) if len(xscale) else ca.DM(0, 1)

        def scaled(expr):
            return ca.mtimes(ca.diag(iscale), expr) if len(xscale) else expr

        nx = Xm.shape[0]
        # the nonlinear terms node by node, for ocp.hessian: each control node's inputs of F (linear in
        # the NLP variables and parameters) and the rows whose multipliers weigh its outputs
        terms = {"F": F, "n_c": n_c, "N": N, "cg": cg, "t_start": t_start, "T": T, "x": Xc, "u": Um, "z": Zm,
                 "P": P, "c": C, "s": S, "xscale": xscale, "collocation": isinstance(sch, Collocation),
                 "dynamics_rows": [], "path_rows": [], "quad_weights": None, "integral_placeholders": []}
        self.node_terms.append(terms)
        if nx:
            if isinstance(sch, Collocation):
                Cm, D, _ = sch.matrices()
                for j in range(1, d + 1):
                    acc = 0
                    for r in range(d + 1):
                        acc = acc + Cm[r, j] * Xm[:, [k * stride + r for k in range(N)]]
                    fj = xdot[:, [k * d + (j - 1) for k in range(N)]]
                    # row of (state i, interval k) = row + i + nx k; it weighs node k d + j - 1
                    terms["dynamics_rows"].append(self._constrain(scaled(acc - h * fj), 0.0, 0.0, linear=scaled(acc)))
                if sch.points == "legendre":
                    acc = 0
                    for r in range(d + 1):
                        acc = acc + D[r] * Xm[:, [k * stride + r for k in range(N)]]
                    self._constrain(scaled(Xm[:, [(k + 1) * stride for k in range(N)]] - acc), 0.0, 0.0, linear=True)
            elif isinstance(sch, Trapezoidal):
                i0, i1 = list(range(N)), list(range(1, N + 1))
                self._constrain(scaled(Xm[:, i1] - Xm[:, i0] - h / 2 * (xdot[:, i1] + xdot[:, i0])), 0.0, 0.0)
            elif isinstance(sch, HermiteSimpson):
                ia, im, ib = list(range(0, 2 * N, 2)), list(range(1, 2 * N, 2)), list(range(2, 2 * N + 1, 2))
                a, mid, b = Xm[:, ia], Xm[:, im], Xm[:, ib]
                fa, fm, fb = xdot[:, ia], xdot[:, im], xdot[:, ib]
                self._constrain(scaled(mid - (a + b) / 2 - h / 8 * (fa - fb)), 0.0, 0.0)
                self._constrain(scaled(b - a - h / 6 * (fa + 4 * fm + fb)), 0.0, 0.0)
        # path constraints at control nodes
        row = 0
        for expr, lo, hi, sc in ph.path_constraints:
            n = expr.numel()
            val = pathv[row:row + n, :]
            isc = ca.DM(1.0 / sc)
            first = self._constrain(ca.mtimes(ca.diag(isc), val), np.repeat((lo / sc)[:, None], n_c, 1),
                                    np.repeat((hi / sc)[:, None], n_c, 1))
            terms["path_rows"].append((first, n, np.asarray(sc, float).ravel()))
            row += n
        # quadratures
        integrals = []
        if ph.integrals:
            if isinstance(sch, Collocation):
                wq = _lagrange_matrices(sch.tau)[2]
                weights = np.tile(wq, N) * (1.0 / N)
            elif isinstance(sch, Trapezoidal):
                weights = np.full(n_c, 1.0 / N)
                weights[0] = weights[-1] = 0.5 / N
            else:
                weights = np.zeros(n_c)
                weights[0:-1:2] += 1.0 / (6 * N)
                weights[2::2] += 1.0 / (6 * N)
                weights[1::2] += 4.0 / (6 * N)
            terms["quad_weights"] = weights
            q = T * ca.mtimes(quadv, ca.DM(weights))
            for i, (sym, _) in enumerate(ph.integrals):
                integrals.append((sym, q[i]))
        interval_s = np.minimum((sg * N).astype(int), N - 1)
        interval_c = self._control_intervals(sch, N, cg)
        self.layouts.append(PhaseLayout(sg, cg, interval_s, interval_c))
        return {"T": T, "X": X, "U": U, "Z": Z, "integrals": integrals, "F": F, "tc": tc, "node_terms": terms}

    @staticmethod
    def _control_intervals(sch, N, cg):
        if isinstance(sch, Collocation):
            return np.minimum((cg * N - 1e-12).astype(int), N - 1)
        return np.minimum((cg * N).astype(int), N - 1)

    def _sx_params(self):
        ps = self.ocp.parameters
        return ca.vertcat(*[p.symbol for p in ps]) if ps else ca.SX(0, 1)

    def _sx_constants(self):
        cs = self.ocp.constants
        return ca.vertcat(*[c.symbol for c in cs]) if cs else ca.SX(0, 1)

    def _check_free(self, F, ph):
        if F.has_free():
            names = [str(s) for s in F.free_sx()]
            raise ValueError(f"phase '{ph.name}': expressions use symbols that are not variables of this "
                             f"phase or the problem: {names}. Boundary placeholders (initial/final/integral/"
                             f"duration) belong in ocp.constraint or the objective, not in dynamics or path "
                             f"constraints.")

    # ------------------------------------------------------------------ guesses and unpacking
    def constant_values(self):
        """The NLP parameter vector: constants, then every phase's signals at its control nodes."""
        vals = [np.asarray(c.guess, float) for c in self.ocp.constants]
        for index, _, _, tc in self._signal_layout:
            vals.append(np.vstack([g.values(tc) for g in self.ocp.phases[index].signals]).ravel(order="F"))
        return np.concatenate(vals) if vals else np.zeros(0)

    def constants_of(self, p):
        """{name: value} of the problem's constants within an NLP parameter vector."""
        out, off = {}, 0
        for c in self.ocp.constants:
            out[c.name] = np.asarray(p[off:off + c.size], float)
            off += c.size
        return out

    def phase_times(self, i, t0, durations):
        start = t0 + sum(durations[:i])
        lay = self.layouts[i]
        return start + durations[i] * lay.state_grid, start + durations[i] * lay.control_grid

    def initial_guess(self, previous=None):
        """The scaled NLP start: from the problem's guesses, a previous Solution (resampled), or a
        stored NLP vector of this transcription (an array of its length)."""
        ocp = self.ocp
        if isinstance(previous, np.ndarray):
            if previous.shape != (self._offset,):
                raise ValueError(f"a stored NLP vector must have {self._offset} values, got {previous.shape}.")
            lbw, ubw = self.bounds()
            return np.clip(previous, lbw, ubw)
        w0 = np.zeros(self._offset)

        def put(key, values):
            start, rows, cols, sc = self.blocks[key]
            if np.size(values) == 1:  # one value for every component and node
                arr = np.full((rows, cols), float(np.ravel(values)[0]))
            elif np.size(values) == rows * cols:
                arr = np.asarray(values, float).reshape(rows, cols)
            else:
                arr = np.repeat(np.asarray(values, float).reshape(rows, 1), cols, axis=1)
            w0[start:start + rows * cols] = (arr / sc[:, None]).ravel(order="F")

        # times
        if isinstance(ocp.start_time_spec, Free):
            t0 = previous.start_time if previous is not None else ocp.start_time_spec.initial_guess
            put("t0", [t0])
        else:
            t0 = float(ocp.start_time_spec)
        durations = []
        for ph in ocp.phases:
            if isinstance(ph.duration_spec, Free):
                T = previous.phases[ph.index].duration if previous is not None and ph.index < len(previous.phases) \
                    else ph.duration_spec.initial_guess
                put(("T", ph.index), [T])
            else:
                T = ph.duration_spec
            durations.append(T)
        for ph in ocp.phases:
            if ("t_start", ph.index) in self.blocks:
                put(("t_start", ph.index), [t0 + sum(durations[:ph.index])])
        for p in ocp.parameters:
            val = previous.parameter(p.name) if previous is not None and p.name in previous.parameters else p.guess
            put(("param", p.name), self._default_guess(p) if val is None else val)
        for ph in ocp.phases:
            ts, tcn = self.phase_times(ph.index, t0, durations)
            prev_phase = previous.phases[ph.index] if previous is not None and ph.index < len(previous.phases) else None
            for v in ph.variables:
                grid = ts if v.kind == "state" else tcn
                if v.piecewise_constant:
                    N = ph.intervals
                    grid = ts[0] + (ts[-1] - ts[0]) * (np.arange(N) + 0.5) / N
                if prev_phase is not None and v.name in prev_phase.names:
                    # resample the previous solution on this grid (relative phase time)
                    rel = (grid - ts[0]) / max(ts[-1] - ts[0], 1e-300)
                    pt = prev_phase.start_time + rel * prev_phase.duration
                    vals = prev_phase.interpolate(v.name, pt)
                    vals = np.atleast_2d(vals) if v.size > 1 else np.atleast_2d(vals)
                    vals = vals.reshape(v.size, -1) if vals.shape[0] != v.size else vals
                elif callable(v.guess):
                    vals = np.array([np.asarray(v.guess(t), float).ravel() for t in grid]).T.reshape(v.size, -1)
                elif v.guess is not None:
                    vals = np.asarray(v.guess, float)
                else:
                    vals = self._default_guess(v)
                put((ph.index, v.name), vals)
        lbw, ubw = self.bounds()
        return np.clip(w0, lbw, ubw)

    @staticmethod
    def _default_guess(v):
        lo, hi = v.lower, v.upper
        finite = np.isfinite(lo) & np.isfinite(hi)
        g = np.where(finite, 0.5 * (np.where(finite, lo, 0) + np.where(finite, hi, 0)), 0.0)
        return np.clip(g, lo, hi)

    def unpack(self, w):
        w = np.asarray(w, float).ravel()
        ocp = self.ocp

        def get(key):
            start, rows, cols, sc = self.blocks[key]
            return w[start:start + rows * cols].reshape(rows, cols, order="F") * sc[:, None]

        t0 = float(get("t0")[0, 0]) if "t0" in self.blocks else float(ocp.start_time_spec)
        durations = [float(get(("T", ph.index))[0, 0]) if ("T", ph.index) in self.blocks else ph.duration_spec
                     for ph in ocp.phases]
        params = {p.name: get(("param", p.name))[:, 0] for p in ocp.parameters}
        phases = []
        for ph in ocp.phases:
            ts, tcn = self.phase_times(ph.index, t0, durations)
            values = {}
            for v in ph.variables:
                val = get((ph.index, v.name))
                if v.piecewise_constant:  # expand to the control nodes
                    val = val[:, self.layouts[ph.index].interval_of_control]
                values[v.name] = val
            phases.append(dict(state_time=ts, control_time=tcn, values=values, duration=durations[ph.index],
                               start_time=t0 + sum(durations[:ph.index])))
        return t0, durations, params, phases

    # ------------------------------------------------------------------ sensitivities
    def variable_scales(self):
        """Scale of each NLP variable: physical value = scale * NLP value."""
        s = np.empty(self._offset)
        for start, rows, cols, _, sc in self._bound_blocks:
            s[start:start + rows * cols] = np.repeat(sc.reshape(rows, 1), cols, axis=1).ravel(order="F")
        return s

    def same_layout(self, other: "Transcription"):
        """Whether ``other`` has this NLP's variables and constraints in the same places (so that a
        vector or multipliers of one mean the same in the other, up to the variables' scales)."""
        keys = [(k, v[:3]) for k, v in self.blocks.items()]
        return (self._offset == other._offset and self.lbg.size == other.lbg.size
                and keys == [(k, v[:3]) for k, v in other.blocks.items()])

    def lagrangian_gradient(self, x_physical, lam_g, constants=None):
        """d(f + lam_g' g)/dx at the variables ``x_physical`` (physical units, e.g. another NLP's
        optimum of the same layout times its scales), per physical unit of each variable.  At an
        optimum of this NLP it is minus the bound multipliers (zero on free variables); for a
        neighbouring NLP it is the first-order change of the objective as a variable moves along
        the constraints (the multipliers priced as at the optimum)."""
        if getattr(self, "_lagrangian_gradient", None) is None:
            lam = self.X.sym("lam_g", self.g.shape[0])
            self._lagrangian_gradient = ca.Function("lagrangian_gradient", [self.w, self.constants_mx, lam],
                                                    [ca.gradient(self.f + ca.dot(lam, self.g), self.w)])
        sc = self.variable_scales()
        p = self.constant_values() if constants is None else constants
        g = self._lagrangian_gradient(np.asarray(x_physical, float) / sc, p, np.asarray(lam_g, float))
        return np.array(g).ravel() / sc

    def constraint_violation(self, w, constants=None):
        """Largest violation of the (scaled) constraints at the NLP vector ``w`` (scaled, as from
        :meth:`initial_guess`): IPOPT's primal infeasibility at that point, before any bound push.
        How consistent a guess is, without solving."""
        if getattr(self, "_constraints", None) is None:
            self._constraints = ca.Function("constraints", [self.w, self.constants_mx], [self.g])
        p = self.constant_values() if constants is None else constants
        g = np.array(self._constraints(np.asarray(w, float), p)).ravel()
        if not g.size:
            return 0.0
        return float(np.max(np.maximum(self.lbg - g, 0.0) + np.maximum(g - self.ubg, 0.0)))

    def duration_index(self, phase_index):
        """Position of a free phase duration in the NLP vector."""
        key = ("T", phase_index)
        if key not in self.blocks:
            raise ValueError(f"phase {phase_index} has a fixed duration: it is not an NLP variable.")
        return self.blocks[key][0]
