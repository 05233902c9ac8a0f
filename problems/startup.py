"""Maximum-speed start-up pedalling (Raasch et al. 1997) as a direct-collocation problem.

From rest (all muscles off, right crank 90 deg before TDC), maximise crank progress in a fixed time
with free excitations u in [0, 1] of the 9 sets of each leg (:mod:`problems.two_leg_crank`).
States: crank and foot angles and velocities, l_M/l_opt, activation; algebraic: normalised fibre
velocities and the accelerations of the three coordinates.  Muscle and skeletal dynamics are both
implicit (force equilibrium, M(s) s'' - rhs = 0 as path constraints): no matrix solve in the graph.

Convergence by construction: the first stage adds reserve moments on the three coordinates, and its
guess (a ramp of the crank, a foot profile, the muscles simulated along that motion) satisfies every
constraint because the reserves take exactly the guess's dynamic mismatch; later stages raise the
reserves' penalty and finally fix them at zero (bounds and a constant: one compiled NLP).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from ocp import IpoptSolver, OptimalControlProblem
from .two_leg_crank import FOUR_GROUPS, LEGS, MUSCLE_SETS, ForwardModel, TwoLegCrank

STRATEGIES = ("optimal", "four_group")


def four_group_map():
    """(A, b) with excitation = A g + b for the phase-controlled strategy of Raasch et al.: g = (e, t)
    in [0, 1]; the right leg's E group gets e and F 1 - e, the left leg the reverse (contralateral
    alternation); T gets t, B 1 - t, likewise mirrored on the left."""
    n = len(MUSCLE_SETS)
    A, b = np.zeros((2 * n, 2)), np.zeros(2 * n)
    for leg in (0, 1):
        for group, col, sign in (("E", 0, 1), ("F", 0, -1), ("T", 1, 1), ("B", 1, -1)):
            s = sign if leg == 0 else -sign
            for m in FOUR_GROUPS[group]:
                i = leg * n + MUSCLE_SETS.index(m)
                A[i, col], b[i] = s, (0.0 if s > 0 else 1.0)
    return A, b


@dataclass(frozen=True)
class StartupSettings:
    """Settings of the start-up problem (defaults: Raasch et al. 1997 where they apply)."""

    duration_s: float = 2.0  # fixed time [s]; the optimum should complete about two revolutions in it
    intervals: int = 60  # 33 ms at 2 s; crank progress 16.97 rad at 40 intervals, 17.07 at 60 (+0.6 %)
    scheme: str = "radau3"
    start_crank_deg: float = -90.0  # right crank 90 deg before top dead centre
    tol: float = 1e-6
    max_iter: int = 1000
    max_reach: float = 0.98  # hip-ankle distance / (thigh + shank): keeps each knee >= ~20 deg from extension
    guess_excitation: float = 0.3  # constant excitation of every set in the first guess
    # [rad/s^2] of the first guess's crank ramp: two revolutions in 2 s (the optimum: ~2.7)
    guess_crank_acceleration: float = 2 * math.pi
    # penalty [1/(N m)^2] of the reserve moments in the continuation stages; then they are fixed at 0
    reserve_weights: tuple = (1e-3, 1e-1)
    reserve_limit_Nm: float = 500.0
    # four-group strategy from the optimum: the 18 free excitations are pulled towards the tied
    # map with these penalty weights (per unit squared excitation error and second), then tied
    # exactly.  (From the ramp guess its last stage did not converge in 1000 iterations, 2737 s.)
    tie_weights: tuple = (1.0, 10.0, 100.0, 1000.0, 1e4, 1e5)
    # iterations of the last try with the offsets fixed at zero (exact tie); when it fails, the
    # last penalty stage is the result, its largest offset reported (0.4 s, 16 intervals: 1.1e-5)
    exact_tie_max_iter: int = 100
    # weight of the mean square of the four-group's two group signals (objective ~1.4), against
    # singular arcs in them; it did not make the exact tie converge (0.4 s, 16 intervals)
    group_regularisation: float = 1e-3

    def __post_init__(self):
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s must be > 0 s, got {self.duration_s}.")
        if self.intervals < 4:
            raise ValueError(f"intervals must be >= 4, got {self.intervals}.")
        if not 0.0 <= self.guess_excitation <= 1.0:
            raise ValueError(f"guess_excitation must lie in [0, 1], got {self.guess_excitation}.")


class StartupProblem:
    def __init__(self, settings: StartupSettings | None = None, model: TwoLegCrank | None = None):
        self.settings = settings or StartupSettings()
        self.model = model or TwoLegCrank()
        self.forward = ForwardModel(self.model)
        s = self.settings
        self.solver = IpoptSolver(tol=s.tol, max_iter=s.max_iter, symbolic="SX")
        self._ocp = None

    def rest_state(self):
        return self.forward.rest_state(math.radians(self.settings.start_crank_deg))

    def build(self, guess=None, strategy="optimal", soft_tie=False):
        """One NLP for every stage: reserves (bounds) and their weight (a constant) change per stage.
        ``strategy``: 'optimal' (18 free excitations) or 'four_group' (two free group signals, the
        excitations tied as :func:`four_group_map` says).  ``soft_tie`` (four-group only): each
        excitation is the map's plus a free offset whose mean square is penalised with the constant
        ``tie_weight``; bounding the offsets to zero makes it the four-group problem in the same NLP
        (the continuation from the optimum, :meth:`solve_four_group_from`)."""
        if strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}.")
        s_, m = self.settings, self.model
        n2 = m.n_muscles
        F = m.functions
        x0 = self.rest_state()
        guess = self.consistent_guess(x0) if guess is None else guess
        ocp = OptimalControlProblem("startup")
        ph = ocp.add_phase(s_.duration_s, s_.intervals, s_.scheme, name="startup")
        crank = ph.state("crank_angle", -10.0, 60.0, initial=x0[0], guess=guess.get("crank_angle"))
        feet = ph.state("foot_angles", math.radians(60), math.radians(250), size=2, initial=x0[1:3],
                        guess=guess.get("foot_angles"))
        crank_w = ph.state("crank_velocity", -5.0, 40.0, scale=10.0, initial=0.0, guess=guess.get("crank_velocity"))
        feet_w = ph.state("foot_velocities", -60.0, 60.0, size=2, scale=10.0, initial=[0.0, 0.0],
                          guess=guess.get("foot_velocities"))
        lce = ph.state("lce_rel", 0.3, 1.8, size=n2, initial=x0[6:6 + n2], guess=guess.get("lce_rel"))
        act = ph.state("activation", 0.0, 1.0, size=n2, initial=np.zeros(n2), guess=guess.get("activation"))
        v = ph.algebraic("v_rel", -1.5, 1.5, size=n2, scale=0.5, guess=guess.get("v_rel", 0.0))
        sdd = ph.algebraic("accelerations", -2000.0, 2000.0, size=3, scale=100.0, guess=guess.get("accelerations"))
        tie = 0.0
        if strategy == "optimal":
            u = ph.control("excitation", 0.0, 1.0, size=n2, piecewise_constant=True,
                           guess=guess.get("excitation", s_.guess_excitation))
        else:
            A, b = four_group_map()
            groups = ph.control("group_excitation", 0.0, 1.0, size=2, piecewise_constant=True,
                                guess=guess.get("group_excitation", 0.5))
            u = ca.mtimes(ca.DM(A), groups) + ca.DM(b)
            ocp.regularisation = s_.group_regularisation * ph.integral(ca.sumsqr(groups)) / (2 * s_.duration_s)
            tie = ocp.regularisation
            if soft_tie:
                # while the offsets are free an excitation may leave [0, 1] (a relaxation of the
                # homotopy only: at its end they are zero)
                offset = ph.control("excitation_offset", -1.0, 1.0, size=n2, piecewise_constant=True,
                                    guess=guess.get("excitation_offset", 0.0))
                u = u + offset
                tie_weight = ocp.constant("tie_weight", s_.tie_weights[0] if s_.tie_weights else 1.0)
                ocp.tie_error = ph.integral(ca.sumsqr(offset)) / (n2 * s_.duration_s)  # mean square
                tie = tie + tie_weight * ocp.tie_error
        lim = s_.reserve_limit_Nm
        reserve = ph.control("reserve", -lim, lim, size=3, scale=10.0, guess=guess.get("reserve", 0.0))
        weight = ocp.constant("reserve_weight", s_.reserve_weights[0] if s_.reserve_weights else 0.0)
        q, qd = ca.vertcat(crank, feet), ca.vertcat(crank_w, feet_w)
        vmax = np.tile(m.muscles.max_contraction_velocity, 2)
        ph.dynamics([(crank, crank_w), (feet, feet_w), (crank_w, sdd[0]), (feet_w, sdd[1:3]),
                     (lce, v * vmax), (act, m.muscles.activation_dynamics.derivative(u, act))])
        ph.path_constraint(F["dynamics_residual"](q, qd, lce, v, act, sdd) - reserve, scale=10.0)
        ph.path_constraint(F["equilibrium"](q, qd, lce, v, act))
        ph.path_constraint(F["reach"](q), lower=0.3, upper=s_.max_reach)
        ocp.excitation_expr = u
        ocp.strategy = strategy
        ocp.crank_progress = ph.final(crank) - x0[0]
        ocp.reserve_cost = weight * ph.integral(ca.sumsqr(reserve)) / s_.duration_s
        ocp.maximize(ocp.crank_progress / (4 * math.pi) - ocp.reserve_cost - tie)
        return ocp

    def ramp_guess(self, x0):
        """Crank angle on a constant-acceleration ramp (``guess_crank_acceleration``), the feet (blended from the
        rest posture) on a foot profile of the sprint model's form that keeps both knees clear of
        the reach bound (mean 140, amplitude 20 deg: reach <= 0.961; the sprint's own 150/15 profile
        reaches 0.982 near bottom dead centre)."""
        from .van_soest_casius import reference_foot_angle

        T = self.settings.duration_s
        alpha = self.settings.guess_crank_acceleration

        def crank(t):
            return x0[0] + 0.5 * alpha * max(t, 0.0) ** 2

        def feet(t):
            th = crank(t)
            tau = min(1.0, max(t, 0.0) / (0.1 * T))
            blend = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)  # starts and ends with zero rate and acceleration
            ref = np.array([reference_foot_angle(th, 140.0, 20.0), reference_foot_angle(th + math.pi, 140.0, 20.0)])
            return (1 - blend) * x0[1:3] + blend * ref

        def rate(f, t, h=1e-5):  # central differences (the blend makes every function smooth at t = 0)
            return (f(t + h) - f(t - h)) / (2 * h)

        return {"crank_angle": crank, "crank_velocity": lambda t: alpha * t, "foot_angles": feet,
                "foot_velocities": lambda t: rate(feet, t),
                "accelerations": lambda t: np.concatenate([[alpha], rate(lambda tt: rate(feet, tt), t, 1e-4)])}

    def consistent_guess(self, x0, samples=401, excitation=None):
        """The ramp motion, the muscles simulated along it (constant ``guess_excitation``, scipy
        LSODA, fibre velocity from each muscle's force equilibrium) and the reserve moments that
        make the motion satisfy the equations of motion: every constraint holds at the start."""
        g = self.ramp_guess(x0)
        m, n2, fw = self.model, self.model.n_muscles, self.forward
        u_guess = self.settings.guess_excitation if excitation is None else float(excitation)
        T, u = self.settings.duration_s, np.full(n2, u_guess)
        vmax = np.tile(m.muscles.max_contraction_velocity, 2)
        act_dyn = m.muscles.activation_dynamics

        def kin(t):
            return np.concatenate([[g["crank_angle"](t)], g["foot_angles"](t)]), \
                np.concatenate([[g["crank_velocity"](t)], g["foot_velocities"](t)])

        def rhs(t, y):
            s, sd = kin(t)
            lce, a = y[:n2], y[n2:]
            v = fw.fibre_velocity(s, sd, lce, a)
            return np.concatenate([v * vmax, np.array(act_dyn.derivative(u, a)).ravel()])

        ts = np.linspace(0.0, T, samples)
        r = solve_ivp(rhs, (0.0, T), np.concatenate([x0[6:6 + n2], np.zeros(n2)]), method="LSODA",
                      t_eval=ts, rtol=1e-6, atol=1e-8, max_step=T / 200)
        if not r.success:
            raise RuntimeError(f"start-up guess: the muscles could not be simulated along the ramp ({r.message}).")
        lce, act = r.y[:n2], r.y[n2:]
        v = np.zeros((n2, samples))
        reserve = np.zeros((3, samples))
        for k, t in enumerate(ts):
            s, sd = kin(t)
            v[:, k] = fw.fibre_velocity(s, sd, lce[:, k], act[:, k])
            reserve[:, k] = np.array(m.functions["dynamics_residual"](s, sd, lce[:, k], v[:, k], act[:, k],
                                                                       g["accelerations"](t))).ravel()

        def interp(arr):
            return lambda t: np.array([np.interp(t, ts, row) for row in arr])
        return dict(g, lce_rel=interp(lce), activation=interp(act), v_rel=interp(v), reserve=interp(reserve),
                    excitation=u_guess, group_excitation=u_guess)

    def solve(self, guess=None, strategy="optimal", log=None):
        """The continuation stages (reserve weights, then reserves fixed at zero), each seeded by the
        last: a :class:`StartupSolution`.  A failed stage stops the chain; the result is then marked
        failed (its status says which stage)."""
        s_ = self.settings
        if guess is None and strategy == "four_group":  # the guess's constant excitation must fit the map
            guess = self.consistent_guess(self.rest_state(), excitation=0.5)
        ocp = self.build(guess, strategy)
        stages = [("reserve_weight", w) for w in s_.reserve_weights] + [("no_reserve", 0.0)]
        sol, history = None, []
        for name, w in stages:
            ocp.set_constant("reserve_weight", w)
            if name == "no_reserve":
                ocp.phases[0].set_bounds("reserve", 0.0, 0.0)
            t0 = time.perf_counter()
            sol = self.solver.solve(ocp, guess=sol)
            info = dict(stage=name, weight=w, status=sol.status, iterations=sol.stats.get("iter_count"),
                        solve_s=time.perf_counter() - t0)
            if sol.success:
                info["crank_progress_rad"] = float(sol.value(ocp.crank_progress))
            history.append(info)
            if log:
                log(f"start-up ({strategy}) stage {name} (weight {w:g}): {sol.status}, {info['iterations']} "
                    f"iterations, {info['solve_s']:.0f} s")
            if not sol.success:
                break
        return StartupSolution(self, ocp, sol, history)

    def solve_four_group_from(self, optimal: "StartupSolution", log=None, solver=None):
        """The four-group strategy by continuation from the optimal solution, in one compiled NLP
        (no reserves): each excitation is the map's plus an offset; the offsets start at the
        optimum's distance from the map (the group signals at the least-squares fit of the optimal
        excitations), their penalty rises through ``tie_weights``, then they are bounded to zero,
        starting from the last stage's multipliers; if that exact tie fails, the last penalty
        optimum is the result (stage 'tied_by_penalty', formulation 'four_group_penalty', its
        largest offset in the history).  Returns a :class:`StartupSolution` (failed if a penalty
        stage failed)."""
        if not optimal.success:
            raise ValueError(f"the four-group continuation needs a converged optimal solution, got: {optimal.status}")
        s_, solver = self.settings, solver or self.solver
        T, N = s_.duration_s, s_.intervals
        mid = (np.arange(N) + 0.5) * T / N
        U = np.atleast_2d(optimal.solution.sample(optimal.ocp.excitation_expr, grid=mid)[1])
        A, b = four_group_map()
        G = np.clip(np.linalg.lstsq(A, U - b[:, None], rcond=None)[0], 0.0, 1.0)
        D = U - (A @ G + b[:, None])

        def at(arr):
            return lambda t: arr[:, min(max(int(t / T * N), 0), N - 1)]
        ocp = self._four_group_offsets(guess={"group_excitation": at(G), "excitation_offset": at(D)})
        ocp.phases[0].set_bounds("excitation_offset", -1.0, 1.0)
        sol, history = optimal.solution, []
        stages = [("tie_weight", w) for w in s_.tie_weights] + [("no_reserve", None)]
        for name, w in stages:
            t0 = time.perf_counter()
            # after the first stage the start is the last stage's own NLP vector (resampling a
            # Solution through its interpolants started the last stage at infeasibility 19)
            start = sol if sol is optimal.solution else sol.nlp_vector
            if w is not None:
                ocp.set_constant("tie_weight", w)
                sol = solver.solve(ocp, guess=start)
            else:  # offsets fixed at zero: the four-group problem, from the last stage's primal-dual point
                penalty = sol
                ocp.phases[0].set_bounds("excitation_offset", 0.0, 0.0)
                sol = self._warm_solver(max_iter=s_.exact_tie_max_iter).solve(ocp, guess=start,
                                                                           multipliers=sol.multipliers)
            info = dict(stage=name, weight=w, status=sol.status, iterations=sol.stats.get("iter_count"),
                        solve_s=time.perf_counter() - t0)
            if sol.success:
                d = sol.phase(0).nodes("excitation_offset")[1]
                info.update(crank_progress_rad=float(sol.value(ocp.crank_progress)),
                            rms_offset=float(np.sqrt(max(sol.value(ocp.tie_error), 0.0))),
                            max_offset=float(np.abs(d).max()))
            history.append(info)
            if log:
                log(f"start-up (four_group) {name} {'' if w is None else f'{w:g}'}: {sol.status}, "
                    f"{info['iterations']} iterations, {info['solve_s']:.0f} s"
                    + (f", largest offset {info['max_offset']:.1e}" if sol.success else ""))
            if not sol.success:
                break
        if name == "no_reserve" and not sol.success and penalty.success:
            # the exact tie did not converge (0.4 s, 16 intervals: 1000 iterations from offsets of
            # 1e-5, warm or cold): the last penalty optimum is the result, its offsets reported
            ocp.phases[0].set_bounds("excitation_offset", -1.0, 1.0)
            ocp.formulation = "four_group_penalty"
            sol = penalty
            history.append(dict(history[-2], stage="tied_by_penalty", exact_tie_status=history[-1]["status"]))
            if log:
                log(f"start-up (four_group): the exact tie did not converge; the penalty optimum (weight "
                    f"{s_.tie_weights[-1]:g}, largest offset {history[-1]['max_offset']:.1e}) is the result")
        return StartupSolution(self, ocp, sol, history)

    def _four_group_offsets(self, guess):
        ocp = self.build(guess=guess, strategy="four_group", soft_tie=True)
        ocp.formulation = "four_group_offsets"
        without_reserves(ocp)
        ocp.phases[0].set_bounds("excitation_offset", 0.0, 0.0)
        return ocp

    def _warm_solver(self, mu_init=1e-6, push=1e-9, max_iter=None):
        """IPOPT started from a primal-dual point: a monotone barrier from a small mu keeps it there."""
        s = self.settings
        return IpoptSolver(tol=s.tol, max_iter=max_iter or s.max_iter, symbolic="SX", warm_start=True, mu_strategy="monotone",
                           options={"mu_init": mu_init, "warm_start_bound_push": push, "warm_start_mult_bound_push": push,
                                    "warm_start_slack_bound_push": push})

    def resolve(self, stored, strategy="optimal", log=None):
        """The final stage (no reserves) solved again from a stored NLP vector of the same settings
        (``StartupSolution.to_dict``): confirms a stored optimum in a few iterations."""
        if stored.get("formulation") in ("four_group_offsets", "four_group_penalty"):
            ocp = self._four_group_offsets(guess={})
            ocp.set_constant("tie_weight", stored["constants"]["tie_weight"][0])
            if stored["formulation"] == "four_group_penalty":
                ocp.phases[0].set_bounds("excitation_offset", -1.0, 1.0)
                ocp.formulation = "four_group_penalty"
        else:
            ocp = without_reserves(self.build(guess={}, strategy=strategy))
        t0 = time.perf_counter()
        lam = stored.get("multipliers")
        if lam is not None:  # primal and dual start at the optimum: a few iterations
            sol = self._warm_solver(mu_init=1e-9, push=1e-12).solve(ocp, guess=np.asarray(stored["nlp_vector"], float),
                                                                     multipliers=lam)
        else:
            sol = self.solver.solve(ocp, guess=np.asarray(stored["nlp_vector"], float))
        info = dict(stage="no_reserve", weight=0.0, status=sol.status, iterations=sol.stats.get("iter_count"),
                    solve_s=time.perf_counter() - t0, from_stored=True)
        if log:
            log(f"start-up ({strategy}) re-solved from the stored optimum: {sol.status}, {info['iterations']} "
                f"iterations, {info['solve_s']:.0f} s")
        return StartupSolution(self, ocp, sol, list(stored.get("stages", [])) + [info])


def without_reserves(ocp):
    """A start-up NLP with its reserve moments fixed at zero and their weight zero (the problem
    itself, not a continuation stage): same compiled NLP, only bounds and a constant change."""
    ocp.set_constant("reserve_weight", 0.0)
    ocp.phases[0].set_bounds("reserve", 0.0, 0.0)
    return ocp


class StartupSolution:
    """What a start-up solve produced: the final stage's solution (marked failed if any stage
    failed), the stage history, and the analyses the study reports."""

    def __init__(self, problem: StartupProblem, ocp, solution, history):
        self.problem, self.ocp, self.solution, self.history = problem, ocp, solution, history
        self.strategy = ocp.strategy
        self.success = solution.success and history[-1]["stage"] in ("no_reserve", "tied_by_penalty")
        self.status = solution.status if self.success else f"stage {history[-1]['stage']}: {solution.status}"
        # a tied_by_penalty entry repeats the penalty stage it adopts: its time is counted once
        self.solve_time_s = float(sum(h["solve_s"] for h in history if h["stage"] != "tied_by_penalty"))

    @property
    def crank_progress_rad(self):
        return float(self.solution.value(self.ocp.crank_progress))

    def _check(self):
        if not self.success:
            from ocp import SolveFailedError
            raise SolveFailedError(f"start-up ({self.strategy}) failed: {self.status}")

    def trajectory(self, samples=801):
        """DataFrame over time: crank angle (right crank, 0 = its TDC, unwrapped) and velocity,
        pedal forces, and per set and leg the excitation, activation, force, power and power to the
        crank.  Kept per ``samples`` (the analyses below share the 4001-sample one); a copy is returned."""
        self._check()
        cache = self.__dict__.setdefault("_trajectories", {})
        if samples not in cache:
            cache[samples] = self._trajectory(samples)
        return cache[samples].copy()

    def _trajectory(self, samples):
        import pandas as pd

        p, sol = self.problem, self.solution
        T, n2 = p.settings.duration_s, p.model.n_muscles
        t = np.linspace(0.0, T, samples)
        ph = sol.phase(0)
        get = {k: np.atleast_2d(ph.interpolate(k, t)) for k in ("crank_angle", "foot_angles", "crank_velocity",
                                                                  "foot_velocities", "lce_rel", "activation", "v_rel")}
        s = np.vstack([get["crank_angle"], get["foot_angles"]])
        sd = np.vstack([get["crank_velocity"], get["foot_velocities"]])
        u = np.atleast_2d(sol.sample(self.ocp.excitation_expr, grid=t)[1])
        out = p.model.functions["outputs"].map(samples)
        o = out.call(dict(s=s, sd=sd, lce_rel=get["lce_rel"], v_rel=get["v_rel"], activation=get["activation"]))
        o = {k: np.array(v) for k, v in o.items()}
        cols = {"time_s": t, "crank_deg": np.degrees(s[0]), "crank_velocity_rad_s": sd[0],
                "right_foot_deg": np.degrees(s[1]), "left_foot_deg": np.degrees(s[2]),
                "friction_power_W": o["friction_power"][0], "passive_power_W": o["passive_power"][0],
                "flywheel_energy_J": o["flywheel_energy"][0], "leg_energy_J": o["leg_energy"][0]}
        for k, leg in enumerate(LEGS):
            cols[f"{leg}_tangential_force_N"] = o["tangential_force"][k]
            cols[f"{leg}_radial_force_N"] = o["radial_force"][k]
        for k, leg in enumerate(LEGS):
            for j, m in enumerate(MUSCLE_SETS):
                i = k * len(MUSCLE_SETS) + j
                cols[f"{m}_{leg}_excitation"] = u[i]
                cols[f"{m}_{leg}_activation"] = get["activation"][i]
                cols[f"{m}_{leg}_force_N"] = o["muscle_force"][i]
                cols[f"{m}_{leg}_power_W"] = o["muscle_power"][i]
                cols[f"{m}_{leg}_power_to_crank_W"] = o["muscle_power_to_crank"][i]
        return pd.DataFrame(cols)

    def first_cycle_end_s(self, tr=None):
        """Time [s] at which the crank has turned one revolution from the start (NaN if it never does)."""
        tr = self.trajectory() if tr is None else tr
        prog = np.radians(tr.crank_deg.to_numpy() - tr.crank_deg.iloc[0])
        if prog[-1] < 2 * math.pi:
            return float("nan")
        return float(np.interp(2 * math.pi, prog, tr.time_s.to_numpy()))

    def first_cycle_energy(self, samples=4001):
        """Net muscle energy [J] of each set (both legs) over the first revolution, split into the
        energy delivered to the crank and to the limb segments (segmental power analysis)."""
        import pandas as pd

        tr = self.trajectory(samples)
        t_end = self.first_cycle_end_s(tr)
        sel = tr.time_s <= (t_end if np.isfinite(t_end) else np.inf)  # a start shorter than a revolution: all of it
        t = tr.time_s[sel].to_numpy()
        rows = []
        for m in MUSCLE_SETS:
            net = sum(np.trapezoid(tr[f"{m}_{leg}_power_W"][sel], t) for leg in LEGS)
            crank = sum(np.trapezoid(tr[f"{m}_{leg}_power_to_crank_W"][sel], t) for leg in LEGS)
            rows.append({"set": m, "net_muscle_energy_J": net, "to_crank_J": crank, "to_limb_J": net - crank})
        return pd.DataFrame(rows)

    def energy_balance(self, samples=4001):
        """Over the whole start [J]: muscles + passive moments = friction + change of flywheel and
        leg energy (gravity inside the leg energy)."""
        tr = self.trajectory(samples)
        t = tr.time_s.to_numpy()
        W_mus = float(sum(np.trapezoid(tr[f"{m}_{leg}_power_W"], t) for m in MUSCLE_SETS for leg in LEGS))
        W_pas = float(np.trapezoid(tr.passive_power_W, t))
        W_fric = float(np.trapezoid(tr.friction_power_W, t))
        dE = float(tr.flywheel_energy_J.iloc[-1] + tr.leg_energy_J.iloc[-1] - tr.flywheel_energy_J.iloc[0]
                   - tr.leg_energy_J.iloc[0])
        return {"muscle_work_J": W_mus, "passive_work_J": W_pas, "friction_work_J": W_fric, "energy_change_J": dE,
                "imbalance_J": W_mus + W_pas - W_fric - dE}

    def on_off(self, threshold=0.5):
        """Excitation on-intervals (excitation > ``threshold``) per set and leg, as crank angles
        [deg] of that leg's crank (0 = its TDC, unwrapped from the start): a DataFrame."""
        import pandas as pd

        tr = self.trajectory(4001)
        rows = []
        for k, leg in enumerate(LEGS):
            crank = tr.crank_deg.to_numpy() + 180.0 * k
            for m in MUSCLE_SETS:
                on = tr[f"{m}_{leg}_excitation"].to_numpy() > threshold
                edges = np.flatnonzero(np.diff(on.astype(int)))
                starts = ([0] if on[0] else []) + [e + 1 for e in edges if not on[e]]
                ends = [e for e in edges if on[e]] + ([len(on) - 1] if on[-1] else [])
                for a, b in zip(starts, ends):
                    rows.append({"set": m, "leg": leg, "onset_deg": crank[a], "offset_deg": crank[b],
                                 "onset_s": tr.time_s.iloc[a], "offset_s": tr.time_s.iloc[b]})
        return pd.DataFrame(rows, columns=["set", "leg", "onset_deg", "offset_deg", "onset_s", "offset_s"])

    def resimulate(self):
        """The optimal excitation (constant per mesh interval, as solved) applied to the explicit
        model (scipy LSODA, fibre velocities from each muscle's equilibrium), open loop: a dict with
        the simulated and the optimal crank progress [rad] at the end of the simulation, which stops
        early if a knee reaches full extension (the feet on the pedals are not stable open loop)."""
        from .sprint import ForwardSimulationError

        self._check()
        p, sol = self.problem, self.solution
        T, N = p.settings.duration_s, p.settings.intervals
        mid = (np.arange(N) + 0.5) * T / N
        U = np.atleast_2d(sol.sample(self.ocp.excitation_expr, grid=mid)[1])

        def excitation(t, x):
            return U[:, min(int(t / T * N), N - 1)]
        try:
            r, stopped = p.forward.simulate(p.rest_state(), excitation, T, rtol=1e-8, atol=1e-10, max_step=T / N / 4), None
        except ForwardSimulationError as exc:
            if not hasattr(exc, "result"):
                raise
            r, stopped = exc.result, str(exc)
        t_end = float(r.t[-1])
        optimal = float(np.ravel(sol.phase(0).interpolate("crank_angle", t_end))[0] - r.y[0, 0])
        return {"t_end_s": t_end, "completed": stopped is None, "stopped": stopped,
                "simulated_crank_progress_rad": float(r.y[0, -1] - r.y[0, 0]), "optimal_crank_progress_rad": optimal}

    def to_dict(self):
        """JSON-able: settings, stages and the NLP vector (to re-solve or analyse later)."""
        from dataclasses import asdict
        return {"settings": asdict(self.problem.settings), "strategy": self.strategy, "success": self.success,
                "status": self.status, "stages": self.history, "nlp_vector": self.solution.nlp_vector.tolist(),
                "formulation": getattr(self.ocp, "formulation", "standard"),
                "constants": {c.name: np.asarray(c.guess, float).tolist() for c in self.ocp.constants},
                "multipliers": [np.asarray(m).tolist() for m in self.solution.multipliers]}

    def summary(self):
        out = {"strategy": self.strategy, "success": self.success, "status": self.status,
               "formulation": getattr(self.ocp, "formulation", "standard"),
               "solve_time_s": self.solve_time_s, "stages": self.history}
        if self.success:
            tr = self.trajectory()
            out.update(crank_progress_rad=self.crank_progress_rad,
                       crank_progress_rev=self.crank_progress_rad / (2 * math.pi),
                       final_crank_velocity_rad_s=float(tr.crank_velocity_rad_s.iloc[-1]),
                       first_cycle_time_s=self.first_cycle_end_s(tr))
        return out
