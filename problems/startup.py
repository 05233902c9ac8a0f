"""Maximum-speed start-up pedalling (Raasch et al. 1997) as a direct-collocation problem.

From rest (all muscles off, right crank 90 deg before TDC), maximise crank progress in a fixed time
with free excitations u in [0, 1] of the 9 sets of each leg (:mod:`problems.two_leg_crank`).
States: crank and foot angles and velocities, l_M/l_opt, activation; algebraic: normalised fibre
velocities (implicit muscle dynamics: force equilibrium as a path constraint).

Status: NOT WORKING YET (issue 4, section 3).  The problem builds (40 intervals: 23 s, SX) but
IPOPT from :meth:`StartupProblem.ramp_guess` did not converge: after 300 iterations (1 s each)
the constraint violation was still 2.9.  Not wired to the command line; the next steps are a
consistent guess (a forward simulation that does not extend a knee) and cheaper per-node
functions (the two-leg accelerations are 8,400 SX instructions per node).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp import IpoptSolver, OptimalControlProblem
from .two_leg_crank import ForwardModel, TwoLegCrank


@dataclass(frozen=True)
class StartupSettings:
    """Settings of the start-up problem (defaults: Raasch et al. 1997 where they apply)."""

    duration_s: float = 2.0  # fixed time [s]; the optimum should complete about two revolutions in it
    intervals: int = 100
    scheme: str = "radau3"
    start_crank_deg: float = -90.0  # right crank 90 deg before top dead centre
    tol: float = 1e-6
    max_iter: int = 1000
    max_reach: float = 0.98  # hip-ankle distance / (thigh + shank): keeps each knee >= ~20 deg from extension

    def __post_init__(self):
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s must be > 0 s, got {self.duration_s}.")
        if self.intervals < 4:
            raise ValueError(f"intervals must be >= 4, got {self.intervals}.")


class StartupProblem:
    def __init__(self, settings: StartupSettings | None = None, model: TwoLegCrank | None = None):
        self.settings = settings or StartupSettings()
        self.model = model or TwoLegCrank()
        self.forward = ForwardModel(self.model)
        self.solver = IpoptSolver(tol=self.settings.tol, max_iter=self.settings.max_iter, symbolic="SX")

    def rest_state(self):
        return self.forward.rest_state(math.radians(self.settings.start_crank_deg))

    def build(self, guess=None):
        s_, m = self.settings, self.model
        n2 = m.n_muscles
        F = m.functions
        x0 = self.rest_state()
        guess = guess or self.ramp_guess(x0)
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
        u = ph.control("excitation", 0.0, 1.0, size=n2, piecewise_constant=True, guess=guess.get("excitation", 0.3))
        s = ca.vertcat(crank, feet)
        sd = ca.vertcat(crank_w, feet_w)
        sdd = F["accelerations"](s, sd, lce, v, act)
        vmax = np.tile(m.muscles.max_contraction_velocity, 2)
        ph.dynamics([(crank, crank_w), (feet, sd[1:3]), (crank_w, sdd[0]), (feet_w, sdd[1:3]),
                     (lce, v * vmax), (act, m.muscles.activation_dynamics.derivative(u, act))])
        ph.path_constraint(F["equilibrium"](s, sd, lce, v, act))
        ph.path_constraint(F["reach"](s), lower=0.3, upper=s_.max_reach)
        ocp.crank_progress = ph.final(crank) - x0[0]
        ocp.maximize(ocp.crank_progress, scale=4 * math.pi)
        return ocp

    def ramp_guess(self, x0):
        """Crank angle on a constant-acceleration ramp of two revolutions, the feet (blended from the
        rest posture) on a foot profile of the sprint model's form that keeps both knees clear of
        the reach bound (mean 140, amplitude 20 deg: reach <= 0.961; the sprint's own 150/15 profile
        reaches 0.982 near bottom dead centre), fibres at rest length."""
        from .van_soest_casius import reference_foot_angle

        T = self.settings.duration_s
        alpha = 2 * (4 * math.pi) / T ** 2
        n2 = self.model.n_muscles

        def crank(t):
            return x0[0] + 0.5 * alpha * t ** 2

        def feet(t):
            th = crank(t)
            blend = min(1.0, t / (0.1 * T))
            ref = np.array([reference_foot_angle(th, 140.0, 20.0), reference_foot_angle(th + math.pi, 140.0, 20.0)])
            return (1 - blend) * x0[1:3] + blend * ref

        def feet_rate(t, h=1e-5):
            return (feet(t + h) - feet(max(t - h, 0.0))) / (t + h - max(t - h, 0.0))
        return {"crank_angle": crank, "crank_velocity": lambda t: alpha * t, "foot_angles": feet,
                "foot_velocities": feet_rate, "lce_rel": x0[6:6 + n2], "activation": 0.3, "excitation": 0.3,
                "v_rel": 0.0}

    def solve(self, guess=None):
        ocp = self.build(guess)
        t0 = time.perf_counter()
        sol = self.solver.solve(ocp)
        return ocp, sol, time.perf_counter() - t0
