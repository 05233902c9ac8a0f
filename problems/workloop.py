"""The work-loop problem: a muscle driven along a prescribed periodic length, stimulation chosen
for maximal net work per cycle (Martin & Nichols 2018).

Two formulations, both implicit direct collocation of the smooth Thelen model:
- ``free``: excitation u(t) in [0, 1] at every node (an upper bound for on/off timing);
- ``on_off``: one stimulation interval per cycle; the 'on' (u = 1) and 'off' (u = 0) intervals
  are two phases whose durations and start time (the onset) are decision variables.

States: activation a and normalised fibre length l_M/l_opt; algebraic: normalised fibre
velocity; path constraint: force equilibrium.  Net work W = integral of F_T (-v_MT) dt [J]
(positive when the muscle-tendon unit shortens while pulling).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from muscles import _math as mm
from muscles.thelen2003 import ThelenMuscles
from ocp import Free, IpoptSolver, OptimalControlProblem
from .kinematics import FourierLength


@dataclass(frozen=True)
class WorkLoopSettings:
    """Settings of a work-loop solve, with the defaults of Martin & Nichols where they apply."""

    tau_act: float = 0.010  # activation time constant [s]
    tau_deact: float = 0.040  # deactivation time constant [s]
    intervals: int = 60  # mesh intervals per cycle (split over the phases for on/off)
    seed_intervals: int = 30  # mesh of the first, uniform free-excitation solve that seeds on/off
    scheme: str = "radau3"
    tol: float = 1e-8  # IPOPT tolerance
    max_iter: int = 1000
    activation_floor_width: float = 1e-3  # smooth max(a, a_min) width for the force

    def __post_init__(self):
        if not (self.tau_act > 0 and self.tau_deact > 0):
            raise ValueError("tau_act and tau_deact must be > 0 s.")
        if self.intervals < 4:
            raise ValueError("intervals must be >= 4.")


class WorkLoop:
    """One Thelen muscle on a prescribed length trajectory: builds and solves both formulations."""

    def __init__(self, muscle: ThelenMuscles, kinematics: FourierLength, settings: WorkLoopSettings | None = None):
        if muscle.n != 1:
            raise ValueError(f"WorkLoop takes one muscle, got {muscle.n}: use muscle['name'].")
        self.settings = settings or WorkLoopSettings()
        s = self.settings
        self.muscle = muscle.with_values(activation_time_constant=np.array([s.tau_act]),
                                         deactivation_time_constant=np.array([s.tau_deact]))
        self.kin = kinematics
        self.period = kinematics.period
        self.solver = IpoptSolver(tol=s.tol, max_iter=s.max_iter)
        # for solves started from a consistent, good guess: a small, capped barrier parameter and no
        # push away from the bounds keep IPOPT near it (with the defaults the adaptive update raised
        # mu to ~5e3 in the first iterations and wandered to poor local optima for 3 of 6 muscles;
        # with mu_init 1e-4 and bound_push 1e-6 FH still collapsed its on-phase at 120 intervals)
        seeded = {"mu_init": 1e-6, "mu_max": 1e-2, "bound_push": 1e-9, "bound_frac": 1e-9}
        self.seeded_solver = IpoptSolver(tol=s.tol, max_iter=s.max_iter, options=seeded)
        # the fixed-time seed problem evaluates much faster as one SX graph (see IpoptSolver)
        self.seed_solver = IpoptSolver(tol=s.tol, max_iter=s.max_iter, symbolic="SX", options=seeded)
        # the bound starts at the on/off optimum, whose excitation sits on its bounds: keep it there
        # (monotone, tiny mu: the adaptive update drifted below the seed for RF and Sar at 120 intervals)
        self.warm_solver = IpoptSolver(tol=1e-3 * s.tol, max_iter=s.max_iter, mu_strategy="monotone",
                                       options={"mu_init": 1e-9, "bound_push": 1e-12, "bound_frac": 1e-12})
        self.work_scale = float(self.muscle.max_isometric_force[0]) * float(
            np.ptp(kinematics.length(np.linspace(0, kinematics.period, 200))))

    # ------------------------------------------------------------------ model pieces
    def _effective_activation(self, a):
        amin = self.muscle.minimum_activation
        return amin + mm.softplus(a - amin, self.settings.activation_floor_width)

    def _declare_muscle(self, ph, excitation, guess=None, muscle=None, mt_length=None, mt_velocity=None):
        """States, algebraic, dynamics and equilibrium of the muscle on phase ``ph``.  ``muscle`` may be
        a symbolic twin (:meth:`ThelenMuscles.with_symbolic_parameters`) and ``mt_length``/``mt_velocity``
        phase signals; by default the numeric muscle and l_MT(t) of this work loop."""
        mu = muscle if muscle is not None else self.muscle
        guess = guess or {}
        a = ph.state("activation", 0.0, 1.0, guess=guess.get("activation", 0.2))
        lm = ph.state("norm_fiber_length", self._min_norm_fiber_length(), 2.0,
                      guess=guess.get("norm_fiber_length", 1.0))
        v = ph.algebraic("norm_fiber_velocity", -20.0, 20.0, guess=guess.get("norm_fiber_velocity", 0.0))
        act = mu.activation_dynamics
        ph.dynamics({a: act.derivative(excitation, a, smooth=True),
                     lm: v * _number(mu.max_contraction_velocity[0])})
        lmt = self.kin.length(ph.time) if mt_length is None else mt_length
        vmt = self.kin.velocity(ph.time) if mt_velocity is None else mt_velocity
        a_eff = self._effective_activation(a)
        ph.path_constraint(mu.equilibrium_residual(a_eff, lm, v, lmt, smooth=True)[0])
        force = mu.norm_tendon_force(lm, lmt)[0] * _number(mu.max_isometric_force[0])
        power = -force * vmt
        return a, lm, v, force, power

    def _min_norm_fiber_length(self):
        # keep the fibre longer than its width h = l_opt sin(phi_0): cos(phi) is undefined below
        return max(0.2, 1.05 * float(np.sin(self.muscle.pennation_angle_at_optimal[0])))

    # ------------------------------------------------------------------ formulations
    def build_free(self, guess=None, aligned_to=None, intervals=None):
        """Free excitation u(t) in [0, 1] (piecewise constant per mesh interval), periodic, maximal work.

        ``aligned_to=(onset, duration, n_on, n_off)`` puts the on/off solution's mesh on two fixed
        segments that start at the onset and switch at onset + duration, so that the on/off optimum
        is a feasible point of this problem: seeded with it, the optimum is an upper bound of it.
        """
        P = self.period
        if aligned_to is None:
            ocp = OptimalControlProblem(f"workloop_free_{self.muscle.names[0]}")
            segments = [("cycle", P, intervals or self.settings.intervals, (guess or {}).get("excitation", 0.5))]
        else:
            onset, d_on, n_on, n_off = aligned_to
            ocp = OptimalControlProblem(f"workloop_free_aligned_{self.muscle.names[0]}", start_time=onset)
            segments = [("on", d_on, n_on, 1.0), ("off", P - d_on, n_off, 0.0)]
        work = 0
        phases = []
        for name, duration, n, u_guess in segments:
            ph = ocp.add_phase(duration, n, self.settings.scheme, name=name)
            u = ph.control("excitation", 0.0, 1.0, guess=u_guess, piecewise_constant=True)
            *_, power = self._declare_muscle(ph, u, guess)
            work = work + ph.integral(power)
            phases.append(ph)
        ocp.periodic()
        ocp.maximize(work, scale=self.work_scale)
        return ocp

    def _split_intervals(self, d_on, intervals=None):
        n = intervals or self.settings.intervals
        n_on = max(4, int(round(n * d_on / self.period)))
        return n_on, max(4, n - n_on)

    def build_on_off(self, onset_guess, duration_guess, guess=None, intervals=None):
        """One onset and one offset per cycle: 'on' and 'off' phases with free durations."""
        P = self.period
        ocp = OptimalControlProblem(f"workloop_onoff_{self.muscle.names[0]}",
                                    start_time=Free(onset_guess - 0.5 * P, onset_guess + 0.5 * P, onset_guess))
        n_on, n_off = self._split_intervals(duration_guess, intervals)
        on = ocp.add_phase(Free(0.01 * P, 0.99 * P, duration_guess), n_on, self.settings.scheme, name="on")
        *_, p_on = self._declare_muscle(on, 1.0, guess)
        off = ocp.add_phase(Free(0.01 * P, 0.99 * P, P - duration_guess), n_off, self.settings.scheme, name="off")
        *_, p_off = self._declare_muscle(off, 0.0, guess)
        ocp.constraint((on.duration + off.duration - P) / P)
        ocp.periodic()
        work = on.integral(p_on) + off.integral(p_off)
        ocp.maximize(work, scale=self.work_scale)
        return ocp

    # ------------------------------------------------------------------ initial guess
    def simulate_pattern(self, onset, duration, cycles=4):
        """Periodic steady state of the exact model for stimulation on in [onset, onset + duration):
        functions of time for each variable, a guess that already satisfies the dynamics.

        Integrated with CasADi's CVODES (compiled, fast); the independent check of optima uses
        scipy instead (:meth:`resimulated_work`)."""
        P = self.period
        mu = self.muscle
        step = self._cvodes_segment()
        x = np.array([0.05, float(mu.optimal_fiber_length[0])])
        t_out, a_out, lm_out = [], [], []
        for c in range(cycles):
            for lo, hi, u in ((0.0, duration, 1.0), (duration, P, 0.0)):
                ta = onset + c * P + lo
                res = step(x0=x, p=ca.vertcat(u, ta, hi - lo))
                xs = np.array(res["xf"])
                if c == cycles - 1:
                    if not t_out:
                        t_out.append([ta])
                        a_out.append([x[0]])
                        lm_out.append([x[1]])
                    t_out.append(ta + (hi - lo) * self._segment_grid[1:])
                    a_out.append(xs[0])
                    lm_out.append(xs[1])
                x = xs[:, -1]
        t_last = np.concatenate(t_out) - onset - (cycles - 1) * P
        a_last, lm_last = np.concatenate(a_out), np.concatenate(lm_out)
        keep = np.concatenate([[True], np.diff(t_last) > 1e-12])
        t_last, a_last, lm_last = t_last[keep], a_last[keep], lm_last[keep]
        v_last = mu.compute(np.maximum(a_last, mu.minimum_activation), lm_last,
                            self.kin.length(t_last + onset))["norm_fiber_velocity"]
        lm0 = float(mu.optimal_fiber_length[0])

        def interp(values):
            return lambda t: np.interp(np.mod(np.asarray(t) - onset, P), t_last, values)

        return {"activation": interp(np.maximum(a_last, 0.0)), "norm_fiber_length": interp(lm_last / lm0),
                "norm_fiber_velocity": interp(np.clip(v_last, -20, 20)),
                "excitation": lambda t: 1.0 * (np.mod(np.asarray(t) - onset, P) < duration)}

    _segment_grid = np.linspace(0.0, 1.0, 401)

    def _cvodes_segment(self):
        """CVODES over one constant-excitation segment [t_a, t_a + H] in local time s in [0, 1]."""
        if getattr(self, "_cvodes", None) is None:
            mu, kin = self.muscle, self.kin
            x = ca.SX.sym("x", 2)
            p = ca.SX.sym("p", 3)  # excitation, segment start [s], segment length [s]
            s = ca.SX.sym("s")
            t = p[1] + s * p[2]
            a_c = ca.fmax(ca.fmin(x[0], 1.0), mu.minimum_activation)
            v = mu.compute(a_c, x[1], kin.length(t))["fiber_velocity"]
            ode = p[2] * ca.vertcat(mu.activation_dynamics.derivative(p[0], x[0]), v)
            self._cvodes = ca.integrator("segment", "cvodes", {"x": x, "p": p, "t": s, "ode": ode},
                                         0.0, self._segment_grid[1:], {"abstol": 1e-10, "reltol": 1e-8})
        return self._cvodes

    def _exact_rhs(self):
        mu = self.muscle
        kin = self.kin
        a_s, lm_s, u_s, t_s = ca.SX.sym("a"), ca.SX.sym("lm"), ca.SX.sym("u"), ca.SX.sym("t")
        a_c = ca.fmax(ca.fmin(a_s, 1.0), mu.minimum_activation)
        out = mu.compute(a_c, lm_s, kin.length(t_s))
        dadt = mu.activation_dynamics.derivative(u_s, a_s)
        f = ca.Function("rhs", [t_s, ca.vertcat(a_s, lm_s), u_s], [ca.vertcat(dadt, out["fiber_velocity"])])
        jac = ca.Function("rhs_jacobian", [t_s, ca.vertcat(a_s, lm_s), u_s],
                          [ca.jacobian(ca.vertcat(dadt, out["fiber_velocity"]), ca.vertcat(a_s, lm_s))])
        force = ca.Function("force", [t_s, lm_s], [mu.tendon_force(lm_s, kin.length(t_s))])
        return f, jac, force

    def _integrate(self, excitation, t_span, x0, t_eval=None, rtol=1e-8, atol=1e-10):
        if not hasattr(self, "_rhs"):
            self._rhs = self._exact_rhs()
        f, jac, _ = self._rhs
        return solve_ivp(lambda t, x: np.array(f(t, x, excitation(t))).ravel(), t_span, x0, method="Radau",
                         jac=lambda t, x: np.array(jac(t, x, excitation(t))), rtol=rtol, atol=atol,
                         t_eval=t_eval)

    # ------------------------------------------------------------------ solve
    def solve_free(self, intervals=None):
        """Free excitation on a uniform mesh, seeded by the steady state of 'on while shortening'.

        The problem is fixed-time, so one compiled NLP per process serves every muscle (and every
        call): the muscle's numbers and its l_MT(t), v_MT(t) enter as NLP parameters, and only the
        first muscle pays the build (~0.15 s, some 40 % of a muscle's whole time otherwise)."""
        t_short, t_end = self.kin.shortening_window()
        guess = self.simulate_pattern(t_short, np.mod(t_end - t_short, self.period))
        ocp = self._seed_problem(intervals or self.settings.intervals)
        mu = self.muscle
        ocp.set_constant("muscle_parameters", mu.parameter_vector())
        ocp.set_constant("work_scale", self.work_scale)
        ph = ocp.phases[0]
        ph.set_signal("mt_length", self.kin.length)
        ph.set_signal("mt_velocity", self.kin.velocity)
        ph.set_bounds("norm_fiber_length", lower=self._min_norm_fiber_length())
        for name in ("activation", "norm_fiber_length", "norm_fiber_velocity", "excitation"):
            ph.set_guess(name, guess[name])
        return self._solve("free", ocp, solver=self.seed_solver, objective_unit=self.work_scale)

    def _seed_problem(self, intervals):
        s, mu = self.settings, self.muscle
        key = (self.period, intervals, s.scheme, s.tau_act, s.tau_deact, s.activation_floor_width,
               mu.minimum_activation, mu.fv_linear_extrap_threshold, mu.smoothing, type(mu))
        ocp = _SEED_PROBLEMS.get(key)
        if ocp is None:
            ocp = OptimalControlProblem("workloop_free_seed")
            symbolic = mu.with_symbolic_parameters(ocp.constant("muscle_parameters", mu.parameter_vector()))
            work_scale = ocp.constant("work_scale", self.work_scale)
            ph = ocp.add_phase(self.period, intervals, s.scheme, name="cycle")
            u = ph.control("excitation", 0.0, 1.0, guess=0.5, piecewise_constant=True)
            *_, power = self._declare_muscle(ph, u, muscle=symbolic, mt_length=ph.signal("mt_length", self.kin.length),
                                             mt_velocity=ph.signal("mt_velocity", self.kin.velocity))
            ocp.periodic()
            ocp.maximize(ph.integral(power) / work_scale)
            _SEED_PROBLEMS[key] = ocp
        return ocp

    def solve_on_off(self, free=None, intervals=None, previous=None):
        """On/off timing seeded by a free-excitation optimum (its best single on-interval), or by a
        previous on/off solution (``previous``: e.g. on a coarser mesh) resampled onto this mesh."""
        P = self.period
        if previous is not None:
            sol = previous.solution
            ocp = self.build_on_off(sol.start_time, sol.durations[0], intervals=intervals)
            return self._solve("on_off", ocp, guess=sol, solver=self.seeded_solver)
        if free is not None and free.success:
            tu, u = free.excitation_samples()
            onset, duration = _longest_on_interval(tu, u, P)
        else:
            t_short, t_end = self.kin.shortening_window()
            onset, duration = t_short, np.mod(t_end - t_short, P)
        guess = self.simulate_pattern(onset, duration)
        ocp = self.build_on_off(onset, duration, guess, intervals=intervals)
        return self._solve("on_off", ocp, solver=self.seeded_solver)

    def solve_free_bound(self, on_off):
        """Free excitation on the mesh aligned with an on/off optimum and seeded by it (upper bound)."""
        sol = on_off.solution
        on, off = sol.problem.phases
        ocp = self.build_free(aligned_to=(sol.start_time, sol.durations[0], on.intervals, off.intervals))
        return self._solve("free", ocp, guess=sol, solver=self.warm_solver)

    def solve(self):
        """The designed sequence: free excitation on a coarse uniform mesh -> on/off seeded by it ->
        free bound on the on/off mesh seeded by the on/off optimum.  On/off is solved first on the
        coarse mesh (falling back to the 'stimulate while shortening' pattern if it ends below 90 %
        of the free work, a poor local optimum) and then refined onto the full mesh.

        Returns {'free': the bound, 'on_off': ..., 'free_uniform_mesh': the seed solve}; failed solves are
        marked (success False), never dropped."""
        first = self.solve_free(intervals=self.settings.seed_intervals)
        coarse_n = self.settings.seed_intervals

        def poor(r, reference):
            return reference is not None and reference.success and (not r.success or r.work < 0.9 * reference.work)

        def better(a, b):
            return b if b.success and (not a.success or b.work > a.work) else a

        # on/off on the coarse seed mesh (cheap), with the 'stimulate while shortening' pattern as the
        # fallback seed, then mesh continuation onto the full mesh
        coarse = self.solve_on_off(first, intervals=coarse_n)
        if poor(coarse, first):
            coarse = better(coarse, self.solve_on_off(None, intervals=coarse_n))
        if coarse_n == self.settings.intervals:
            on_off = coarse
        elif coarse.success:
            on_off = self.solve_on_off(previous=coarse)
            if poor(on_off, coarse):
                on_off = better(on_off, self.solve_on_off(first))
        else:
            on_off = self.solve_on_off(first)
        if not on_off.success:
            return {"free": first, "on_off": on_off, "free_uniform_mesh": first}
        bound = self.solve_free_bound(on_off)
        best = bound if bound.success or not first.success else first
        return {"free": best, "on_off": on_off, "free_uniform_mesh": first}

    def _solve(self, kind, ocp, guess=None, solver=None, objective_unit=1.0):
        t0 = time.perf_counter()
        sol = (solver or self.solver).solve(ocp, guess=guess)
        return WorkLoopSolution(kind, self, ocp, sol, time.perf_counter() - t0, objective_unit)

    # ------------------------------------------------------------------ independent check
    def resimulated_work(self, excitation, x0, t0=0.0, cycles=3, switch_times=None):
        """Net work [J] of the last of `cycles` cycles of the exact model from x0 at t0, by scipy Radau.

        ``switch_times`` (relative to t0, within one cycle) splits the integration at
        discontinuities of a bang-bang excitation."""
        P = self.period
        if not hasattr(self, "_rhs"):
            self._rhs = self._exact_rhs()
        _, _, force = self._rhs
        x = np.asarray(x0, float)
        edges = sorted(set([0.0, P] + list(switch_times or [])))
        work = 0.0
        for c in range(cycles):
            for lo, hi in zip(edges[:-1], edges[1:]):
                if hi - lo < 1e-12 * P:  # two switch times that differ by rounding only
                    continue
                ta, tb = t0 + c * P + lo, t0 + c * P + hi
                mid = 0.5 * (ta + tb)
                u_const = excitation(mid) if switch_times else None
                exc = (lambda t, u=u_const: u) if switch_times else excitation
                tt = np.linspace(ta, tb, max(int(2000 * (hi - lo) / P), 20))
                sol = self._integrate(exc, (ta, tb), x, t_eval=tt)
                if not sol.success:
                    raise RuntimeError(f"re-simulation failed: {sol.message}")
                if c == cycles - 1:
                    ft = np.array(force(tt[None, :], sol.y[1][None, :])).ravel()
                    pw = -ft * self.kin.velocity(tt)
                    work += np.trapezoid(pw, tt)
                x = sol.y[:, -1]
        return work


# compiled fixed-time seed problems of this process, by structure (see WorkLoop.solve_free)
_SEED_PROBLEMS: dict = {}


def _number(x):
    """float of a numeric parameter; a symbolic one (of a symbolic twin muscle) as it is."""
    return x if mm.is_symbolic(x) else float(x)


def _longest_on_interval(t, u, period, level=0.5):
    """(onset time, duration) of the single stimulation interval that best matches u(t): the circular
    interval maximising the integral of (u - level), robust to short dips inside a burst."""
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    order = np.argsort(np.mod(t - t[0], period))
    t, u = t[order], u[order]
    dt = np.diff(np.append(t, t[0] + period))
    w = (u - level) * dt
    if np.all(w <= 0):
        return float(t[np.argmax(u)]), 0.1 * period
    best, best_sum = (0, 0), -np.inf
    n = len(w)
    ww = np.concatenate([w, w])  # circular: intervals of at most n samples starting anywhere
    for i in range(n):
        acc = np.cumsum(ww[i:i + n])
        j = int(np.argmax(acc))
        if acc[j] > best_sum:
            best_sum, best = acc[j], (i, j)
    i, j = best
    onset = t[i]
    duration = float(np.sum(np.append(dt, dt)[i:i + j + 1]))
    return float(onset), float(min(max(duration, 0.02 * period), 0.98 * period))


class WorkLoopSolution:
    """A solved work loop with the quantities users report, in degrees of cycle and ms."""

    def __init__(self, kind, problem: WorkLoop, ocp, solution, solve_time, objective_unit=1.0):
        self.kind, self.problem, self.ocp, self.solution = kind, problem, ocp, solution
        self.solve_time = solve_time
        self.objective_unit = objective_unit  # J per unit of the solver's objective
        self.success = solution.success
        self.status = solution.status

    @property
    def work(self):
        return -self.solution.objective * self.objective_unit  # J (objective was -work)

    @property
    def mean_power(self):
        return self.work / self.problem.period

    def trajectory(self, samples=361):
        """DataFrame over one cycle: time, activation, excitation, fibre length, force, power."""
        import pandas as pd

        sol, mu, kin = self.solution, self.problem.muscle, self.problem.kin
        frames = []
        for ps in sol.phases:
            n = max(int(samples * ps.duration / self.problem.period), 3)
            t = np.linspace(ps.start_time, ps.start_time + ps.duration, n)
            a = ps.interpolate("activation", t)
            lm = ps.interpolate("norm_fiber_length", t) * float(mu.optimal_fiber_length[0])
            u = ps.interpolate("excitation", t) if "excitation" in ps.names else \
                np.full(n, 1.0 if ps.name == "on" else 0.0)
            lmt, vmt = kin.length(t), kin.velocity(t)
            ft = mu.tendon_force(lm, lmt)
            frames.append(pd.DataFrame({"time_s": t, "phase": ps.name, "excitation": u, "activation": a,
                                        "fiber_length_m": lm, "mt_length_m": lmt, "mt_velocity_m_s": vmt,
                                        "tendon_force_N": ft, "power_W": -ft * vmt}))
        return pd.concat(frames, ignore_index=True)

    def excitation_samples(self):
        """(times, excitation) at the control nodes over the cycle."""
        ts, us = [], []
        for ps in self.solution.phases:
            t, u = ps.nodes("excitation")
            ts.append(t)
            us.append(u[0])
        return np.concatenate(ts), np.concatenate(us)

    def timing(self):
        """Onset/offset for on/off solutions: degrees of cycle and ms (cycle start and shortening)."""
        if self.kind != "on_off":
            return {}
        P = self.problem.period
        sol = self.solution
        t_on = sol.start_time
        t_off = t_on + sol.durations[0]
        t_short, t_short_end = self.problem.kin.shortening_window()

        def lead(event, reference):  # ms by which the event precedes the reference (circular)
            d = np.mod(reference - event + P / 2, P) - P / 2
            return 1000.0 * d

        return {"onset_deg": float(np.mod(t_on, P) / P * 360.0), "offset_deg": float(np.mod(t_off, P) / P * 360.0),
                "onset_ms": float(1000.0 * np.mod(t_on, P)), "offset_ms": float(1000.0 * np.mod(t_off, P)),
                "stimulation_duration_ms": 1000.0 * sol.durations[0],
                "onset_lead_before_shortening_ms": float(lead(t_on, t_short)),
                "offset_lead_before_shortening_end_ms": float(lead(t_off, t_short_end))}

    def excitation_function(self):
        """u(t) of this solution, periodic, as the re-simulation sees it."""
        sol, P = self.solution, self.problem.period
        t0 = sol.start_time
        if self.kind == "on_off":
            d_on = sol.durations[0]
            return lambda t: 1.0 if np.mod(t - t0, P) < d_on else 0.0

        def u(t):
            tt = t0 + np.mod(t - t0, P)
            for ps in sol.phases:
                if tt <= ps.start_time + ps.duration + 1e-15:
                    return float(np.clip(ps.interpolate("excitation", tt), 0, 1).item())
            return float(np.clip(sol.phases[-1].interpolate("excitation", tt), 0, 1).item())
        return u

    def switch_times(self):
        """Times (relative to the cycle start of the solution) where u may jump: phase boundaries and,
        for free excitation, every mesh point."""
        sol = self.solution
        out = []
        for ps in sol.phases:
            rel0 = ps.start_time - sol.start_time
            if self.kind == "on_off":
                out.append(rel0)
            else:
                out += list(rel0 + np.linspace(0, ps.duration, ps.phase.intervals + 1))
        return sorted(set(float(x) for x in out if 0 < x < self.problem.period - 1e-12))

    def resimulate(self, cycles=3):
        """Net work [J] of the last of `cycles` cycles of the optimal excitation applied to the exact
        OpenSim-form model, integrated by scipy (Radau) from the solution's initial state."""
        wl, sol = self.problem, self.solution
        ps0 = sol.phases[0]
        x0 = [ps0.interpolate("activation", ps0.start_time).item(),
              ps0.interpolate("norm_fiber_length", ps0.start_time).item() * float(wl.muscle.optimal_fiber_length[0])]
        return wl.resimulated_work(self.excitation_function(), x0, t0=sol.start_time, cycles=cycles,
                                   switch_times=self.switch_times())

    def summary(self):
        s = self.solution
        out = {"formulation": self.kind, "ipopt_status": s.status, "success": s.success,
               "iterations": s.iterations, "solve_time_s": s.wall_time,
               "build_and_solve_time_s": self.solve_time}
        if s.success:
            out.update({"work_J": self.work, "mean_power_W": self.mean_power})
            out.update(self.timing())
        return out
