"""Isokinetic sprint pedalling (van Soest & Casius 2000) as direct-collocation problems.

One leg, hip and trunk fixed, crank angular velocity prescribed, periodic over one revolution.
The foot angle is the remaining degree of freedom (forward dynamics).  8 van Soest & Bobbert
muscles with Hatze activation (or none).  Objective: mean power delivered to the crank.

- ``free``: STIM_i(t) in [0, 1], piecewise constant per mesh interval; solved first on a uniform
  mesh (it seeds on/off) and last on the on/off optimum's mesh, seeded by it (the upper bound);
- ``on_off``: one onset and one offset per muscle.  The 16 switches, sorted, cut the cycle
  into phases with a constant on/off pattern whose durations are decision variables (SPEC 4.2);
  the order comes from the free-STIM solution, and when a phase collapses the two switches
  around it are swapped and the problem solved again;
- ``on_off_smooth``: the same one onset and one offset per muscle as parameters, on one fixed mesh,
  each switch a logistic step of a few degrees (SPEC 4.2's alternative).  No order: switches may
  cross or coincide.  Used for the model without activation dynamics, where the phases' order
  could not follow the switches; checked with hard switches by re-simulation.

Variables are order one: normalised calcium gamma/c, l_CE/l_opt, v_CE in l_opt/s, forces in F_max.
Muscle dynamics are implicit (CE velocity a decision variable, force equilibrium a constraint).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
from scipy import linalg, sparse
from scipy.integrate import solve_ivp

from ocp import Free, IpoptSolver, OptimalControlProblem
from ocp.compiled import compiled
from .van_soest_casius import VanSoestCasiusModel, build_model, reference_foot_angle

# a first guess of who is on where (crank deg): extensors in the downstroke, flexors in the upstroke;
# only the seed of the first, free-STIM solve
GUESS_PATTERN_DEG = {"GLU": (0, 150), "HAM": (30, 200), "RF": (280, 80), "VAS": (320, 120),
                     "GAS": (40, 200), "SOL": (20, 170), "TA": (240, 20), "ILI": (190, 330)}


# the cadences [rpm] the cold chain (solve_cold, from GUESS_PATTERN_DEG) is made for: at 120 and 150
# rpm it converged (150: 1275.0 W, the swept point 1274.9), at 90 a worse optimum (1153 W against
# 1179), at 60 and 180-240 it failed; elsewhere continue in cadence from a solved point
COLD_START_RPM = (120.0, 150.0)

# bounds of the reserve moment on the foot angle [N m]: the reference guess needs -292..74 N m
RESERVE_BOUND_NM = 400.0
# CVODES over one arc of the exact model, with or without its sensitivities (IsokineticSprint._cvodes_arc)
_CVODES_ARC_OPTIONS = {"abstol": 1e-10, "reltol": 1e-9, "max_num_steps": 200000}


@dataclass(frozen=True)
class SprintSettings:
    """Settings of one isokinetic sprint solve (defaults: van Soest & Casius where they apply)."""

    cadence_rpm: float = 120.0
    activation_dynamics: bool = True  # False: gamma = c STIM (the paper's second model)
    intervals: int = 60  # mesh intervals per cycle (split over the phases for on/off)
    scheme: str = "radau3"
    tol: float = 1e-6
    max_iter: int = 2000
    # IPOPT's max_wall_time [s] of every solve (None: none).  A safety net, not a budget: iteration
    # caps keep results the same on every machine, a wall-time cap does not; it bounds solves whose
    # iterations turn pathologically slow (a free-STIM-route on/off solve at 240 rpm ran at >1 s an
    # iteration, 0.04 s being usual, for over 11 min)
    max_wall_time_s: float | None = None
    passive_joint_moments: bool = False  # van Soest & Casius had none beyond the muscles' PEE
    legs: int = 2  # power reported for two legs (left-right symmetry), as in the paper
    power_scale_W: float = 500.0  # order of the objective, for scaling only
    swap_rounds: int = 1  # order updates after collapsed on/off phases
    # an order update is solved only if exchanging the switches of a collapsed phase gains at least
    # this much mean power [W, all legs] per crank degree the phase opens, to first order (the
    # exchanges tried: 0.03-0.04 W/deg at 120-150 rpm, which gained 0.02-0.07 W once solved)
    order_update_min_gain_W_per_deg: float = 0.01
    # [1/(N m)^2] penalty of the foot reserve moment in the first free-STIM stage, which starts at the
    # reserve that makes the reference guess obey the foot's dynamics (_consistent_reserve).  At 120
    # rpm, 30 intervals, from four starts 1e-10..2e-8 apart: 1e-1 took 99-127 + 32-37 iterations in
    # the two stages, 1e-2 72-106 + 68-101, 1e-3 124-163 + 56-708 (from a zero reserve, 1e-3 ended
    # Infeasible_Problem_Detected from one of three such starts, one of four with a monotone barrier)
    reserve_weight: float = 1e-1
    # mesh intervals of the cold chain (free STIM from the reference guess, on/off from it, the order
    # update); its on/off optimum is then solved again on ``intervals`` split in proportion to its
    # phases (remesh_on_off, two stages).  None: the cold chain on ``intervals``.  At 120 rpm, 30:
    # the same on/off optimum (1294.688 W) from four starts in 26-38 s; on 60 intervals the chain
    # took 108-137 s and its paths were chaotic (another optimum, or a failure, after a 1e-10 change
    # of the start).  20 intervals: stage 1 ran out of 2000 iterations
    cold_intervals: int | None = 30
    stim_regularisation: float = 1e-3  # weight (x power scale) of the quadratic STIM cost of free STIM
    # model without activation dynamics: Hatze's m raised by these factors before gamma = STIM
    # (at 120 rpm: each step converged up to x 16, 1501 W; x 32, or gamma = STIM from x 16, did not)
    hatze_rate_factors: tuple = (2.0, 4.0, 8.0, 16.0)
    # continued on/off: phases shorter than this fraction of the cycle keep their length (see
    # build_on_off's ``frozen``); None frees them all
    collapsed_phase_tol: float | None = 1e-4
    max_reach: float = 0.98  # hip-ankle distance / (thigh + shank); active in the 120 rpm free optimum
    # (lower, upper) bound of the CE velocity [l_opt/s]; None: (-12.5, 25) without the force-velocity
    # tails, (-20, 2000) with them (needed where STIM acts on q): q jumps at a switch-on, and a
    # muscle with a slack SEE then shortens at -b_rel/a_rel = -12.7 l_opt/s at once; a switch-off
    # drops q towards q0 and the stretched SEE recoils through the CE at up to ~1000 l_opt/s
    ce_velocity_bounds: tuple | None = None
    # scale of the CE velocity variable [l_opt/s]; None: 5, or 50 where STIM acts on q (no activation
    # dynamics: an off muscle at q0 recoils at up to ~1000 l_opt/s).  With 5 there, the step 120 ->
    # 120.5 rpm stalled at a dual infeasibility of 6e-6 in v_CE (400 iterations); with 50 it converged
    ce_velocity_scale: float | None = None
    # linear tails of the van Soest force-velocity curve (VanSoestMuscles.ce_force; SPEC 3: the
    # eccentric branch is "continued linearly"); None: on only where STIM acts on q.  On for both
    # models: the re-simulation's explicit model always had the eccentric line, and without it in
    # the NLP IPOPT's iterates ran SOL's v_CE into its 25 l_opt/s bound on the flat hyperbola at
    # 193-195 rpm (400 iterations; with the tails 61).  340-530 of the 1440 v_CE nodes of each
    # standard optimum lie on a tail (inactive muscles stretched fast; force_velocity_tail_nodes)
    force_velocity_tails: bool | None = True
    # smooth on/off (build_smooth_on_off): crank angle [deg] over which a switch rises 10-90 %; at
    # 120 rpm the Hatze-rate step m x 2 -> x 4 converged with 5 deg and failed with 2.5 (a switch
    # then falls between two collocation nodes, ~2 deg apart, and the power ripples with its angle)
    smooth_rise_deg: float = 5.0
    # initial barrier of the free-STIM bound, which starts at the on/off optimum (bang-bang STIM on
    # its bounds); iterations with 1e-5 -> 1e-6, same bound within 3 mW: 83 -> 62 at 120 rpm (cold
    # path; 164 -> 56 from a lifted-times on/off), 319 -> 305 (80 rpm), 78 -> 39 (160), 111 -> 111
    # (200), 23 -> 30 (240); without activation dynamics 561 -> 589 (100 rpm)
    bound_mu_init: float = 1e-6
    # barrier of the cold free-STIM stages from the reference guess: "adaptive" or "monotone"
    # (from mu = 1e-3).  On the 60-interval cold chain with a zero reserve start, the adaptive one
    # drove mu to ~1e3 on its way and a 1e-10 relative change of the start turned its 298
    # iterations into 1101 or a failure; monotone converged from five such starts.  On 30 intervals
    # the adaptive one from the consistent reserve reached the same optimum from four of four such
    # starts (monotone from a zero reserve: three of four, the fourth Infeasible_Problem_Detected)
    cold_mu_strategy: str = "adaptive"
    # Jacobian and Hessian assembled node by node (ocp.hessian; same values to 1e-13, 2-6x cheaper
    # per evaluation in MX, SX builds 0.2 s instead of 5.5) for every solve
    assembled_derivatives: bool = True
    # their node functions compiled to C (ocp.compiled: gcc, cached on disk; the first solve of a
    # model compiles, ~10 s)
    compiled_derivatives: bool = True
    # MUMPS's permuting scaling in warm-started continuation steps, free-STIM bounds, the held stage
    # of re-meshing and the cold chain's on/off (IPOPT's mumps_permuting_scaling: 0 none, 7
    # automatic; None: IPOPT's default, 7)
    mumps_permuting_scaling: int | None = 0
    # IPOPT's second-order corrections (max_soc; None: IPOPT's default, 4) in the free-STIM bounds.
    # From the 38 committed points (2026-12-19): without them 38 bounds converged in 600 iterations
    # against 36, in 282 s against 327 s.  (Off in the walk steps too, 102 of 108 steps of -5/+5/+10
    # rpm converged against 77, in 216 s against 503 s, and a sweep from scratch took 628 s instead
    # of ~1300 s; but its walks, no longer failing, followed the lower branches: -5..-14 % at 170-240
    # rpm (standard), -3..-10 % at 130-240 rpm without activation dynamics.  Not taken.)
    bound_second_order_corrections: int | None = 0
    # ... and in both stages of a re-mesh (rebalance, mesh refinement and doubling, the cold chain's
    # re-mesh onto ``intervals``).  The mesh doubling of the 38 committed points (2026-12-20) ran out
    # of 1500 iterations at 7 (no-act 70-150 rpm: the freed stage cycled with a period of 8 iterations
    # between second-order-corrected steps, 1e-2 infeasible, for 1400 of them; without the
    # corrections no-act 120 rpm converged in 29) and failed the held stage at 2 (no-act 100, 190)
    remesh_second_order_corrections: int | None = 0
    # the freed stage of a re-mesh within a trust region: each freed phase duration bounded to
    # +- this crank angle [deg] of where it starts (Phase.bound_duration, the same NLP), the region
    # doubled and recentred while a duration ends on its edge (within 5 % of its width), at most
    # ``remesh_box_rounds`` times, then unbounded.  A solution inside the region is a local optimum
    # of the freed problem.  Unbounded, the freed stage of standard 200-230 rpm left its start (an
    # optimum of the held stage, 1e-9 infeasible) for 1500 iterations of excursions to 60 %
    # infeasibility; within +- 2 deg it converged in 27-172.  None: unbounded at once
    remesh_duration_box_deg: float | None = 2.0
    remesh_box_rounds: int = 4

    def __post_init__(self):
        if not (np.isfinite(self.cadence_rpm) and self.cadence_rpm > 0):
            raise ValueError(f"cadence must be > 0 rpm, got {self.cadence_rpm}.")
        if self.cold_mu_strategy not in ("adaptive", "monotone"):
            raise ValueError(f"cold_mu_strategy must be 'adaptive' or 'monotone', got {self.cold_mu_strategy!r}.")
        if self.max_wall_time_s is not None and not self.max_wall_time_s > 0:
            raise ValueError(f"max_wall_time_s must be > 0 [s] or None, got {self.max_wall_time_s}.")
        if self.intervals < 16:
            raise ValueError(f"intervals must be >= 16 (one per on/off phase), got {self.intervals}.")
        if self.bound_second_order_corrections is not None and not (
                isinstance(self.bound_second_order_corrections, int) and self.bound_second_order_corrections >= 0):
            raise ValueError("bound_second_order_corrections must be a whole number >= 0 or None (IPOPT's default), "
                             f"got {self.bound_second_order_corrections!r}.")
        if self.remesh_second_order_corrections is not None and not (
                isinstance(self.remesh_second_order_corrections, int) and self.remesh_second_order_corrections >= 0):
            raise ValueError("remesh_second_order_corrections must be a whole number >= 0 or None (IPOPT's default), "
                             f"got {self.remesh_second_order_corrections!r}.")
        if self.remesh_duration_box_deg is not None and not self.remesh_duration_box_deg > 0:
            raise ValueError(f"remesh_duration_box_deg must be > 0 [deg] or None, got {self.remesh_duration_box_deg}.")
        if not (isinstance(self.remesh_box_rounds, int) and self.remesh_box_rounds >= 1):
            raise ValueError(f"remesh_box_rounds must be a whole number >= 1, got {self.remesh_box_rounds!r}.")
        if self.cold_intervals is not None and self.cold_intervals < 16:
            raise ValueError(f"cold_intervals must be >= 16 (one per on/off phase) or None, got {self.cold_intervals}.")

    @property
    def linear_tails(self):
        """Whether the force-velocity curve has its linear tails (``force_velocity_tails`` resolved)."""
        return not self.activation_dynamics if self.force_velocity_tails is None else bool(self.force_velocity_tails)

    @property
    def period(self):
        return 60.0 / self.cadence_rpm

    @property
    def crank_speed(self):  # [rad/s]
        return 2 * math.pi * self.cadence_rpm / 60.0


class IsokineticSprint:
    """Builds and solves the free-STIM and on/off problems at one cadence."""

    def __init__(self, settings: SprintSettings | None = None, model: VanSoestCasiusModel | None = None):
        self.settings = s = settings or SprintSettings()
        self.model = model or build_model(passive_joint_moments=s.passive_joint_moments)
        self.n = len(self.model.names)
        self.period = s.period
        self.omega = s.crank_speed
        # fixed-time free-STIM problems as one SX graph (fast evaluation; from the reference guess the
        # MX form of the same NLP ran into 2000 iterations where SX converged in ~100); the on/off
        # problems, whose free phase durations couple every node, as MX (cheap to build)
        fast = s.assembled_derivatives
        comp = fast and s.compiled_derivatives
        capped = {} if s.max_wall_time_s is None else {"max_wall_time": float(s.max_wall_time_s)}
        cold = ({"mu_strategy": "monotone", "options": {"mu_init": 1e-3, **capped}} if s.cold_mu_strategy == "monotone"
                else {"options": capped})
        self.solver = IpoptSolver(tol=s.tol, max_iter=s.max_iter, symbolic="SX", assembled=fast, compiled=comp, **cold)
        # solves that start at an optimum: a small monotone barrier and no push away from the
        # bounds keep IPOPT there (the adaptive update jumped to mu ~ 0.5 and lost it)
        seeded = dict(tol=s.tol, max_iter=s.max_iter, mu_strategy="monotone",
                      options={"mu_init": 1e-5, "bound_push": 1e-9, "bound_frac": 1e-9, **capped})
        self._seeded_options = seeded
        self.seeded_solver = IpoptSolver(symbolic="MX", assembled=fast, compiled=comp, **seeded)
        # continuation steps that also start from the neighbour's multipliers (same NLP layout):
        # 107.5 -> 106.25 rpm took 43 iterations instead of 305
        warm = {"warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9, "warm_start_mult_bound_push": 1e-9,
                "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9}
        # continuation steps without MUMPS's permuting scaling (MC64): over 46 walk steps from stored
        # points, 38 converged against 36 with it, in half the time (its failures took 10-17 s, the
        # default's up to 160 s); SprintSettings.mumps_permuting_scaling
        steps = {} if s.mumps_permuting_scaling is None else {"mumps_permuting_scaling": s.mumps_permuting_scaling}
        self.warm_solver = IpoptSolver(symbolic="MX", warm_start=True, assembled=fast, compiled=comp,
                                       **dict(seeded, options={**seeded["options"], **warm, **steps}))
        self.seeded_free_solver = IpoptSolver(symbolic="SX", assembled=fast, compiled=comp, **seeded)
        # seeded, without MUMPS's permuting scaling (the free-STIM route's on/off: at 220 rpm, from the
        # same free optimum, 25 iterations on 30 intervals where the default scaling ran out of 600)
        self.seeded_unscaled_solver = IpoptSolver(symbolic="MX", assembled=fast, compiled=comp,
                                                  **dict(seeded, options={**seeded["options"], **steps}))
        # the held stage of a re-mesh too: the test suite's mesh doubling of the cold 120 rpm optimum
        # took 191 iterations in 97 s with the permuting scaling, 161 in 13 s without; its freed stage
        # starts from the held one's multipliers
        rsoc = ({} if s.remesh_second_order_corrections is None
                else {"max_soc": s.remesh_second_order_corrections})
        self.remesh_solver = IpoptSolver(symbolic="MX", assembled=fast, compiled=comp,
                                         **dict(seeded, options={**seeded["options"], **steps, **rsoc}))
        self.remesh_warm_solver = IpoptSolver(symbolic="MX", warm_start=True, assembled=fast, compiled=comp,
                                              **dict(seeded, options={**seeded["options"], **warm, **steps, **rsoc}))
        # the free-STIM bounds too: from 11 stored points without activation dynamics 8 converged in
        # 600 iterations against 4, in 110 s against 151 s; two standard points: the same bounds
        soc = {} if s.bound_second_order_corrections is None else {"max_soc": s.bound_second_order_corrections}
        self.bound_solver = IpoptSolver(symbolic="MX", assembled=fast, compiled=comp,
                                        **dict(seeded, options={**seeded["options"], "mu_init": s.bound_mu_init,
                                                                **steps, **soc}))
        self.warm_free_solver = IpoptSolver(symbolic="SX", warm_start=True, assembled=fast, compiled=comp,
                                            **dict(seeded, options={**seeded["options"], **warm}))
        # smooth on/off: the steps of the Hatze-rate homotopy (m a constant) are one NLP, built
        # once (SX builds 5.7-6.7 s at 120 rpm, its structure key 1.3-1.5 s)
        self.smooth_solver = IpoptSolver(symbolic="SX", assembled=fast, compiled=comp, share=True, **seeded)
        self.smooth_warm_solver = IpoptSolver(symbolic="SX", warm_start=True, assembled=fast, compiled=comp, share=True,
                                              **dict(seeded, options={**seeded["options"], **warm}))
        # STIM acting on q directly (q jumps to q0 at a switch-off): both force-velocity tails linear
        self.linear_tails = s.linear_tails
        self._functions = self._build_functions()
        self._forward = None  # _forward_functions
        self._cvodes_arcs = {}  # _cvodes_arc, by the number of sensitivity states

    # ------------------------------------------------------------------ model as CasADi Functions
    def _leg_terms(self, t, phi, w, lce_rel, smooth, reserve=0.0, omega=None):
        """Crank kinematics, muscle forces and the foot's acceleration at (t, foot angle, foot
        velocity, l_CE/l_opt); ``smooth`` selects the collocation or the exact SEE/PEE forms.
        ``omega``: crank speed [rad/s] (a symbol in the NLP's node functions; default this cadence's)."""
        mdl = self.model
        leg, mus = mdl.leg, mdl.muscles
        omega = self.omega if omega is None else omega
        th = omega * t
        r = leg.bike.crank_length_m
        p = r * ca.vertcat(ca.sin(th), ca.cos(th))
        pd = r * omega * ca.vertcat(ca.cos(th), -ca.sin(th))
        pdd = -omega ** 2 * p
        q, qd = ca.vertcat(p, phi), ca.vertcat(pd, w)
        lmt = mdl.mtc_lengths(q)
        lopt, fmax = ca.DM(mus.optimal_fiber_length), ca.DM(mus.max_isometric_force)
        see = mus.see_force(lmt - lce_rel * lopt, smooth=smooth)  # F / F_max
        force = see * fmax
        Jl = mdl.mtc_length_jacobian(q)
        Q = -ca.mtimes(Jl.T, force) + leg.generalised_forces(leg.passive_moments(q, qd), q)
        lhs0 = leg.inverse_dynamics(q, qd, ca.vertcat(pdd, 0))
        M = leg.mass_matrix(q)
        alpha = (Q[2] + reserve - lhs0[2]) / M[2, 2]
        f_on_leg = lhs0[0:2] + M[0:2, 2] * alpha - Q[0:2]  # force of the crank on the foot [N]
        return dict(q=q, qd=qd, pdd=pdd, th=th, pd=pd, lmt=lmt, see=see, force=force, Jl=Jl, alpha=alpha,
                    f_pedal=-f_on_leg, crank_power=ca.dot(f_on_leg, -pd))

    def _build_functions(self):
        mdl, n = self.model, self.n
        leg, mus = mdl.leg, mdl.muscles
        hatze = mus.activation_dynamics
        lopt = ca.DM(mus.optimal_fiber_length)
        t = ca.SX.sym("t")
        phi, w = ca.SX.sym("foot_angle"), ca.SX.sym("foot_velocity")
        lce = ca.SX.sym("lce_rel", n)
        v = ca.SX.sym("v_ce", n)  # [l_opt/s]
        g = ca.SX.sym("gamma_rel", n)  # gamma / c
        tau_r = ca.SX.sym("reserve")  # [N m] on the foot angle: a continuation aid, zero in every result
        # the NLP's terms take the crank speed as an input (a problem constant): every cadence then
        # has the same node functions, compiled once (ocp.compiled)
        om = ca.SX.sym("crank_speed")  # [rad/s]
        alpha_reserve = self._leg_terms(t, phi, w, lce, smooth=True, reserve=tau_r, omega=om)["alpha"]
        k_nlp = self._leg_terms(t, phi, w, lce, smooth=True, omega=om)
        k = self._leg_terms(t, phi, w, lce, smooth=True)
        th, q, qd = k["th"], k["q"], k["qd"]
        qa = hatze.active_state(hatze.c * g, lce)
        line = self.linear_tails
        ce_pe = mus.ce_force(qa, lce, v, smooth=True, linear_tails=line) + mus.pee_force(lce * lopt, smooth=True)
        # free STIM without activation dynamics: the drive u (HatzeActivation.active_state_of_drive)
        # in the place of gamma/c
        q_drive = hatze.active_state_of_drive(g, lce)
        ce_pe_drive = (mus.ce_force(q_drive, lce, v, smooth=True, linear_tails=line)
                       + mus.pee_force(lce * lopt, smooth=True))
        lmt_dot = ca.mtimes(k["Jl"], qd)
        passive_power = ca.dot(leg.passive_moments(q, qd), leg.joint_velocities(q, qd))
        E = leg.energy(q, qd)[0]
        Edot = leg.energy_rate(q, qd, ca.vertcat(k["pdd"], k["alpha"]))
        L = leg.segments.upper_leg.length_m + leg.segments.lower_leg.length_m
        t_hat = ca.vertcat(ca.cos(th), -ca.sin(th))
        r_hat = ca.vertcat(ca.sin(th), ca.cos(th))
        inputs = [t, phi, w, lce, v, g]
        names = ["t", "foot_angle", "foot_velocity", "lce_rel", "v_ce", "gamma_rel"]
        F = {
            # the NLP's: the crank speed [rad/s] is their last input
            "nlp_foot_acceleration": ca.Function("foot_acceleration", inputs + [tau_r, om], [alpha_reserve],
                                                 names + ["reserve", "crank_speed"], ["alpha"]),
            "nlp_equilibrium": ca.Function("equilibrium", inputs + [om], [ce_pe - k_nlp["see"]],
                                           names + ["crank_speed"], ["residual"]),
            "nlp_equilibrium_drive": ca.Function("equilibrium_drive", inputs + [om], [ce_pe_drive - k_nlp["see"]],
                                                 names[:-1] + ["drive", "crank_speed"], ["residual"]),
            "nlp_crank_power": ca.Function("crank_power", inputs + [om], [k_nlp["crank_power"]],
                                           names + ["crank_speed"], ["P"]),
            "nlp_reach": ca.Function("reach", [t, phi, om], [leg.hip_ankle_distance(k_nlp["q"]) / L]),
            "outputs": ca.Function("outputs", inputs,
                                   [k["crank_power"], ca.dot(k["f_pedal"], t_hat), ca.dot(k["f_pedal"], r_hat),
                                    k["force"], -k["force"] * lmt_dot, passive_power, Edot, E, k["lmt"], qa,
                                    leg.joint_angles(q), lmt_dot],
                                   names, ["crank_power", "tangential_force", "radial_force", "muscle_force",
                                           "mtc_power", "passive_power", "energy_rate", "energy", "mtc_length",
                                           "active_state", "joint_angles", "mtc_velocity"]),
        }
        # explicit forward dynamics of the exact (unsmoothed) model, x = (phi, w, l_CE [m], gamma/c)
        x = ca.SX.sym("x", 2 + 2 * n)
        stim = ca.SX.sym("stim", n)
        lce_m, g_x = x[2:2 + n], x[2 + n:]
        # (the crank speed an input, as in the NLP's: one compiled function for every cadence)
        kx = self._leg_terms(t, x[0], x[1], lce_m / lopt, smooth=False, omega=om)
        g_eff = g_x if self.settings.activation_dynamics else stim
        q_x = hatze.active_state(hatze.c * g_eff, lce_m / lopt)
        f_ce = kx["see"] - mus.pee_force(lce_m)
        v_exact = mus.ce_velocity(q_x, lce_m / lopt, f_ce, linear_tails=line) * lopt
        dg = hatze.m * (stim - g_x) if self.settings.activation_dynamics else 0 * g_x
        xdot = ca.vertcat(x[1], kx["alpha"], v_exact, dg)
        # at this cadence (guesses, checks)
        F["foot_acceleration"] = ca.Function("foot_acceleration", inputs + [tau_r],
                                             [F["nlp_foot_acceleration"](*inputs, tau_r, self.omega)],
                                             names + ["reserve"], ["alpha"])
        F["equilibrium"] = ca.Function("equilibrium", inputs, [F["nlp_equilibrium"](*inputs, self.omega)], names,
                                       ["residual"])
        F["forward"] = ca.Function("forward", [t, x, stim, om], [xdot, kx["crank_power"]])
        F["forward_jac"] = ca.Function("forward_jac", [t, x, stim, om], [ca.jacobian(xdot, x)])
        return F

    # ------------------------------------------------------------------ problem pieces
    def _declare(self, ph, stim, guess=None, reserve=None, drive=False):
        """Variables, dynamics and constraints of one phase; returns its crank-power integrand.
        ``reserve``: a reserve moment [N m] on the foot angle (continuation stage only).  ``drive``:
        ``stim`` is the drive u of the model without activation dynamics (:meth:`_stim_control`)."""
        s, n, F = self.settings, self.n, self._functions
        guess = guess or {}
        phi = ph.state("foot_angle", math.radians(60), math.radians(250), guess=guess.get("foot_angle"))
        w = ph.state("foot_velocity", -80.0, 80.0, scale=10.0, guess=guess.get("foot_velocity"))
        lce = ph.state("lce_rel", 0.3, 1.9, size=n, guess=guess.get("lce_rel"))
        v_lo, v_up = s.ce_velocity_bounds or ((-20.0, 2000.0) if self.linear_tails else (-12.5, 25.0))
        v_scale = s.ce_velocity_scale or (5.0 if s.activation_dynamics else 50.0)
        v = ph.algebraic("v_ce", v_lo, v_up, size=n, scale=v_scale, guess=guess.get("v_ce"))
        ocp = ph.problem
        if not hasattr(ocp, "sprint_crank_speed"):  # [rad/s], one constant of the problem
            ocp.sprint_crank_speed = ocp.constant("crank_speed", self.omega)
        om = ocp.sprint_crank_speed
        if s.activation_dynamics:
            g = ph.state("gamma_rel", 0.0, 1.0, size=n, guess=guess.get("gamma_rel"))
            # Hatze's rate constant m [1/s] a problem constant, as the crank speed: the steps of the
            # Hatze-rate homotopy then share one node function (one compile instead of one per m,
            # ~10 s each with an empty cache)
            if not hasattr(ocp, "sprint_hatze_m"):
                ocp.sprint_hatze_m = ocp.constant("hatze_m", self.model.muscles.activation_dynamics.m)
            ph.dynamics([(g, ocp.sprint_hatze_m * (stim - g))])
        else:
            g = stim
        args = (ph.time, phi, w, lce, v, g)
        ph.dynamics([(phi, w), (w, F["nlp_foot_acceleration"](*args, 0.0 if reserve is None else reserve, om)),
                     (lce, v)])
        ph.path_constraint(F["nlp_equilibrium_drive" if drive else "nlp_equilibrium"](*args, om))
        # knee never straighter than ~20 deg: near full extension the inverse kinematics' derivatives
        # blow up (d acos/dx at x -> 1) and IPOPT's steps with them
        ph.path_constraint(F["nlp_reach"](ph.time, phi, om), lower=0.3, upper=s.max_reach)
        return F["nlp_crank_power"](*args, om)

    def build_free(self, guess=None, intervals=None, reserve_weight=None):
        """Free STIM.  ``reserve_weight`` [1/(N m)^2]: add a penalised reserve moment on the foot angle
        (the first stage of the continuation: the reference guess does not satisfy the foot's
        dynamics, the reserve makes it feasible; the second stage removes it)."""
        P = self.period
        tag = "_reserve" if reserve_weight else ""
        ocp = OptimalControlProblem(f"sprint_free{tag}_{self.settings.cadence_rpm:g}rpm")
        ph = ocp.add_phase(P, intervals or self.settings.intervals, self.settings.scheme, name="cycle")
        stim, drive = self._stim_control(ph, guess or {}, 0.5)
        reserve = (ph.control("foot_reserve", -RESERVE_BOUND_NM, RESERVE_BOUND_NM, scale=10.0,
                              guess=(guess or {}).get("foot_reserve", 0.0)) if reserve_weight else None)
        power = self._declare(ph, stim, guess, reserve, drive=drive)
        ocp.periodic()
        if reserve_weight:
            ocp.reserve_cost = reserve_weight * ph.integral(reserve ** 2) / P
        # a tiny quadratic STIM (or drive) cost makes the Hessian definite in it (the bang-bang
        # optimum has singular arcs otherwise); its share of the objective is reported by the solution
        reg = self.settings.stim_regularisation * ph.integral(ca.sumsqr(stim)) / P
        ocp.sprint_power = ph.integral(power) / P
        cost = reg + (ocp.reserve_cost if reserve_weight else 0)
        ocp.maximize(ocp.sprint_power - cost * self.settings.power_scale_W, scale=self.settings.power_scale_W)
        return ocp

    def _stim_control(self, ph, guess, default):
        """(control, is_drive) of a free-STIM phase: STIM in [0, 1], or for the model without
        activation dynamics the drive u in [0, u_max] (HatzeActivation.drive_of_stim: the same
        control, one-to-one, in which q is not flat; guess["stim"] mapped, or guess["drive"]).  At
        170 rpm the bound from the on/off optimum ran out of 600 iterations in STIM and converged
        in 482 (8 s) in u, 0.44 % above the on/off power; free STIM from the reference guess at 120
        rpm, which had failed, converged in 624 + 290 iterations."""
        g = guess.get("stim", default)
        if self.settings.activation_dynamics:
            return ph.control("stim", 0.0, 1.0, size=self.n, piecewise_constant=True, guess=g), False
        hatze = self.model.muscles.activation_dynamics
        if "drive" in guess:
            u = guess["drive"]
        elif callable(g):
            u = (lambda f: lambda t: hatze.drive_of_stim(np.clip(np.asarray(f(t), float), 0.0, 1.0)))(g)
        else:
            u = hatze.drive_of_stim(np.clip(np.asarray(g, float), 0.0, 1.0))
        return ph.control("drive", 0.0, hatze.max_drive(), size=self.n, piecewise_constant=True, guess=u), True

    def build_on_off(self, events, guess=None, intervals=None, layout=None, frozen=(), duration_scales=None):
        """``events``: list of (time [s], muscle index, +1 on / -1 off), sorted, within one period
        starting at the first event.  Phase k runs from event k to event k+1 (the last to the
        first + period) with the pattern that holds between them.  ``layout``: (durations [s],
        mesh intervals) per phase to guess and mesh them as a neighbour's optimum did (default:
        the event spacing, each phase widened to >= 1 % of the cycle, intervals in proportion).
        ``frozen``: indices of phases whose duration stays at its layout value (collapsed phases:
        free, their zero-length bound leaves IPOPT a degenerate problem).  ``duration_scales``: [s]
        per phase, of its NLP duration variable (default: its guess, at least 1e-3 s)."""
        P, n = self.period, self.n
        N = intervals or self.settings.intervals
        t0 = events[0][0]
        ocp = OptimalControlProblem(f"sprint_onoff_{self.settings.cadence_rpm:g}rpm",
                                    start_time=Free(t0 - 0.5 * P, t0 + 0.5 * P, t0))
        patterns = pattern_of_phases(events, n)
        if layout is None:
            d_guess = self._phase_durations_guess(events)
            counts = mesh_split(d_guess, N)
        else:
            d_guess = np.maximum(np.asarray(layout[0], float), 0.0)
            d_guess = d_guess * (P / d_guess.sum())
            counts = np.asarray(layout[1], int)
        total = 0
        phases = []
        scales = [None] * len(patterns) if duration_scales is None else [float(v) for v in duration_scales]
        for k, (pat, d, cnt) in enumerate(zip(patterns, d_guess, counts)):
            duration = (Free(float(d), float(d), float(d), scales[k]) if k in frozen
                        else Free(0.0, P, float(d), scales[k]))
            ph = ocp.add_phase(duration, int(cnt), self.settings.scheme, name=f"p{k}")
            # the pattern a value of the phase, not part of its expressions: all phases (and all
            # cadences) share one node function
            total = total + ph.integral(self._declare(ph, ph.constant("stim", pat), guess))
            phases.append(ph)
        # the period a constant, as the crank speed: walk steps of one layout then share one NLP
        period = ocp.constant("period", P)
        ocp.constraint((sum(ph.duration for ph in phases) - period) / period)
        ocp.periodic()
        ocp.sprint_power = total / period
        ocp.maximize(ocp.sprint_power, scale=self.settings.power_scale_W)
        ocp.sprint_events = list(events)
        ocp.sprint_frozen = tuple(frozen)
        ocp.sprint_phase_guess = (t0 + np.concatenate([[0.0], np.cumsum(d_guess)[:-1]]), d_guess)
        return ocp

    def build_smooth_on_off(self, on_off_deg, rise_deg=None, intervals=None, guess=None):
        """On/off with smooth switches on one fixed mesh (SPEC 4.2's alternative to phases): STIM_i
        is a periodic box of crank angle, one onset and one on-duration per muscle (parameters [rad]),
        its edges logistic steps rising 10-90 % over ``rise_deg`` (default
        ``settings.smooth_rise_deg``; a constant: steepness continuation without a rebuild).  No switch order: switches of different muscles may cross
        or coincide.  Its result must be checked with hard switches (:meth:`forward_power`).
        ``on_off_deg``: {muscle: (onset, offset)} crank deg, the parameters' guess; each onset may
        move by up to half a cycle from it."""
        P, n = self.period, self.n
        names = self.model.names
        missing = [m for m in names if m not in on_off_deg]
        if missing:
            raise ValueError(f"on_off_deg has no (onset, offset) for {missing}; give one per muscle of {names}.")
        on0 = np.radians([float(on_off_deg[m][0]) for m in names])
        dur0 = np.mod(np.radians([float(on_off_deg[m][1]) for m in names]) - on0, 2 * np.pi)
        on0 = np.mod(on0, 2 * np.pi)
        rise_deg = self.settings.smooth_rise_deg if rise_deg is None else rise_deg
        ocp = OptimalControlProblem(f"sprint_smooth_onoff_{self.settings.cadence_rpm:g}rpm")
        ph = ocp.add_phase(P, intervals or self.settings.intervals, self.settings.scheme, name="cycle")
        onset = ocp.parameter("onset", on0 - np.pi, on0 + np.pi, size=n, guess=on0)
        duration = ocp.parameter("on_duration", 0.0, 2 * np.pi, size=n, guess=dur0)
        rise = ocp.constant("stim_rise_rad", math.radians(rise_deg))
        # the crank angle from the problem's crank-speed constant (_declare): one node function
        # for every cadence, as with phases
        ocp.sprint_crank_speed = ocp.constant("crank_speed", self.omega)
        stim = smooth_on(ocp.sprint_crank_speed * ph.time, onset, duration, rise)
        power = self._declare(ph, stim, guess)
        ocp.periodic()
        ocp.sprint_power = ph.integral(power) / P
        ocp.maximize(ocp.sprint_power, scale=self.settings.power_scale_W)
        ocp.sprint_stim = stim
        return ocp

    def solve_smooth_on_off(self, source, rise_deg=None, simulate=False):
        """Smooth on/off seeded by an on/off optimum (``source``: SprintSolution or StoredOnOff, either
        formulation, any cadence): its crank angles, and its states at the same crank angles.  A
        smooth source of the same layout also lends its multipliers (warm start).  ``simulate``: for
        a change of model, this model's muscles simulated along the source's foot motion
        (:meth:`simulated_guess`) instead of the source's muscle states (Hatze m x 2 -> x 4 at 120
        rpm: those start 0.37 infeasible and IPOPT crawled; simulated, 0.34 -> 1e-4 in 60 iterations)."""
        r, P = self.period / source.period, self.period
        ang = on_off_angles_of(source, self.model.names)
        declared = self.simulated_guess(ang, _foot_motion_of(source, r)) if simulate else None
        ocp = self.build_smooth_on_off(ang, rise_deg=rise_deg, guess=declared)
        guess = None if simulate else _CycleGuess(source.solution, ([0.0], [P]), P, time_scale=r)
        if is_smooth(source) and guess is not None:
            guess.parameters = {k: np.asarray(v, float) for k, v in source.solution.parameters.items()}
        lam = source.multipliers if is_smooth(source) and not simulate else None
        if lam is not None and self.smooth_warm_solver.accepts(ocp, lam):
            return self._solve(SMOOTH, ocp, guess=guess, solver=self.smooth_warm_solver, multipliers=lam)
        return self._solve(SMOOTH, ocp, guess=guess, solver=self.smooth_solver)

    def solve_on_off_from_smooth(self, smooth, durations_held_first=False):
        """On/off with phases (hard switches, exact) seeded by a smooth on/off optimum of this model
        (``smooth``: SprintSolution or StoredOnOff, any cadence): its switch order at its crank
        angles, and the muscles simulated under hard switches along its foot motion
        (:meth:`simulated_guess`).  Model without activation dynamics at 120 rpm: 1490.3 W against
        1488.9 W smooth, hard-switch re-simulation -0.01 % (smooth: -0.51 %), 581 iterations; from
        the smooth optimum's own states (1.05 infeasible at a switch) IPOPT fell into restoration.
        ``durations_held_first``: the phase durations first held at the smooth switches' spacing
        (:meth:`_held_then_freed`)."""
        r = self.period / smooth.period
        events = [(t * r, i, sign) for t, i, sign in smooth.solved_events()]
        declared = self.simulated_guess(on_off_angles_of(smooth, self.model.names), _foot_motion_of(smooth, r))
        ocp = self.build_on_off(events, guess=declared)
        ocp.lift_phase_times = False  # a rough start, as in solve_on_off
        if durations_held_first:
            held = self.build_on_off(events, guess=declared, frozen=tuple(range(len(ocp.phases))))
            held.lift_phase_times = False
            return self._held_then_freed(ocp, None, held=held)
        return self._solve("on_off", ocp, solver=self.seeded_solver)

    def _phase_durations_guess(self, events):
        """Phase durations [s] between the sorted events, each at least 1 % of the cycle (a phase
        of zero length has no direction to grow in), rescaled to sum to the period."""
        P = self.period
        times = [e[0] for e in events] + [events[0][0] + P]
        d = np.maximum(np.maximum(np.diff(times), 0.0), 0.01 * P)
        return d * (P / d.sum())

    def build_free_bound(self, on_off: "SprintSolution"):
        """Free STIM on the mesh of an on/off optimum (its phases, fixed), without the STIM cost, its
        mean power held to at least the on/off power: the on/off optimum is a feasible point of this
        problem, so its optimum seeded by it is an upper bound of the on/off power (a free-STIM solve
        on a uniform mesh is not: the switches fall between its mesh points)."""
        sol, P = on_off.solution, self.period
        patterns = pattern_of_phases(on_off.ocp.sprint_events, self.n)
        # collapsed phases have nothing to control
        kept = [k for k, ps in enumerate(sol.phases) if ps.duration > 1e-9 * P]
        ocp = self._free_bound_problem(sol.start_time, [(sol.phases[k].duration, sol.phases[k].phase.intervals,
                                                         patterns[k]) for k in kept], on_off.mean_power,
                                       names=[f"p{k}" for k in kept])
        ocp.sprint_kept_phases = kept
        return ocp

    def _free_bound_problem(self, start_time, phases, power_floor, guess=None, names=None):
        """Free STIM on fixed phases [(duration [s], intervals, STIM guess)] from ``start_time``, its
        mean power (one leg) at least ``power_floor`` [W]; ``names`` of the phases (default p0, p1...)."""
        P = self.period
        ocp = OptimalControlProblem(f"sprint_free_bound_{self.settings.cadence_rpm:g}rpm", start_time=start_time)
        total = 0
        for k, (duration, intervals, pattern) in enumerate(phases):
            ph = ocp.add_phase(duration, intervals, self.settings.scheme, name=names[k] if names else f"p{k}")
            stim, drive = self._stim_control(ph, {"stim": np.asarray(pattern, float)}, 0.5)
            total = total + ph.integral(self._declare(ph, stim, guess, drive=drive))
        ocp.periodic()
        ocp.sprint_power = total / P
        # no worse than its start: from the on/off optimum (feasible here) IPOPT's barrier path
        # ended 0.025-0.19 W below it at 210 rpm with mu_init 1e-6..1e-4 (a lower KKT point, no
        # bound); the global free optimum satisfies this, so the bound stays a bound
        scale = self.settings.power_scale_W
        ocp.constraint((ocp.sprint_power - power_floor) / scale * self.settings.legs, lower=0.0, upper=ca.inf)
        ocp.maximize(ocp.sprint_power, scale=scale)
        return ocp

    def solve_free_bound(self, on_off: "SprintSolution"):
        if on_off.kind == SMOOTH:
            # no phases to put the mesh on: free STIM on the same uniform mesh, seeded by the smooth
            # on/off's STIM; not a strict bound (the smooth STIM varies within an interval, so it is
            # not a feasible point of this problem), hence kind "free_uniform_mesh"
            sol = on_off.solution.phases[0]

            def stim(t):
                return np.clip(np.ravel(sol.sample(on_off.ocp.sprint_stim, grid=np.atleast_1d(t))[1]), 0.0, 1.0)
            ocp = self.build_free(guess={"stim": stim})
            capped = IpoptSolver(symbolic="SX", **dict(self._seeded_options, max_iter=min(300, self.settings.max_iter)))
            return self._solve("free_uniform_mesh", ocp, guess=on_off.solution, solver=capped)
        ocp = self.build_free_bound(on_off)
        # each phase seeded by the same phase of the on/off optimum, node for node: the start is then
        # that optimum, a feasible point (interpolated, each interval's last algebraic node took the
        # next polynomial: at 160 rpm without activation dynamics the start was 15 infeasible, now
        # 1e-8; that bound still runs out of its 600 iterations)
        return self._solve("free", ocp, guess=_SamePhases(on_off.solution, ocp.sprint_kept_phases),
                           solver=self.bound_solver)

    # ------------------------------------------------------------------ initial guess
    def reference_guess(self, pattern_deg=None, cycles=3):
        """Consistent states for a plausible pattern: the foot follows the reference profile and each
        muscle is simulated (exact model, scipy) along the muscle-tendon length that profile gives."""
        P, n = self.period, self.n
        lopt = self.model.muscles.optimal_fiber_length
        t_all, x_all, _ = self._driven_muscles(pattern_deg or GUESS_PATTERN_DEG, cycles)
        lce_rel = x_all[:n] / lopt[:, None]
        vce = np.gradient(lce_rel, t_all, axis=1)
        foot, foot_rate = self._reference_foot()
        stim_of = self._stim_of(pattern_deg or GUESS_PATTERN_DEG)

        def interp(arr):
            return lambda t: np.array([np.interp(np.mod(t, P), t_all, row) for row in np.atleast_2d(arr)]).ravel()

        guess = {"foot_angle": lambda t: float(foot(t)), "foot_velocity": lambda t: float(foot_rate(t)),
                 "lce_rel": interp(lce_rel), "v_ce": interp(vce), "stim": lambda t: stim_of(t)}
        if self.settings.activation_dynamics:
            guess["gamma_rel"] = interp(x_all[n:])
        guess["foot_reserve"] = self._consistent_reserve(guess)
        return guess

    def _consistent_reserve(self, guess, samples=720):
        """The reserve moment [N m] on the foot angle that makes ``guess``'s foot motion obey the
        leg's dynamics (the foot acceleration is affine in it), periodic in time, clipped to the
        reserve's bounds: with it the reserve stage starts on its dynamics instead of ~120 N m
        (rms) off them."""
        P, F = self.period, self._functions
        ts = np.linspace(0.0, P, samples, endpoint=False)
        h = 1e-6 * P
        args = [ca.DM(ts).T, ca.DM([guess["foot_angle"](t) for t in ts]).T,
                ca.DM([guess["foot_velocity"](t) for t in ts]).T]
        args += [ca.DM(np.column_stack([guess[k](t) for t in ts])) for k in ("lce_rel", "v_ce")]
        g = guess.get("gamma_rel", guess["stim"])
        args.append(ca.DM(np.column_stack([g(t) for t in ts])))
        acc = F["foot_acceleration"].map(samples)
        a0 = np.array(acc(*args, ca.DM.zeros(1, samples))).ravel()
        a1 = np.array(acc(*args, ca.DM.ones(1, samples))).ravel()
        target = np.array([(guess["foot_velocity"](t + h) - guess["foot_velocity"](t - h)) / (2 * h) for t in ts])
        need = np.clip((target - a0) / (a1 - a0), -RESERVE_BOUND_NM, RESERVE_BOUND_NM)
        return lambda t: float(np.interp(np.mod(t, P), ts, need, period=P))

    def _reference_foot(self):
        def foot(t):
            return reference_foot_angle(self.omega * t)

        def foot_rate(t, h=1e-5):
            return (foot(t + h) - foot(t - h)) / (2 * h)
        return foot, foot_rate

    def _stim_of(self, pattern_deg):
        P = self.period
        on = np.array([pattern_deg[m] for m in self.model.names], float) / 360.0 * P
        return lambda t: np.array([_on(t, a, b, P) for a, b in on])

    def _driven_muscles(self, pattern_deg, cycles, foot=None, dense_out=None):
        """The muscles (exact model, scipy LSODA) under a bang-bang pattern while the foot follows
        the reference profile (or ``foot``: foot angle, foot velocity as functions of time): (times,
        states (l_CE [m], gamma/c) over the last cycle, final state).  ``dense_out``: a list that
        receives (start, end, continuous solution) of each segment of the last cycle."""
        P, n, mus = self.period, self.n, self.model.muscles
        on = np.array([pattern_deg[m] for m in self.model.names], float) / 360.0 * P
        stim_of = self._stim_of(pattern_deg)
        lopt = mus.optimal_fiber_length
        pedal, lengths = self.model.leg.bike.pedal, self.model.mtc_lengths
        hatze = mus.activation_dynamics
        if foot is None:  # the reference profile: the cold chain starts here, kept as it was bit for bit
            foot = self._reference_foot()[0]

            def rhs(t, x):
                lce_m, gr = x[:n], x[n:]
                g_eff = gr if self.settings.activation_dynamics else stim_of(t)
                lmt = np.array(lengths(np.append(pedal(self.omega * t), foot(t)))).ravel()
                qa = hatze.active_state(hatze.c * g_eff, lce_m / lopt)
                f_ce = mus.see_force(lmt - lce_m) - mus.pee_force(lce_m)
                vce = mus.ce_velocity(qa, lce_m / lopt, f_ce, linear_tails=self.linear_tails) * lopt
                dg = hatze.m * (stim_of(t) - gr) if self.settings.activation_dynamics else 0 * gr
                return np.concatenate([vce, dg])

            def segment_rhs(stim):
                return rhs
        else:
            # a solution's foot motion: its MTC lengths sampled every 0.1 deg of crank angle and
            # interpolated (error ~2e-8 m), the muscles' equations as one CasADi Function with STIM
            # constant over each segment between switches; per step of the integrator the
            # solution's polynomials, the length function and the numpy forms had taken 5.1 s of
            # each Hatze-rate step's guess (1.8 s now)
            G = 3600
            grid = np.linspace(0.0, P, G + 1)
            q = np.vstack([pedal(self.omega * grid), _on_grid(foot[0], grid)])
            table = np.array(lengths(q))  # (muscles, G + 1): a CasADi Function maps over the columns
            F = self._driven_muscles_rhs()

            def lmt_at(t):
                s = np.mod(t, P) / P * G
                i = min(int(s), G - 1)
                w = s - i
                return table[:, i] * (1.0 - w) + table[:, i + 1] * w

            def segment_rhs(stim):
                return lambda t, x: np.array(F(x, stim, lmt_at(t))).ravel()

        edges = _switch_edges(on, P)
        x = np.concatenate([lopt * 1.0, np.full(n, 0.1)])
        ts, xs = [], []
        for c in range(cycles):
            for a, b in zip(edges[:-1], edges[1:]):
                last = c == cycles - 1
                sol = solve_ivp(segment_rhs(stim_of(0.5 * (a + b))), (a, b), x, method="LSODA", rtol=1e-6, atol=1e-9,
                                t_eval=np.linspace(a, b, max(3, int(200 * (b - a) / P))),
                                dense_output=last and dense_out is not None)
                x = sol.y[:, -1]
                if last:
                    ts.append(sol.t)
                    xs.append(sol.y)
                    if dense_out is not None:
                        dense_out.append((a, b, sol.sol))
        t_all, x_all = np.concatenate(ts), np.concatenate(xs, axis=1)
        keep = np.concatenate([[True], np.diff(t_all) > 1e-12])
        return t_all[keep], x_all[:, keep], x

    def _driven_muscles_rhs(self):
        """(x = (l_CE [m], gamma/c), STIM, l_MTC [m]) -> dx/dt of the muscles (exact model), as
        :meth:`_driven_muscles`'s right-hand side."""
        n, mus = self.n, self.model.muscles
        hatze, lopt = mus.activation_dynamics, ca.DM(mus.optimal_fiber_length)
        x, stim, lmt = ca.SX.sym("x", 2 * n), ca.SX.sym("stim", n), ca.SX.sym("lmt", n)
        lce_m, g = x[:n], x[n:]
        g_eff = g if self.settings.activation_dynamics else stim
        qa = hatze.active_state(hatze.c * g_eff, lce_m / lopt)
        f_ce = mus.see_force(lmt - lce_m) - mus.pee_force(lce_m)
        vce = mus.ce_velocity(qa, lce_m / lopt, f_ce, linear_tails=self.linear_tails) * lopt
        dg = hatze.m * (stim - g) if self.settings.activation_dynamics else ca.SX.zeros(n)
        return ca.Function("driven_muscles", [x, stim, lmt], [ca.vertcat(vce, dg)])

    # ------------------------------------------------------------------ forward simulation (exact model)
    def _forward_functions(self):
        """(dynamics with crank power, its Jacobian, both stacked: the Jacobian column by column) of the
        exact model for :meth:`integrate_exact` and :meth:`integrate_exact_sensitivity`, each of one
        packed input z = (t, x, STIM, crank speed) and one output, compiled to C where
        ``settings.compiled_derivatives`` (ocp.compiled; the same values).  A call from Python costs
        per argument: 100 us a call as four inputs and two outputs, 84 packed, 52 compiled; a
        re-simulation makes ~12,000 (2.6-3.9 s unpacked, 1.8-2.4 s packed and compiled, 120-200 rpm)."""
        if self._forward is None:
            F, J = self._functions["forward"], self._functions["forward_jac"]
            nx, n = F.size1_in(1), F.size1_in(2)
            z = ca.SX.sym("z", 1 + nx + n + 1)
            args = (z[0], z[1:1 + nx], z[1 + nx:1 + nx + n], z[-1])
            packed = (ca.Function("forward_packed", [z], [ca.vertcat(*F(*args))]),
                      ca.Function("forward_packed_jac", [z], [J(*args)]),
                      ca.Function("forward_packed_both", [z], [ca.vertcat(*F(*args), ca.vec(J(*args)))]))
            self._forward = tuple(compiled(g) for g in packed) if self.settings.compiled_derivatives else packed
        return self._forward

    def integrate_exact(self, x0, segments, rtol=1e-8, atol=1e-9, posture_limits=False, deadline=None):
        """The exact (unsmoothed) model by scipy Radau over consecutive (t_start, t_end, STIM)
        segments of constant STIM from x0 = (foot angle, foot velocity, l_CE [m], gamma/c):
        returns (final state, crank work [J, one leg]).  ``posture_limits``: stop with
        :class:`ForwardSimulationError` when the foot angle leaves 45-265 deg (the problems bound it
        to 60-250 deg): the model has no joint limits, and a pattern that overextends the leg makes
        the foot spin.  A simulation that reaches full knee extension fails (the chain cannot close)
        with the same error.  ``deadline``: a wall-clock time (``time.time()``) past which it stops
        with that error too (a pattern near a singular posture can take the stiff integrator
        minutes: the baseline search's fixed budget)."""
        F, J, _ = self._forward_functions()
        om = [self.omega]
        events = []
        if posture_limits:
            lo, hi = math.radians(45.0), math.radians(265.0)
            for fn in (lambda t, y: y[0] - lo, lambda t, y: hi - y[0]):
                fn.terminal, fn.direction = True, -1
                events.append(fn)
        x, work = np.asarray(x0, float), 0.0
        for a, b, u in segments:
            def f(t, y, u=u):  # (dx/dt, crank power)
                if deadline is not None and time.time() > deadline:
                    raise _PastDeadline(t)
                return np.array(F(np.concatenate(([t], y[:-1], u, om)))).ravel()

            def jac(t, y, u=u):
                return np.pad(np.array(J(np.concatenate(([t], y[:-1], u, om)))), ((0, 1), (0, 1)))

            y = _radau_segment(f, jac, a, b, np.append(x, 0.0), rtol, atol, events)
            x = y[:-1]
            work += y[-1]
        return x, work

    def _cvodes_arc(self, d):
        """CasADi's CVODES over one segment of constant STIM, time scaled to [0, 1]: state (x, S),
        S the d x d scaled sensitivity of the variational equations (as in
        :meth:`integrate_exact_sensitivity`); parameters (t_start, duration, STIM, crank speed,
        scale); the crank work as its quadrature.  ``d`` = 0: the state alone, parameters (t_start,
        duration, STIM, crank speed)."""
        if d not in self._cvodes_arcs:
            F, Jf = self._functions["forward"], self._functions["forward_jac"]
            nx, n = F.size1_in(1), F.size1_in(2)
            x, S, tau = ca.SX.sym("x", nx), ca.SX.sym("S", d, d), ca.SX.sym("tau")
            p = ca.SX.sym("p", 2 + n + 1 + d)
            a, h, u, om, sc = p[0], p[1], p[2:2 + n], p[2 + n], p[3 + n:]
            xdot, power = F(a + h * tau, x, u, om)
            G = Jf(a + h * tau, x, u, om)[:d, :d] * (ca.repmat(sc.T, d, 1) / ca.repmat(sc, 1, d))
            dae = {"x": ca.vertcat(x, ca.vec(S)), "p": p, "t": tau, "ode": ca.vertcat(h * xdot, ca.vec(h * (G @ S))),
                   "quad": h * power}
            self._cvodes_arcs[d] = ca.integrator(f"exact_arc_{d}", "cvodes", dae, 0.0, 1.0, _CVODES_ARC_OPTIONS)
        return self._cvodes_arcs[d]

    def integrate_exact_arc(self, x0, segments, integrator="radau"):
        """(final state, crank work [J, one leg]) over (t_start, t_end, STIM) segments, as
        :meth:`integrate_exact_sensitivity` integrates them but without the sensitivity (CVODES:
        one cycle ~8x cheaper)."""
        if integrator == "cvodes":
            arc, x, work = self._cvodes_arc(0), np.asarray(x0, float), 0.0
            for a, b, u in segments:
                out = arc(x0=x, p=np.concatenate([[a, b - a], u, [self.omega]]))
                x = np.asarray(out["xf"]).ravel()
                work += float(out["qf"])
            return x, work
        if integrator != "radau":
            raise ValueError(f"integrator must be 'radau' or 'cvodes', got {integrator!r}.")
        return self.integrate_exact(x0, segments)

    def integrate_exact_sensitivity(self, x0, segments, scale, rtol=1e-8, atol=1e-9, sensitivity_atol=1e-2,
                                    integrator="radau"):
        """:meth:`integrate_exact` with the sensitivity of the final state to the first ``len(scale)``
        components of x0 (the states: all of them, or without gamma/c where STIM acts on q, whose
        derivative is zero), by the variational equations integrated alongside, in units of ``scale``
        (D^-1 dx(end)/dx0 D, D = diag(scale), so that its entries are of order one for the error
        control).  Returns (final state, that sensitivity, crank work [J, one leg]).
        ``integrator``: "radau" (scipy) or "cvodes" (SUNDIALS through CasADi, rtol 1e-9, atol 1e-10
        on every component: with 1e-8 / 1e-9 the orbits' Newton defects stalled at 3-6e-7, near
        their 1e-6 tolerance; now 2e-8, Radau's 8e-8)."""
        if integrator == "cvodes":
            d = len(scale)
            arc = self._cvodes_arc(d)
            x, S, work = np.asarray(x0, float), np.eye(d), 0.0
            nx = x.size
            for a, b, u in segments:
                out = arc(x0=np.concatenate([x, S.ravel(order="F")]),
                          p=np.concatenate([[a, b - a], u, [self.omega], scale]))
                y = np.asarray(out["xf"]).ravel()
                x, S = y[:nx], y[nx:].reshape(d, d, order="F")
                work += float(out["qf"])
            return x, S, work
        if integrator != "radau":
            raise ValueError(f"integrator must be 'radau' or 'cvodes', got {integrator!r}.")
        _, J, FJ = self._forward_functions()
        om = [self.omega]
        nx, d = len(x0), len(scale)
        scale = np.asarray(scale, float)
        unscale = scale[None, :] / scale[:, None]
        x, S, work = np.asarray(x0, float), np.eye(d), 0.0
        tolerances = np.concatenate([np.full(nx, atol), np.full(d * d, sensitivity_atol), [atol]])
        for a, b, u in segments:
            def f(t, y, u=u):
                out = FJ(np.concatenate(([t], y[:nx], u, om))).full().ravel()
                G = out[nx + 1:].reshape(nx, nx, order="F")[:d, :d] * unscale
                return np.concatenate([out[:nx], (G @ y[nx:-1].reshape(d, d)).ravel(), out[nx:nx + 1]])

            def jac(t, y, u=u):  # for Radau's Newton iterations: the sensitivity's dependence on x left out
                # (sparse: d copies of the state Jacobian; dense, its LU factorisations took half the time)
                Jx = J(np.concatenate(([t], y[:nx], u, om))).full()
                return sparse.block_diag([Jx, sparse.kron(Jx[:d, :d] * unscale, sparse.identity(d)), [[0.0]]],
                                         format="csc")

            y = _radau_segment(f, jac, a, b, np.concatenate([x, S.ravel(), [0.0]]), rtol, tolerances)
            x, S = y[:nx], y[nx:-1].reshape(d, d)
            work += y[-1]
        return x, S, work

    def simulated_guess(self, on_off_deg, foot, cycles=3):
        """Consistent muscle states for bang-bang STIM: each muscle of this model simulated (exact
        form, scipy) for ``cycles`` revolutions of the pattern ``on_off_deg`` ({muscle: (onset,
        offset)} crank deg) along the muscle-tendon lengths of the foot motion ``foot`` (a pair of
        functions of time: foot angle [rad], foot velocity [rad/s]); the last revolution, with the
        foot motion, as guess functions of time (wrapped into the period).  Its nodes satisfy the
        force equilibrium; only the foot's equation of motion is off.  For a change of model
        (gamma = STIM after the standard model's optimum): that optimum's own states start 1.0
        infeasible there, and the foot left free overextends the leg under the old angles.  (On/off
        seeded by it with a penalised foot reserve did not converge in 1000 iterations at 120 rpm:
        commit 86e1c18.)"""
        P, n, mus = self.period, self.n, self.model.muscles
        lopt = mus.optimal_fiber_length
        segments = []
        self._driven_muscles(on_off_deg, cycles, foot=foot, dense_out=segments)
        stim_of, hatze = self._stim_of(on_off_deg), mus.activation_dynamics
        lengths, pedal = self.model.mtc_lengths, self.model.leg.bike.pedal

        def muscle_state(t):  # (l_CE [m], gamma/c) from the continuous solution of t's segment
            tt = float(np.mod(t, P))
            a, b, fn = next((sg for sg in segments if sg[0] <= tt <= sg[1]), segments[-1])
            return fn(min(max(tt, a), b))

        def lce_rel(t):
            return muscle_state(t)[:n] / lopt

        def v_ce(t):  # the exact CE velocity at t (interpolating across a switch smears the SEE recoil)
            x = muscle_state(t)
            lce_m = x[:n]
            g_eff = x[n:] if self.settings.activation_dynamics else stim_of(np.mod(t, P))
            lmt = np.array(lengths(np.append(pedal(self.omega * t), foot[0](t)))).ravel()
            f_ce = mus.see_force(lmt - lce_m) - mus.pee_force(lce_m)
            return mus.ce_velocity(hatze.active_state(hatze.c * g_eff, lce_m / lopt), lce_m / lopt, f_ce,
                                   linear_tails=self.linear_tails)

        guess = {"foot_angle": lambda t: float(foot[0](t)), "foot_velocity": lambda t: float(foot[1](t)),
                 "lce_rel": lce_rel, "v_ce": v_ce}
        if self.settings.activation_dynamics:
            guess["gamma_rel"] = lambda t: muscle_state(t)[n:]
        return guess

    def driven_start_state(self, pattern_deg, cycles=2):
        """A start for forward simulations at t = 0: the foot on its reference motion, the muscles
        after ``cycles`` revolutions of the pattern along the muscle lengths that motion gives (a
        start with relaxed muscles made even the optimal pattern overextend the leg in its first
        downstroke)."""
        foot, foot_rate = self._reference_foot()
        *_, x = self._driven_muscles(pattern_deg, cycles)
        return np.concatenate([[float(foot(0.0)), float(foot_rate(0.0))], x])

    def forward_power(self, on_off_deg, cycles=3, x0=None, rtol=1e-6, atol=1e-8, posture_limits=True, deadline=None):
        """Mean crank power [W, one leg] over the last of ``cycles`` revolutions of the exact model
        under bang-bang STIM: the method of van Soest & Casius (forward simulation; they searched the
        16 angles with a genetic algorithm).  ``on_off_deg``: {muscle: (onset, offset)} crank angles.
        Starts from :meth:`driven_start_state` unless ``x0`` is given; ``deadline`` as
        :meth:`integrate_exact`'s."""
        P = self.period
        on = np.array([on_off_deg[m] for m in self.model.names], float) / 360.0 * P
        edges, stim_of = _switch_edges(on, P), self._stim_of(on_off_deg)
        segs = [(c * P + a, c * P + b, stim_of(0.5 * (a + b))) for c in range(cycles)
                for a, b in zip(edges[:-1], edges[1:])]
        if x0 is None:
            x0 = self.driven_start_state(on_off_deg)
        last = [sg for sg in segs if sg[0] >= (cycles - 1) * P - 1e-12]
        x, _ = self.integrate_exact(x0, segs[:len(segs) - len(last)], rtol, atol, posture_limits, deadline)
        _, work = self.integrate_exact(x, last, rtol, atol, posture_limits, deadline)
        return work / P

    # ------------------------------------------------------------------ solve
    def _solve(self, kind, ocp, guess=None, solver=None, multipliers=None):
        t0 = time.perf_counter()
        sol = (solver or self.solver).solve(ocp, guess=guess, multipliers=multipliers)
        return SprintSolution(kind, self, ocp, sol, time.perf_counter() - t0)

    def solve_free(self, intervals=None, guess=None):
        """Free STIM by a reserve-moment continuation: stage 1 with a penalised reserve moment on the
        foot angle from ``guess`` (functions of time; default: the reference pattern's consistent
        states, :meth:`reference_guess`), stage 2 without it, seeded by stage 1.  (Sweeps need it
        only at their first point; the others continue a neighbour's on/off: :func:`continue_on_off`.)

        The model without activation dynamics is reached by a homotopy in Hatze's rate constant m:
        the standard model is solved, then again with m raised step by step (calcium follows STIM
        ever faster: gamma -> STIM), and the last of these seeds the model with gamma = STIM
        (directly from the reference guess IPOPT ended in restoration)."""
        if not self.settings.activation_dynamics:
            if guess is not None:  # a neighbour of this model: the two stages directly
                direct = self._solve_free_two_stages(guess, intervals)
                if direct.success:
                    return direct
            return self._solve_free_by_rate_homotopy(intervals)
        return self._solve_free_two_stages(guess or self.reference_guess(), intervals)

    def _solve_free_two_stages(self, guess, intervals):
        if self.linear_tails and self.settings.activation_dynamics:
            # the two stages on the bare hyperbolas, then the tails from there: with the tails from
            # the reference guess stage 1 took 1893 iterations at 120 rpm (~100 without)
            bare = IsokineticSprint(replace(self.settings, force_velocity_tails=False), self.model)
            first = bare._solve_free_two_stages(guess, intervals)
            if not first.success:
                return first
            out = self._solve("free", self.build_free(intervals=intervals), guess=first.solution,
                              solver=self.seeded_free_solver)
            out.stages = first.stages + [dict(first.summary(), force_velocity_tails=False)]
            return out
        # stage 2 as its own NLP: stage 1's NLP with the reserve bounded to zero (no second SX build,
        # 8.6 s at 120 rpm) took 761 iterations instead of 95 and led on/off to 1295.9 W, not 1297.6
        stage1 = self._solve("free", self.build_free(guess, intervals=intervals,
                                                     reserve_weight=self.settings.reserve_weight))
        if not stage1.success:
            return stage1
        out = self._solve("free", self.build_free(intervals=intervals), guess=stage1.solution)
        out.stages = [stage1.summary()]
        return out

    def with_hatze_rate(self, m):
        """The same problem with Hatze's rate constant m [1/s] (the homotopy towards gamma = STIM)."""
        mus = self.model.muscles
        model = replace(self.model, muscles=replace(mus, activation_dynamics=replace(mus.activation_dynamics, m=m)))
        return IsokineticSprint(replace(self.settings, activation_dynamics=True), model)

    def compile_ahead(self, formulation="on_off"):
        """Build, not solve, a small problem of ``formulation`` ("on_off": phases, "smooth", "free"
        STIM on a uniform mesh, or the "free_bound" of phases) for this model and compile its node
        functions into the disk cache of :mod:`ocp.compiled`; any process that builds that
        formulation later (any cadence, mesh or Hatze rate) loads them instead of compiling (7-12 s
        a formulation with an empty cache).
        A sweep's idle worker does this while the first point solves alone.  Returns
        ``ocp.compiled.stats``."""
        from ocp import compiled as compiled_functions

        if formulation not in ("on_off", "smooth", "free", "free_bound"):
            raise ValueError(f"formulation must be 'on_off', 'smooth', 'free' or 'free_bound', got {formulation!r}.")
        P, guess = self.period, self.reference_guess(cycles=1)
        if formulation == "smooth":
            ocp = self.build_smooth_on_off(GUESS_PATTERN_DEG, intervals=4, guess=guess)
        elif formulation == "free":
            ocp = self.build_free(guess=guess, intervals=4)
        elif formulation == "free_bound":
            ocp = self._free_bound_problem(0.0, [(P, 4, np.full(self.n, 0.5))], 0.0, guess=guess)
        else:
            events = [(P * (GUESS_PATTERN_DEG[m][k] % 360) / 360.0, i, sign)
                      for i, m in enumerate(self.model.names) for k, sign in ((0, +1), (1, -1))]
            ocp = self.build_on_off(sort_events(events, P), guess=guess, intervals=len(events))
        self.seeded_solver.build(ocp)
        return dict(compiled_functions.stats)

    def _solve_free_by_rate_homotopy(self, intervals):
        stages = []
        m0 = self.model.muscles.activation_dynamics.m
        prob = self.with_hatze_rate(m0)
        sol = prob.solve_free(intervals=intervals)
        for m in [m0 * f for f in self.settings.hatze_rate_factors]:
            if not sol.success:
                return sol
            stages += getattr(sol, "stages", []) + [dict(sol.summary(), hatze_m=prob.model.muscles.activation_dynamics.m)]
            prob = self.with_hatze_rate(m)
            # warm starts: the monotone barrier (at 120 rpm, m x 4 took 619 iterations with it and
            # did not converge in 2000 with the adaptive one); small steps in m
            sol = prob._solve("free", prob.build_free(intervals=intervals), guess=sol.solution,
                              solver=prob.seeded_free_solver)
        if not sol.success:
            return sol
        stages.append(dict(sol.summary(), hatze_m=prob.model.muscles.activation_dynamics.m))
        # (the drive of this model guessed from the last step's STIM; the states from its nodes)
        out = self._solve("free", self.build_free(intervals=intervals, guess={"stim": _held_stim(sol)}),
                          guess=sol.solution, solver=self.seeded_free_solver)
        out.stages = stages
        return out

    def solve_on_off_by_active_state(self, source):
        """On/off of this model without activation dynamics from an on/off optimum of the standard
        model at the same cadence (``source``: SprintSolution or StoredOnOff), by free STIM: the
        source's active state q(t) is a STIM pattern of this model too (q in [q0, q(STIM = 1)] at
        each fibre length; through the drive, HatzeActivation.drive_of_active_state), so the
        source's cycle is, up to q held over each interval, a feasible free-STIM cycle of this
        model with the source's power.  Free STIM from there (``cold_intervals``), then on/off as
        the cold chain does it, the muscles simulated under the free optimum's angles along its
        foot motion (:meth:`simulated_guess`; from the free optimum's own states IPOPT ran out of
        iterations), coarse first; before that (added 2026-12-19), on/off from the free optimum's
        own cycle without MUMPS's permuting scaling, on the full mesh, then coarse first.  At 120
        rpm from the stored standard point: free 1490.7 W in 336 iterations, on/off 1482.3 W
        (re-simulated 1481.3 W), 27 s, with two BLAS threads; with one (ocp/__init__.py) the same
        on/off ran out of 2000 iterations; the Hatze-rate homotopy
        (:func:`continue_to_no_activation`) reaches 1491.4 W in 120-230 s.  The free optimum has two
        bursts in some muscles, and the one-burst on/off from it is path-sensitive: from a sweep's
        cold-chain point at 120 rpm the same free optimum (1489.6 W) led to 1450.1 W (without
        MUMPS's permuting scaling) or an infeasible end after 112 s; at 160 and 200 rpm to 0.58 %
        and 0.30 % above the stored points, at 80 rpm to a failure.  Returns (free, on/off); a
        failed stage is returned as it failed."""
        if self.settings.activation_dynamics:
            raise ValueError("solve_on_off_by_active_state is for the model without activation dynamics "
                             "(SprintSettings(activation_dynamics=False)).")
        if abs(source.period - self.period) > 1e-9 * self.period:
            raise ValueError(f"the source is at {60.0 / source.period:g} rpm, this problem at "
                             f"{self.settings.cadence_rpm:g} rpm: continue it in cadence first.")
        hatze, src, P = self.model.muscles.activation_dynamics, source.solution, self.period
        if "gamma_rel" not in src.phases[0].names:
            raise ValueError("the source has no activation dynamics (gamma_rel): give a standard-model optimum.")

        def at(name):
            def value(t):
                tt = np.atleast_1d(np.asarray(t, float))
                v = np.asarray(src.at_times(name, src.start_time + np.mod(tt - src.start_time, P)), float)
                return float(np.ravel(v)[0]) if v.size == 1 and np.ndim(t) == 0 else (v.ravel() if np.ndim(t) == 0 else v)
            return value
        gamma, lce = at("gamma_rel"), at("lce_rel")

        def drive(t):
            q = hatze.active_state(hatze.c * gamma(t), lce(t))
            return np.clip(hatze.drive_of_active_state(q, lce(t)), 0.0, hatze.max_drive())
        guess = {name: at(name) for name in ("foot_angle", "foot_velocity", "lce_rel", "v_ce")}
        guess["drive"] = drive
        n = self.settings.cold_intervals or self.settings.intervals
        free = self._solve("free", self.build_free(guess=guess, intervals=n), solver=self.seeded_free_solver)
        if not free.success:
            return free, free.failed_copy("on_off")
        # first as the standard model's free-STIM route goes (guess: the free optimum's own cycle;
        # MUMPS without permuting scaling), on the full mesh, then coarse first.  At 200 rpm, from
        # two standard points (1136.7 and 1156.8 W) the free optimum was 1839.7 and 1838.8 W, and the
        # full-mesh solve reached 1846.8 W from both (24-29 s) where the simulated-guess solve below
        # ran out of 600 iterations from both; coarse first converged from one (1846.5 W)
        for attempt in (lambda: self.solve_on_off(free, solver=self.seeded_unscaled_solver),
                        lambda: self.solve_on_off_coarse_first(free, solver=self.seeded_unscaled_solver)):
            tried = attempt()
            if tried.success:
                return free, tried
        events = self.events_from_free(free)
        declared = self.simulated_guess(angles_of_events(events, P, self.model.names), _foot_motion_of(free))
        ocp = self.build_on_off(events, guess=declared, intervals=n)
        ocp.lift_phase_times = False  # a rough start, as in solve_on_off
        return free, self._onto_fine_mesh(self._update_order(self._solve("on_off", ocp, solver=self.seeded_solver)), n)

    def events_from_free(self, free: "SprintSolution"):
        from .workloop import _longest_on_interval

        t, u = free.stim_samples()
        events = []
        for i in range(self.n):
            onset, dur = _longest_on_interval(t, u[i], self.period)
            events += [(onset, i, +1), (onset + dur, i, -1)]
        return sort_events(events, self.period)

    def solve_on_off(self, free: "SprintSolution", intervals=None, solver=None):
        """On/off seeded by the free-STIM optimum; collapsed phases trigger an order update.
        ``solver``: of the first solve (default ``seeded_solver``)."""
        events = self.events_from_free(free)
        ocp = self.build_on_off(events, intervals=intervals)
        # from this rough start (phases widened to 1 % of the cycle) lifted phase start times did not
        # converge in 2000 iterations at 120 rpm, where the chained times converge in 112; continued
        # problems, which start near an optimum, keep the lifting (120 -> 125 rpm: 51 vs 84 iterations)
        ocp.lift_phase_times = False
        best = self._solve("on_off", ocp, guess=_CycleGuess(free.solution, ocp.sprint_phase_guess, self.period),
                           solver=solver or self.seeded_solver)
        return self._update_order(best)

    def refine_on_off(self, on_off: "SprintSolution", factor=2):
        """The on/off optimum solved again on a mesh ``factor`` times finer (each phase's intervals
        multiplied), seeded by it: the mesh-convergence check of SPEC 5 (:meth:`remesh_on_off`)."""
        if int(factor) != factor or factor < 1:
            raise ValueError(f"factor must be a whole number >= 1, got {factor}.")
        if on_off.kind == SMOOTH:
            prob = IsokineticSprint(replace(self.settings, intervals=int(factor) * self.settings.intervals), self.model)
            return prob.solve_smooth_on_off(on_off)
        return self.remesh_on_off(on_off, int(factor) * np.asarray(on_off.phase_layout()[1], int))

    def rebalance_on_off(self, on_off: "SprintSolution", intervals=None, tolerance=0):
        """The on/off optimum on ``intervals`` (default: as many as it has) split over its phases in
        proportion to their durations (one per collapsed phase), or ``on_off`` itself if its split is
        that already, each phase within ``tolerance`` intervals of it.
        A continued point keeps the mesh split of the point it came from, so that its nodes sit where
        the neighbour's did; over a sweep's walks the split drifts from the phases it meshes: in the
        stored sweep up to 29 of 60 intervals sat in zero-length phases (standard 60 rpm) and single
        intervals spanned 50 deg of crank angle (170 rpm)."""
        durations, counts = on_off.phase_layout()
        total = int(np.sum(counts)) if intervals is None else int(intervals)
        balanced = mesh_split(np.maximum(np.asarray(durations, float), 0.0), total)
        counts = np.asarray(counts, int)
        if counts.sum() == total and np.max(np.abs(balanced - counts)) <= tolerance:
            return on_off
        return self.remesh_on_off(on_off, balanced)

    def remesh_on_off(self, on_off: "SprintSolution", counts):
        """The on/off optimum (same switch order, this cadence) solved again with ``counts`` mesh
        intervals per phase, in two stages: the phase durations held at the optimum's (the guess its
        polynomials at the new nodes), then freed (collapsed phases stay held, as in continuation),
        seeded by stage 1's nodes and multipliers.  In one stage, with the durations free, IPOPT
        crawled from such guesses (standard 60 rpm rebalanced: dual infeasibility 1e-4 after 1000
        iterations, regularisation 1e2-1e3); in two it took 38 + 20 iterations (8 s).  Stage 1's
        summary is in the result's ``stages``; a failed stage is returned as it failed."""
        events = on_off.solved_events()
        durations = np.asarray(on_off.phase_layout()[0], float)
        counts = np.asarray(counts, int)
        if counts.shape != durations.shape or np.any(counts < 1):
            raise ValueError(f"counts must give >= 1 interval to each of the {durations.size} phases, got {counts.tolist()}.")
        P = self.period
        if abs(on_off.period - P) > 1e-9 * P:
            raise ValueError(f"the on/off solution is at {on_off.cadence_rpm:g} rpm, this problem at "
                             f"{self.settings.cadence_rpm:g} rpm: continue it in cadence first (continue_on_off).")
        durations = np.where(durations < 1e-7 * P, 1e-7 * P, durations)
        tol = self.settings.collapsed_phase_tol
        frozen = () if tol is None else tuple(int(k) for k in np.flatnonzero(durations < tol * P))
        freed = self.build_on_off(events, layout=(durations, counts), frozen=frozen)
        freed.lift_phase_times = on_off.ocp.lift_phase_times
        # phase k guessed from the optimum's phase k (same switches, same duration): a guess through
        # the whole cycle gives each phase's last node the next phase's polynomial, across the switch
        # (without activation dynamics 7.5-20 infeasible at the start; 10 of the 15 stored points whose
        # rebalance had failed converge since: no-act 60, 70, 110, 140, 200-220, standard 70-90 rpm)
        phases = range(len(durations))
        return self._held_then_freed(freed, lambda ocp: _SamePhases(on_off.solution, phases))

    def _held_then_freed(self, freed, guess, multipliers=None, held=None):
        """The on/off problem ``freed`` in two stages: first with every phase duration held at its
        layout's (what is left to find is the periodic response to fixed switch times), then
        ``freed`` itself, seeded by stage 1's nodes and multipliers.  ``guess``: the guess of a
        problem (a function of it; None: ``held`` declares its own); ``multipliers``: a warm start
        of stage 1 (same layout); ``held``: stage 1's problem where the caller built it."""
        durations = freed.sprint_phase_guess[1]
        if held is None:
            held = self.build_on_off(freed.sprint_events, layout=(durations, [ph.intervals for ph in freed.phases]),
                                     frozen=tuple(range(len(durations))))
            held.lift_phase_times = freed.lift_phase_times
        start_guess = guess(held) if guess is not None else None
        if multipliers is not None and self.warm_solver.accepts(held, multipliers):
            stage1 = self._solve("on_off", held, guess=start_guess, solver=self.warm_solver, multipliers=multipliers)
        else:
            stage1 = self._solve("on_off", held, guess=start_guess, solver=self.remesh_solver)
        stage1.stages = []
        if not stage1.success:
            if stage1.solution is None or not stage1.solution.feasible:
                return stage1
            # IPOPT's feasible point of the held stage (Feasible_Point_Found: the periodic response
            # to the held switch times, all this stage is for; 3 of the stored rebalances without
            # activation dynamics) seeds stage 2 as an optimum would; not an optimum itself
            stage1.solution.unseal()
        stages = [dict(stage1.summary(), phase_durations="held")]
        start, boxed = stage1, self._within_duration_boxes(freed, stage1, stages)
        if boxed is not None:
            if boxed.success and getattr(boxed, "duration_box_inside", False):
                boxed.stages = stages[:-1]
                return boxed
            start = boxed if boxed.success else start
        out = self._solve("on_off", freed, guess=_SamePhases(start.solution, range(len(durations))),
                          solver=self.remesh_warm_solver, multipliers=start.solution.multipliers)
        out.stages = stages
        return out

    def _within_duration_boxes(self, freed, start, stages):
        """The freed stage of a re-mesh within trust regions on its phase durations
        (``settings.remesh_duration_box_deg``, doubled and recentred while a duration ends on an
        edge, ``remesh_box_rounds`` regions), from the held stage's solution ``start``; the last
        solution (``duration_box_inside``: no duration on an edge, an optimum of ``freed``), or None
        (no regions).  ``freed``'s own bounds are restored; each region's solve is appended to
        ``stages``."""
        s = self.settings
        if s.remesh_duration_box_deg is None:
            return None
        P = self.period
        free = [k for k in range(len(freed.phases)) if k not in freed.sprint_frozen]
        bounds = [(freed.phases[k].duration_spec.lower, freed.phases[k].duration_spec.upper) for k in free]
        out = None
        try:
            for r in range(s.remesh_box_rounds):
                half = s.remesh_duration_box_deg * 2 ** r / 360.0 * P
                centre = np.asarray(start.phase_layout()[0], float)
                for k, (lo, hi) in zip(free, bounds):
                    freed.phases[k].bound_duration(max(lo, centre[k] - half), min(hi, centre[k] + half))
                out = self._solve("on_off", freed, guess=_SamePhases(start.solution, range(len(freed.phases))),
                                  solver=self.remesh_warm_solver, multipliers=start.solution.multipliers)
                stages.append(dict(out.summary(), phase_durations=f"within +-{2 ** r * s.remesh_duration_box_deg:g} deg"))
                if not out.success:
                    return out
                d = np.asarray(out.phase_layout()[0], float)
                edge = []
                for k, (lo, hi) in zip(free, bounds):
                    a, b = freed.phases[k].duration_spec.lower, freed.phases[k].duration_spec.upper
                    near = 0.05 * (b - a)
                    if (a > lo and d[k] - a < near) or (b < hi and b - d[k] < near):
                        edge.append(k)
                out.duration_box_inside = not edge
                if not edge:
                    return out
                start = out
            return out
        finally:
            for k, (lo, hi) in zip(free, bounds):
                freed.phases[k].bound_duration(lo, hi)

    def solve_on_off_continued(self, source: "SprintSolution", intervals=None, update_order=True, mesh_factor=1,
                               durations_held_first=False):
        """On/off seeded by an on/off optimum of a neighbouring cadence (or Hatze rate): the same
        switch order at the same crank angles, the cycle stretched to this period.  Its guess is
        off only by the change of cadence, where the free optimum's longest on-intervals are off
        by the whole switch to bang-bang (at 90 rpm that seed ended infeasible).  ``mesh_factor``
        multiplies each phase's intervals.  A SprintSolution seeds through its values at its own
        nodes (:class:`StoredOnOff`), as a stored point does: its polynomials, evaluated at a phase's
        ends, take the fibre velocity across the switch, and in the model without activation
        dynamics (an off muscle recoils at ~1000 l_opt/s) six walk steps seeded that way ran out of
        400 iterations where the same steps from the nodes converged in 7-54.  (A finer mesh,
        ``mesh_factor`` > 1, puts nodes between the old ones: there the polynomials are the better
        guess.)  ``durations_held_first``: in two stages (:meth:`remesh_on_off`'s), the phase
        durations first held at the source's, stretched to this period: continue_on_off's retry of
        a failed step (120 -> 130 rpm: 400 iterations without convergence in one stage, 15 + 25 in
        two; where one stage converges it is the faster: 85 against 381 + 57 iterations at
        150 -> 160 rpm without activation dynamics)."""
        ocp, guess, source = self.continued_problem(source, mesh_factor)
        lam = getattr(source, "multipliers", None) if mesh_factor == 1 else None
        if durations_held_first:  # the continued problem is the freed stage; its layout is held first
            r = self.period / source.period
            sol = self._held_then_freed(ocp, lambda held: _CycleGuess(source.solution, held.sprint_phase_guess,
                                                                      self.period, time_scale=r), multipliers=lam)
        elif lam is not None and self.warm_solver.accepts(ocp, lam):
            # no cold retry after a failed warm one: 105 rpm failed both ways (400 iterations each)
            sol = self._solve("on_off", ocp, guess=guess, solver=self.warm_solver, multipliers=lam)
        else:
            sol = self._solve("on_off", ocp, guess=guess, solver=self.seeded_solver)
        return self._update_order(sol) if update_order else sol

    def continued_problem(self, source, mesh_factor=1):
        """(on/off problem, its guess, the source as used) of :meth:`solve_on_off_continued`."""
        if isinstance(source, SprintSolution) and mesh_factor == 1:
            source = StoredOnOff.of(source)
        r = self.period / source.period
        events = [(t * r, i, sign) for t, i, sign in source.solved_events()]
        durations, counts = source.phase_layout()
        durations = np.asarray(durations, float)
        tol = self.settings.collapsed_phase_tol
        frozen = () if tol is None else tuple(int(k) for k in np.flatnonzero(durations < tol * source.period))
        # a collapsed phase keeps a tiny length (a zero-length phase has no time to interpolate in)
        durations = np.where(durations < 1e-7 * source.period, 1e-7 * source.period, durations)
        # the neighbour's own phase durations and mesh: its nodes land where these nodes are
        ocp = self.build_on_off(events, layout=(durations * r, [mesh_factor * k for k in counts]), frozen=frozen,
                                duration_scales=kept_duration_scales(source, durations * r))
        guess = _CycleGuess(source.solution, ocp.sprint_phase_guess, self.period, time_scale=r)
        degree = getattr(ocp.phases[0].scheme, "degree", None)
        if mesh_factor == 1 and isinstance(source, StoredOnOff) and degree:
            # the same mesh: each phase from its own nodes.  Through the whole cycle a phase
            # collapsed to zero length has all its nodes at one time, and the interpolation took
            # any of them (1.35 infeasible at 117.5 rpm without activation dynamics, 1e-6 by phase)
            nodes = source.phase_nodes(degree)
            if len(nodes) == len(guess.phases):
                guess.phases = [_StoredPhaseNodes(w, n, r) for w, n in zip(guess.phases, nodes)]
        return ocp, guess, source

    def _update_order(self, best):
        """Exchange the two switches around a collapsed phase and solve again (kept only if better),
        up to ``settings.swap_rounds`` times.  Only the phase whose exchange gains most to first
        order (:meth:`SprintSolution.switch_sensitivities`) is tried, and only if that gain is at
        least ``settings.order_update_min_gain_W_per_deg``.  Measured from the stored optima: 130
        and 150 rpm converged in 45 and 22 iterations (+0.02 and +0.03 W; before the events were
        kept in place, these trials ran out of 400 iterations, 160-330 s each); at 60 rpm GLU on /
        SOL on (0.44 W/deg) ended in restoration failure, from the interpolated guess and from the
        optimum's own NLP vector alike."""
        history = [best.summary()]
        for _ in range(self.settings.swap_rounds):
            if not best.success:
                break
            sens = best.switch_sensitivities()
            if not sens:
                break
            top = max(sens, key=lambda d: d["swapped_W_per_deg"])
            if top["swapped_W_per_deg"] < self.settings.order_update_min_gain_W_per_deg:
                history.append({"order_update": "not tried", "switch_sensitivities": sens,
                                "reason": f"no exchange gains {self.settings.order_update_min_gain_W_per_deg:g} "
                                          f"W/deg to first order"})
                break
            k = top["phase"]
            # the optimum's own layout and nodes: only the collapsed phase changes its pattern, and
            # it alone is free to open (its duration scales too: the same NLP, only constants change)
            frozen = tuple(j for j in best.ocp.sprint_frozen if j != k)
            ocp = self.build_on_off(best.swapped_events(k), layout=best.phase_layout(), frozen=frozen,
                                    duration_scales=duration_scales_of(best.ocp))
            guess = _CycleGuess(best.solution, ocp.sprint_phase_guess, self.period)
            trial = self._solve("on_off", ocp, guess=guess, solver=self.seeded_solver)
            history.append(dict(trial.summary(), order_update=f"exchanged {' / '.join(top['switches'])}",
                                switch_sensitivities=sens))
            if trial.success and trial.mean_power > best.mean_power + 1e-6 * abs(best.mean_power):
                best = trial
            else:
                break
        best.order_history = history
        return best

    def solve_cold(self):
        """(free STIM, on/off) from the reference guess: both on ``cold_intervals`` (the order update
        included), then the on/off optimum solved again on ``intervals`` split in proportion to its
        phases (:meth:`rebalance_on_off`, two stages).  The coarse on/off's summary leads the result's
        ``stages``.  A failed solve on the way is returned as it failed.  The coarse on/off runs
        without MUMPS's permuting scaling, as the walks do: from the free optimum at 120 rpm it took
        44 iterations where the default scaling took 621 (13.0 s against 34.3 s for the on/off
        stages, the same 1294.69 W), at 150 rpm 205 against 318 (15.6 s against 20.5 s, 1275.81
        against 1275.60 W)."""
        free = self.solve_free(intervals=self.settings.cold_intervals or self.settings.intervals)
        if not free.success:
            return free, free.failed_copy("on_off")
        return free, self.solve_on_off_coarse_first(free, solver=self.seeded_unscaled_solver)

    def solve_on_off_coarse_first(self, free: "SprintSolution", solver=None):
        """On/off from a free-STIM optimum on ``cold_intervals`` (the order update included), then
        solved again on ``intervals`` split in proportion to its phases (:meth:`rebalance_on_off`,
        two stages); the coarse on/off's summary leads the result's ``stages``.  From the free
        optimum walked to 220 rpm (standard model) the on/off on 60 intervals ran out of 600
        iterations (62 s); this way 35 iterations on 30 and the two stages (28 s in all), 1099.7 W.
        ``solver``: of the coarse solve (default ``seeded_solver``)."""
        n = self.settings.cold_intervals or self.settings.intervals
        return self._onto_fine_mesh(self.solve_on_off(free, intervals=n, solver=solver), n)

    def _onto_fine_mesh(self, on_off, n):
        """An on/off optimum solved on ``n`` (coarse) intervals, solved again on ``intervals`` split
        in proportion to its phases; its summary leads the result's ``stages``.  A failed one, or
        one where ``n`` is ``intervals``, is returned as it is."""
        if not on_off.success or n == self.settings.intervals:
            return on_off
        fine = self.rebalance_on_off(on_off, self.settings.intervals)  # another total: always solved
        fine.stages = [dict(on_off.summary(), intervals=n, order_updates=len(on_off.order_history))] + fine.stages
        fine.order_history = on_off.order_history
        return fine

    def solve(self):
        """Free STIM and on/off from the reference guess (:meth:`solve_cold`), then the free-STIM
        bound on the on/off mesh.  Failed solves are marked, never dropped."""
        free, on_off = self.solve_cold()
        if not on_off.success:  # a failed free STIM fails the on/off too (failed_copy)
            return {"free": free, "on_off": on_off, "free_uniform_mesh": free}
        bound = self.solve_free_bound(on_off)
        return {"free": bound if bound.success else free, "on_off": on_off, "free_uniform_mesh": free,
                "free_bound": bound}


def continue_on_off(settings: SprintSettings, source, step_rpm=5.0, model=None, log=None, min_step_rpm=None,
                    update_order=True, smooth_step_rpm=None, hard_switches=False, conversion_settings=None,
                    retry_held=False, branch_change_max_iter=None, branch_change_gain_per_rpm=0.02):
    """On/off at ``settings.cadence_rpm`` by continuation in cadence from ``source`` (an on/off
    SprintSolution or StoredOnOff at another cadence) in steps of at most ``step_rpm``, halved
    after a failed step down to ``min_step_rpm`` (default step / 8; smooth switches: down to
    ``smooth_step_rpm`` / 8) and doubled again after a converged one.  Returns (problem, solution,
    steps); when even the smallest step fails, that failed solution is returned (marked failed).
    ``update_order``: the order update of collapsed phases at the last step.  ``retry_held``: a
    failed step of phases is tried once more in two stages, the phase durations held first
    (:meth:`IsokineticSprint.solve_on_off_continued`'s ``durations_held_first``), before its step
    is halved.  Off by default: it rescued 120 -> 130 and 130 -> 140 rpm in 10 rpm steps (15 + 25,
    188 + 26 iterations after 400 in one stage), but 5 rpm steps walk 120 -> 140 in 9 s against
    96 s, and where the switch order changes (200 -> 205 rpm) it fails too, at the cost of another
    solve.  Measured in the
    committed sweep from 120 rpm: every 5 rpm step up to 155 converged; 155 -> 160, 120 -> 115 and
    110 -> 105 failed in 400 iterations, and smaller steps (down to 1.25 rpm) converged.
    A smooth source walks in steps of at most ``smooth_step_rpm`` (default ``step_rpm``).  (A
    fallback from failed phase steps to smooth switches was tried and taken out: the smooth solve
    from the phases ran out of 400 iterations at 185 rpm, standard model, and at 120 rpm without
    activation dynamics.)  ``hard_switches``: a smooth source is
    first turned into phases at its own cadence (:meth:`IsokineticSprint.solve_on_off_from_smooth`,
    solved with ``conversion_settings``, default ``settings``: it took 581 iterations at 120 rpm)
    and the walk goes on with phases (smooth walks of the model without activation dynamics
    needed 1.25 rpm steps, a 400-iteration failure between most of them).
    ``branch_change_max_iter``: a failed step of phases whose iterates had gained more mean power
    than ``branch_change_gain_per_rpm`` per rpm of a full step (``step_rpm``; 0.02 x 5 rpm: 10 %,
    :meth:`SprintSolution.power_change_over_solve`) is solved once more with this budget before its
    step is halved: there the walk has reached the end of its branch and IPOPT is heading for
    another, higher one.  In sweeps from scratch such
    steps failed in 300 iterations, were halved down to step / 8 and failed again (7-9 solves, 45-110
    s a point); with 1500 the first of them converged onto the other branch (220 -> 225 rpm without
    activation dynamics: +31 % in its first 300 iterations, then converged in 311, 1425 -> 1872 W;
    230 -> 235 rpm standard: +28 %, converged in 773, 769 -> 1024 W).  A restart from the failed
    last iterate did not (Error_In_Step_Computation after 120; out of 1500), hence the same solve
    with the longer budget.  None: off.
    A failed walk's solution carries ``reached``: the last converged step's on/off solution (None
    if no step converged), where a sweep can go on from (the standard walk 220 -> 230 rpm of a
    sweep from scratch changed branch at 226.25 rpm, then failed; the walk to 240 rpm repeated
    those steps, 200 s, to continue from there)."""
    if not step_rpm > 0:
        raise ValueError(f"step_rpm must be > 0, got {step_rpm}.")
    min_step = step_rpm / 8 if min_step_rpm is None else min_step_rpm
    c, target = source.cadence_rpm, settings.cadence_rpm
    if smooth_step_rpm is not None and not smooth_step_rpm > 0:
        raise ValueError(f"smooth_step_rpm must be > 0, got {smooth_step_rpm}.")
    smooth_step = step_rpm if smooth_step_rpm is None else smooth_step_rpm
    steps, prob, sol = [], None, None
    if hard_switches and is_smooth(source):
        prob = IsokineticSprint(replace(conversion_settings or settings, cadence_rpm=float(c)), model)
        sol = _phases_from_smooth(prob, source, steps, log)
        if sol.success:
            source = sol
            if abs(c - target) < 1e-9:
                return prob, sol, steps
    cap = smooth_step if is_smooth(source) else step_rpm  # the largest step of this walk's formulation
    reached = None
    walk = _CadenceSteps(c, target, cap, smooth_step / 8 if is_smooth(source) else min_step)
    while True:
        c, c_next = walk.c, walk.next()
        prob = IsokineticSprint(replace(settings, cadence_rpm=float(c_next)), model)
        # the order update (a second solve when a phase collapsed) only where the walk ends
        last = abs(c_next - target) < 1e-9
        sol = (prob.solve_smooth_on_off(source) if is_smooth(source)
               else prob.solve_on_off_continued(source, update_order=update_order and last))
        if retry_held and not sol.success and not is_smooth(source):
            # the same step once more in two stages, phase durations held first, before halving
            steps.append(dict(sol.summary(), cadence_rpm=float(c_next), from_rpm=float(c)))
            if log:
                log(f"    on/off {c_next:g} rpm from {c:g}: {sol.status}; again with the phase durations held first")
            sol = prob.solve_on_off_continued(source, update_order=update_order and last, durations_held_first=True)
        info = dict(sol.summary(), cadence_rpm=float(c_next), from_rpm=float(c))
        if getattr(sol, "stages", None):
            info["stages"] = sol.stages
        if sol.success and not is_smooth(sol):
            info["shortest_phase_of_cycle"] = min(ps.duration for ps in sol.solution.phases) / prob.period
        gain = None if sol.success or is_smooth(source) else sol.power_change_over_solve()
        if gain is not None:  # where the failed step's iterates were heading (kept for every failure)
            info["failed_iterate_power_change"] = gain
        steps.append(info)
        if log:
            log(f"    on/off {c_next:g} rpm from {c:g}: {sol.status}")
        # (per rpm of the walk's full step, not of the step taken: halved steps had their own small
        # failures, e.g. +3 % over 0.625 rpm at 199.4 rpm, standard, whose longer solve failed in 50 s)
        if branch_change_max_iter and gain is not None and gain > branch_change_gain_per_rpm * cap:
            longer = IsokineticSprint(replace(settings, cadence_rpm=float(c_next), max_iter=branch_change_max_iter), model)
            again = longer.solve_on_off_continued(source, update_order=update_order and last)
            steps.append(dict(again.summary(), cadence_rpm=float(c_next), from_rpm=float(c), branch_change=True,
                              failed_iterate_power_change=gain))
            if log:
                log(f"    on/off {c_next:g} rpm from {c:g}: its iterates gained {gain:+.0%}, towards another branch; "
                    f"again with {branch_change_max_iter} iterations: {again.status}")
            if again.success:
                prob, sol = longer, again
        if sol.success:
            source = reached = sol
            if walk.converged(c_next):
                return prob, sol, steps
        elif not walk.failed(c_next):
            sol.reached = reached
            return prob, sol, steps


def continue_free(settings: SprintSettings, source, step_rpm=5.0, model=None, log=None):
    """Free STIM at ``settings.cadence_rpm`` by continuation in cadence from ``source`` (an on/off
    StoredOnOff or SprintSolution, or a free-STIM SprintSolution) in steps of at most ``step_rpm``
    (halved after a failure down to step / 8), each seeded by the last at the same crank angles.
    Free STIM has no switch order to keep, so it walks where on/off walks stop: from the standard
    model's 200 rpm on/off, 5 rpm steps to 220 rpm took 33-212 iterations (9-23 s) where the
    on/off walk failed beyond 202.5 rpm.  Returns (problem, solution, steps)."""
    if not step_rpm > 0:
        raise ValueError(f"step_rpm must be > 0, got {step_rpm}.")
    c, target = source.cadence_rpm, settings.cadence_rpm
    sol_src, period, stim = source.solution, source.period, _stim_function(source)
    walk, steps = _CadenceSteps(c, target, step_rpm, step_rpm / 8), []
    while True:
        c, c_next = walk.c, walk.next()
        prob = IsokineticSprint(replace(settings, cadence_rpm=float(c_next)), model)
        r = prob.period / period
        ocp = prob.build_free(guess={"stim": (lambda f, r: lambda t: f(np.asarray(t, float) / r))(stim, r)})
        guess = _CycleGuess(sol_src, ([0.0], [prob.period]), prob.period, time_scale=r)
        sol = prob._solve("free", ocp, guess=guess, solver=prob.seeded_free_solver)
        steps.append(dict(sol.summary(), cadence_rpm=float(c_next), from_rpm=float(c), formulation_step="free STIM"))
        if log:
            log(f"    free STIM {c_next:g} rpm from {c:g}: {sol.status}")
        if sol.success:
            sol_src, period, stim = sol.solution, prob.period, _stim_function(sol)
            if walk.converged(c_next):
                return prob, sol, steps
        elif not walk.failed(c_next):
            return prob, sol, steps


class _CadenceSteps:
    """The steps of a walk in cadence from ``c`` to ``target`` [rpm]: at most ``cap``, doubled
    again after a converged step (a hard stretch of cadence need not last), and after a failed one
    half the step taken, not the step allowed (after a short last step, 2.5 rpm left of 5, halving
    the allowed one tried the same solve again: 34 s of a sweep), down to ``min_step``."""

    def __init__(self, c, target, cap, min_step):
        self.c, self.target, self.cap, self.min_step, self.step = c, target, cap, min_step, cap

    def next(self):
        """The cadence [rpm] of the next step."""
        c, target = self.c, self.target
        return target if abs(target - c) <= self.step + 1e-9 else c + math.copysign(self.step, target - c)

    def converged(self, c_next):
        """The step to ``c_next`` converged: go on from there; True where that is the target."""
        self.c, self.step = c_next, min(2 * self.step, self.cap)
        return abs(c_next - self.target) < 1e-9

    def failed(self, c_next):
        """The step to ``c_next`` failed: halve it; False where it was the smallest."""
        taken = abs(c_next - self.c)
        if taken / 2 < self.min_step - 1e-9:
            return False
        self.step = taken / 2
        return True


def _stim_function(source):
    """STIM [n] as a function of time over ``source``'s cycle (on/off: its pattern per phase; free:
    its piecewise-constant controls)."""
    P = source.period
    if isinstance(source, SprintSolution) and source.kind != "on_off":
        ts, us = source.stim_samples()
        return lambda t: np.array([np.interp(np.mod(t, P), ts, u, period=P) for u in us])
    events = source.solved_events()
    angles = angles_of_events(events, P, range(1 + max(i for _, i, _ in events)))
    on = [(a / 360.0 * P, b / 360.0 * P) for a, b in angles.values()]
    return lambda t: np.array([_on(t, a, b, P) for a, b in on])  # as IsokineticSprint._stim_of


def continue_to_no_activation(settings: SprintSettings, source, model=None, log=None, rate_factor=2.0,
                              max_rate_factor=16.0, min_rate_factor=2.0 ** 0.5, on_step=None, hard_switches=True):
    """On/off of the model without activation dynamics (gamma = c STIM) at ``settings.cadence_rpm``
    from an on/off optimum of the standard model at the same cadence (``source``: SprintSolution or
    StoredOnOff, either formulation).  Smooth switches (``build_smooth_on_off``): switches of
    different muscles run into each other on the way and a phase order cannot follow them (README,
    Known limitations).  Hatze's rate
    constant m is raised by ``rate_factor`` per step (calcium follows STIM ever faster; steps
    shrink to ``min_rate_factor`` after a failure and grow back) up to ``max_rate_factor``.  Every
    step uses the linear force-velocity tails of the target model.  ``on_step(problem, solution)``
    sees each converged step.  ``hard_switches`` (default): then phases (exact on/off) at the fastest
    m reached, seeded by its smooth optimum, and gamma = c STIM with those phases
    (:func:`_phases_by_hatze_rate`); if that fails, or without ``hard_switches``, gamma = c STIM
    with smooth switches from the fastest m, then phases seeded by that smooth optimum
    (:meth:`IsokineticSprint.solve_on_off_from_smooth`), returned where they converge, else the
    smooth optimum.  Returns (problem, solution, steps)."""
    if not rate_factor > 1 or not max_rate_factor > 1 or not 1 < min_rate_factor <= rate_factor:
        raise ValueError(f"rate factors must exceed 1 (rate_factor {rate_factor}, min_rate_factor "
                         f"{min_rate_factor} <= rate_factor, max_rate_factor {max_rate_factor}).")
    std = IsokineticSprint(replace(settings, activation_dynamics=True, force_velocity_tails=True), model)
    m0 = std.model.muscles.activation_dynamics.m
    steps = []

    def record(prob, sol, label):
        steps.append(dict(sol.summary(), hatze_m=label, **({"mean_power_W": sol.mean_power_legs} if sol.success
                                                           else {})))
        if log:
            log(f"    smooth on/off {settings.cadence_rpm:g} rpm, Hatze m {label}: {sol.status}")

    prob, sol = std, std.solve_smooth_on_off(source)
    record(prob, sol, f"{m0:g} 1/s")
    if not sol.success:
        return prob, sol, steps
    f, h = 1.0, rate_factor
    while f < max_rate_factor * (1 - 1e-12):
        f_next = min(f * h, max_rate_factor)
        trial = std.with_hatze_rate(m0 * f_next)
        out = trial.solve_smooth_on_off(sol, simulate=True)
        record(trial, out, f"{m0 * f_next:g} 1/s")
        if out.success:
            prob, sol, f, h = trial, out, f_next, min(h * h, rate_factor)
            if on_step:
                on_step(trial, out)
        elif math.sqrt(h) >= min_rate_factor * (1 - 1e-12):
            h = math.sqrt(h)
        else:  # gamma = STIM from the fastest converged m
            break
    final = IsokineticSprint(replace(settings, activation_dynamics=False), model)
    if hard_switches:
        # phases at the fastest m from its smooth optimum (the model unchanged), then gamma = c STIM
        # with those phases: at 120 rpm from the stored standard point and from the cold optimum,
        # 165 + 359 and 258 + 246 iterations (62 and 65 s), 1491.3 and 1491.5 W (re-simulated
        # 1491.0 and 1491.3 W).  The smooth step to gamma = c STIM it replaces took 1288
        # iterations, and phases from its end 581 more (375 s, 1490.3 W); that step ended in
        # restoration or ran out of 2000 iterations from m x 16 optima 0.01 W from one it
        # converged from.  It stays the fallback
        exact = _phases_by_hatze_rate(prob, sol, final, steps, log, doublings=0)
        if exact.success:
            return final, exact, steps
    # from the last m's own states (phases straight from the m x 16 smooth optimum, model and
    # switches changed at once, ran out of 2000 iterations)
    out = final.solve_smooth_on_off(sol)
    record(final, out, "gamma = c STIM")
    if not (out.success and hard_switches):
        return final, out, steps
    exact = _phases_from_smooth(final, out, steps, log)
    return final, (exact if exact.success else out), steps


def _phases_by_hatze_rate(fast, smooth, final, steps, log=None, doublings=0):
    """Phases (hard switches) at the fastest converged m of the homotopy, seeded by its smooth
    optimum; m doubled ``doublings`` times with those phases; then gamma = c STIM with the same
    phases (``final``).  With one doubling, at 120 rpm from the stored standard point: 324, 174 (m x
    32; m x 64 ended infeasible) and 250 iterations, 1486.1 W, 0.3 % below gamma = c STIM straight
    from m x 16 (continue_to_no_activation)."""
    m = fast.model.muscles.activation_dynamics.m

    def record(sol, label, how):
        # (a solve in stages, the durations held first: the stages before its last, for hatze_rate_table)
        steps.append(dict(sol.summary(), hatze_m=label, hard_switches=how,
                          **({"stages": sol.stages} if getattr(sol, "stages", None) else {}),
                          **({"mean_power_W": sol.mean_power_legs} if sol.success else {})))
        if log:
            log(f"    on/off {final.settings.cadence_rpm:g} rpm with phases, Hatze m {label}: {sol.status}")

    # the durations held first here too: from a sweep's cold-chain 120 rpm point 190 iterations,
    # 11 s, 1490.2 W, against 666, 88 s, 1490.0 W in one stage (its end then 1490.84 against 1490.39 W)
    on = fast.solve_on_off_from_smooth(smooth, durations_held_first=True)
    record(on, f"{m:g} 1/s", "phases seeded by the smooth optimum, durations held first")
    if not on.success:
        return on
    for _ in range(doublings):
        m *= 2.0
        nxt = fast.with_hatze_rate(m).solve_on_off_continued(on, update_order=False)
        record(nxt, f"{m:g} 1/s", "phases continued in m")
        if not nxt.success:
            break
        on = nxt
    # phase durations held at the fastest m's first, then freed (solve_on_off_continued's two
    # stages): from a sweep's cold-chain point at 120 rpm 71 iterations, 37 s, 1490.4 W, where the
    # one-stage step ran past 300 s (and past 900 s) without converging, a whole worker lost in the
    # sweep of 2026-12-22; from the stored standard point one stage had taken 424-794 iterations
    out = final.solve_on_off_continued(on, update_order=False, durations_held_first=True)
    record(out, "gamma = c STIM", "phases continued from the fastest m, durations held first")
    return out


def _phases_from_smooth(prob, smooth, steps, log=None):
    """``prob.solve_on_off_from_smooth(smooth)``, recorded in ``steps`` as a step at its own cadence."""
    sol = prob.solve_on_off_from_smooth(smooth)
    c = float(prob.settings.cadence_rpm)
    steps.append(dict(sol.summary(), cadence_rpm=c, from_rpm=c, hard_switches="phases seeded by the smooth optimum"))
    if log:
        log(f"    on/off {c:g} rpm, phases from the smooth optimum: {sol.status}")
    return sol


# ---------------------------------------------------------------------- helpers
def is_smooth(source):
    """Whether an on/off solution (SprintSolution or StoredOnOff) has smooth switches."""
    return getattr(source, "kind", None) == SMOOTH or getattr(source, "formulation", None) == "smooth"


def on_off_angles_of(source, names):
    """{muscle: (onset, offset)} crank deg of an on/off SprintSolution or StoredOnOff."""
    if hasattr(source, "on_off_angles"):
        return source.on_off_angles()
    return angles_of_events(source.solved_events(), source.period, names)


def angles_of_events(events, period, names):
    """{muscle: (onset, offset)} crank deg of on/off events (time [s], muscle index, +1 | -1)."""
    ang = {}
    for t, i, sign in events:
        ang.setdefault(names[i], [None, None])[0 if sign > 0 else 1] = float(np.mod(t, period) / period * 360.0)
    return {m: tuple(ang[m]) for m in names}


def _on_grid(f, ts):
    """A function of time at an array of times: in one call where it takes arrays
    (:func:`_foot_motion_of`'s do), else time by time."""
    try:
        out = np.ravel(np.asarray(f(ts), float))
        if out.shape == ts.shape:
            return out
    except (TypeError, ValueError):
        pass
    return np.array([float(f(t)) for t in ts])


def _foot_motion_of(source, r=1.0):
    """(foot angle [rad], foot velocity [rad/s]) as functions of time of an on/off solution's cycle
    (SprintSolution or StoredOnOff), stretched in time by ``r`` (new period / its period)."""
    src = source.solution  # one phase (smooth, stored) or several (phases): at_times spans them

    def of(name, scale):  # a float at a time, an array at an array of times
        def value(t):
            tt = np.asarray(t, float)
            v = np.ravel(src.at_times(name, np.atleast_1d(src.start_time + np.mod(tt / r - src.start_time,
                                                                                   source.period)))) / scale
            return float(v[0]) if tt.ndim == 0 else v
        return value
    return of("foot_angle", 1.0), of("foot_velocity", r)


def smooth_on(theta, onset, duration, rise):
    """Periodic smooth box of crank angle theta [rad] in [0, 2 pi]: ~1 from onset to onset +
    duration (mod 2 pi), ~0 elsewhere; each edge a logistic step rising 10-90 % over ``rise``
    [rad].  Onsets within [-pi, 3 pi] and durations within [0, 2 pi] (the copies below cover
    them)."""
    s = rise / (2.0 * math.log(9.0))

    def step(x):
        return 0.5 + 0.5 * ca.tanh(x / (2.0 * s))
    out = 0
    for k in range(-3, 2):
        a = onset + 2 * math.pi * k
        out = out + step(theta - a) - step(theta - a - duration)
    return out


class _PastDeadline(Exception):
    def __init__(self, t):
        self.t = t


@dataclass
class PeriodicOrbit:
    """What :meth:`SprintSolution.periodic_orbit` found: the mean crank power [W, one leg] on the
    exact model's periodic orbit, whether Newton's method converged and in how many steps, its
    last largest arc defect and the orbit's largest and RMS difference from the collocation's
    states at the arcs' starts (scaled: foot angle [rad], foot velocity [10 rad/s], l_CE [l_opt],
    gamma/c), and the orbit's Floquet multipliers (largest modulus first)."""
    mean_power: float
    converged: bool
    newton_steps: int
    largest_defect: float
    largest_state_difference: float
    state_difference_rms: float
    multipliers: np.ndarray
    time_s: float


def _radau_segment(f, jac, a, b, y0, rtol, atol, events=()):
    """The state at ``b`` of dy/dt = f from y0 at ``a`` (scipy Radau), or
    :class:`ForwardSimulationError` with why it stopped (a terminal event of ``events``: the foot
    angle's posture limits)."""
    try:
        r = solve_ivp(f, (a, b), y0, method="Radau", jac=jac, rtol=rtol, atol=atol, events=events or None)
    except ValueError as exc:  # NaN in the Jacobian: past full knee extension
        raise ForwardSimulationError(a, str(exc)) from exc
    except _PastDeadline as exc:
        raise ForwardSimulationError(exc.t, "past its wall-clock deadline") from None
    if r.status == 1:
        raise ForwardSimulationError(float(r.t[-1]), "the foot angle left 45-265 deg")
    if not r.success or not np.all(np.isfinite(r.y[:, -1])):
        raise ForwardSimulationError(float(r.t[-1]) if len(r.t) else a, r.message)
    return r.y[:, -1]


class ForwardSimulationError(RuntimeError):
    """A forward simulation stopped at time ``t`` [s] (posture limit or integrator failure)."""

    def __init__(self, t, reason):
        super().__init__(f"forward simulation stopped at t = {t:.4f} s: {reason}")
        self.t = t


def _held_stim(sol):
    """STIM of a free-STIM solution as a function of time (each control node's value held to the next)."""
    t, u = sol.stim_samples()
    order = np.argsort(t, kind="stable")
    t, u = t[order], u[:, order]
    P, t0 = sol.period, sol.solution.start_time

    def stim(time):
        k = np.searchsorted(t, t0 + np.mod(np.asarray(time, float) - t0, P), side="right") - 1
        return u[:, np.clip(k, 0, len(t) - 1)]
    return stim


def _switch_edges(on, period):
    """0, the period and every switch time of an (n, 2) array of on/off times [s], sorted, in one cycle."""
    edges = sorted(set([0.0, period] + [float(np.mod(x, period)) for x in np.ravel(on) if 0 < np.mod(x, period) < period]))
    # switches equal up to rounding (a free-STIM optimum's, on its mesh nodes) are one edge: a
    # segment of 1e-17 s has no interior time for the integrator
    out = [0.0]
    for e in edges[1:-1]:
        if e - out[-1] > 1e-12 * period and period - e > 1e-12 * period:
            out.append(e)
    return out + [period]


def _on(t, onset, offset, period):
    """1 if t lies in the circular interval [onset, offset)."""
    x = np.mod(t - onset, period)
    return 1.0 if x < np.mod(offset - onset, period) else 0.0


def sort_events(events, period):
    """Events into one period starting at the earliest, as (time, muscle, +1|-1)."""
    ev = sorted(((float(np.mod(t, period)), i, s) for t, i, s in events), key=lambda e: e[0])
    return ev


def pattern_of_phases(events, n):
    """On/off pattern (n values) of each phase between consecutive events (circular)."""
    state = np.zeros(n)
    # state just before the first event: muscles whose last event (circularly) is an onset are on
    last = {}
    for _, i, s in events:
        last[i] = s
    for i, s in last.items():
        state[i] = 1.0 if s > 0 else 0.0
    out = []
    for _, i, s in events:
        state = state.copy()
        state[i] = 1.0 if s > 0 else 0.0
        out.append(state)
    return out


def mesh_split(durations, total):
    """Integer interval counts proportional to durations, at least one each, summing to ``total``."""
    d = np.asarray(durations, float)
    raw = d / d.sum() * (total - len(d))
    cnt = 1 + np.floor(raw).astype(int)
    rest = total - cnt.sum()
    order = np.argsort(-(raw - np.floor(raw)))
    cnt[order[:rest]] += 1
    return cnt


RATE_VARIABLES = ("foot_velocity", "v_ce")  # per second: rescaled when a cycle is stretched in time


class _CycleGuess:
    """A one-cycle solution seen through another phase split (start times, durations) of the cycle;
    ``time_scale`` r = new period / solved period stretches it to another cadence at the same
    crank angles (rates divided by r)."""

    def __init__(self, sol, split, period, time_scale=1.0):
        starts, durations = split
        self.start_time = float(starts[0])
        self.parameters = {}
        self.phases = [_PhaseWindow(sol, float(a), float(d), period / time_scale, time_scale)
                       for a, d in zip(starts, durations)]

    def parameter(self, name):
        return self.parameters[name]


class _SamePhases:
    """The phases ``kept`` of a solution as the guess of a problem with those phases on the same
    meshes: each variable takes its values at its own nodes (interpolation would put an algebraic's
    last node of each interval on the next interval's polynomial)."""

    def __init__(self, sol, kept):
        self.start_time, self.parameters = sol.start_time, {}
        self.phases = [_NodesOf(sol.phases[k]) for k in kept]

    def parameter(self, name):
        return self.parameters[name]


class _NodesOf:
    def __init__(self, ps):
        self._ps, self.names = ps, ps.names
        self.start_time, self.duration = ps.start_time, ps.duration

    def interpolate(self, name, times):
        t, v = self._ps.nodes(name)
        times = np.asarray(times, float)
        if times.shape == np.shape(t) and np.allclose(times, t, rtol=0.0, atol=1e-9 * max(self.duration, 1e-12)):
            return v[0] if v.shape[0] == 1 else v
        return self._ps.interpolate(name, times)


class _PhaseWindow:
    def __init__(self, sol, start, duration, period, time_scale=1.0):
        self._sol, self._P, self._r = sol, period, time_scale
        self.start_time, self.duration = start, duration
        self.names = [n for n in sol.phases[0].names if n != "stim"]

    def interpolate(self, name, times):
        t = np.asarray(times, float) / self._r
        # wrap into the solved cycle; each time goes to the phase that contains it, the later one on a
        # boundary.  (An algebraic's last node then takes the next phase's polynomial across the
        # switch, 0.03 off the equilibrium; Solution.at_times, exact there, sent the cold on/off
        # solve at 120 rpm to 1295.9 W instead of 1297.5 and the mesh doubling past 2000 iterations)
        t0 = self._sol.start_time
        tt = t0 + np.mod(t - t0, self._P)
        out = None
        for ps in self._sol.phases:
            sel = (tt >= ps.start_time - 1e-12) & (tt <= ps.start_time + ps.duration + 1e-12)
            if not np.any(sel):
                continue
            v = np.atleast_2d(ps.interpolate(name, tt[sel]))
            if out is None:
                out = np.zeros((v.shape[0], len(tt)))
            out[:, sel] = v
        if name in RATE_VARIABLES:
            out = out / self._r
        return out[0] if out.shape[0] == 1 else out


class _StoredPhaseNodes:
    """Phase k of a continued problem guessed from phase k of a StoredOnOff on the same mesh: its
    values at its own nodes (rates divided by r, the stretch of the cycle), or ``window`` (the
    whole-cycle guess) where the nodes do not match."""

    def __init__(self, window, nodes, r):
        self._window, self._nodes, self._r = window, nodes, r
        self.start_time, self.duration, self.names = window.start_time, window.duration, window.names

    def interpolate(self, name, times):
        rel_src, vals = self._nodes.get(name, (None, None))
        times = np.asarray(times, float)
        if vals is not None and vals.shape[1] == times.size:
            rel = (times - self.start_time) / self.duration
            if rel_src is None or np.allclose(rel, rel_src, rtol=0.0, atol=1e-6):
                out = vals / self._r if name in RATE_VARIABLES else vals
                return out[0] if out.shape[0] == 1 else out
        return self._window.interpolate(name, times)


def kept_duration_scales(source, durations):
    """Scales [s] of the phase durations of a problem continued from ``source`` with guesses
    ``durations`` [s]: the source's own where within a factor 8 of the guess (walk steps then share
    one NLP: :mod:`ocp.solver` reuses a built solver of the same structure), else the guess (at
    least 1e-3 s, the default).  None if the source has none on record.  (The short phases move
    most: on the standard walk 120 -> 140 rpm one went 0.0037 -> 0.0078 s, another 0.0078 -> 0.0017 s
    in 5 rpm steps.)"""
    kept = getattr(source, "duration_scales", None)
    if kept is None or len(kept) != len(durations):
        return None
    fresh = np.array([Free(0.0, np.inf, float(d)).variable_scale for d in durations])  # the default
    kept = np.asarray(kept, float)
    return np.where((fresh <= 8 * kept) & (fresh >= kept / 8), kept, fresh).tolist()


def duration_scales_of(ocp):
    """Scales [s] of the NLP phase durations of on/off problem ``ocp`` (as the transcription takes
    them), or None if a phase's duration is not free."""
    out = []
    for ph in ocp.phases:
        d = ph.duration_spec
        if not isinstance(d, Free):
            return None
        out.append(d.variable_scale)
    return out


class StoredOnOff:
    """An on/off optimum as JSON-able data (what a sweep point hands its neighbours, which run in
    other processes): cadence, the solved events in their order, and every variable at its own
    collocation nodes.  Nodes, not a uniform grid: a neighbour's mesh puts its nodes at the same
    relative places, where these values are exact (a 0.5 deg grid left equilibrium residuals of
    5 % F_max between nodes and a 0.15 infeasible start).  Duck-types the parts of a
    SprintSolution that ``solve_on_off_continued`` reads."""

    def __init__(self, cadence_rpm, events, durations, intervals, times, values, multipliers=None,
                 formulation="phases", parameters=None, duration_scales=None):
        self.cadence_rpm = float(cadence_rpm)
        # [s] of the NLP's phase durations in the solve that found it (kept_duration_scales)
        self.duration_scales = None if duration_scales is None else [float(v) for v in duration_scales]
        self.formulation = formulation  # "phases" (build_on_off) or "smooth" (build_smooth_on_off)
        self.multipliers = None if multipliers is None else tuple(np.asarray(m, float) for m in multipliers)
        self.period = 60.0 / self.cadence_rpm
        self.events = [(float(t), int(i), int(sign)) for t, i, sign in events]
        self.durations, self.intervals = [float(d) for d in durations], [int(k) for k in intervals]
        self.solution = _SampledCycle(times, values, self.period)
        self.solution.parameters = {k: np.asarray(v, float) for k, v in (parameters or {}).items()}

    def solved_events(self):
        return list(self.events)

    def phase_layout(self):
        return list(self.durations), list(self.intervals)

    def phase_nodes(self, degree):
        """Per phase, {variable: (relative node positions in the phase or None for a zero-length
        phase, values (rows x nodes))}, split by the phase's intervals x ``degree`` nodes (+1 for
        states, which have the phase's end)."""
        counts = np.asarray(self.intervals, int)
        starts = [t for t, _, _ in self.events]
        out = [dict() for _ in counts]
        for name, tt in self.solution.times.items():
            tt = np.asarray(tt, float)
            vals = np.atleast_2d(np.asarray(self.solution.values[name], float))
            extra = (tt.size - degree * counts.sum()) / len(counts)
            if extra not in (0, 1):
                continue  # not a node layout of this scheme: the whole-cycle guess takes it
            edges = np.concatenate([[0], np.cumsum(degree * counts + int(extra))])
            for k in range(len(counts)):
                t_k, v_k = tt[edges[k]:edges[k + 1]], vals[:, edges[k]:edges[k + 1]]
                d = self.durations[k]
                rel = (t_k - starts[k]) / d if d > 1e-9 * self.period else None
                out[k][name] = (rel, v_k)
        return out

    @classmethod
    def of(cls, on_off: "SprintSolution"):
        times, values = {}, {}
        for ps in on_off.solution.phases:
            for name in ps.names:
                if name == "stim":
                    continue
                t, v = ps.nodes(name)
                times.setdefault(name, []).extend(np.ravel(t).tolist())
                values.setdefault(name, []).append(np.atleast_2d(v))
        values = {k: np.hstack(v).tolist() for k, v in values.items()}
        return cls(on_off.cadence_rpm, on_off.solved_events(), *on_off.phase_layout(), times, values,
                   on_off.multipliers, "smooth" if on_off.kind == SMOOTH else "phases",
                   {k: np.asarray(v).tolist() for k, v in on_off.solution.parameters.items()},
                   duration_scales_of(on_off.ocp) if on_off.kind != SMOOTH else None)

    def to_dict(self):
        d = {"cadence_rpm": self.cadence_rpm, "events": self.events, "durations_s": self.durations,
             "intervals": self.intervals, "times": self.solution.times, "values": self.solution.values}
        if self.multipliers is not None:
            d["multipliers"] = [np.asarray(m).tolist() for m in self.multipliers]
        if self.duration_scales is not None:
            d["duration_scales_s"] = self.duration_scales
        if self.formulation != "phases":
            d["formulation"] = self.formulation
            d["parameters"] = {k: np.asarray(v).tolist() for k, v in self.solution.parameters.items()}
        return d

    @classmethod
    def from_dict(cls, d):
        return cls(d["cadence_rpm"], d["events"], d["durations_s"], d["intervals"], d["times"], d["values"],
                   d.get("multipliers"), d.get("formulation", "phases"), d.get("parameters"),
                   d.get("duration_scales_s"))


class _SampledCycle:
    """One periodic phase [0, P] interpolated linearly between stored nodes (a Solution look-alike
    for guesses)."""

    def __init__(self, times, values, period):
        self.times, self.values = times, values
        self.start_time, self.duration = 0.0, float(period)
        self.parameters = {}
        self.phases = [self]
        self.names = list(values)

    def parameter(self, name):
        return self.parameters[name]

    def at_times(self, name, times):
        return self.interpolate(name, times)

    def interpolate(self, name, times):
        arr = np.atleast_2d(np.asarray(self.values[name], float))
        tp = np.asarray(self.times[name], float)  # np.interp with a period sorts them itself
        t = np.asarray(times, float)
        out = np.array([np.interp(t, tp, row, period=self.duration) for row in arr])
        return out[0] if arr.shape[0] == 1 else out


SMOOTH = "on_off_smooth"  # kind of the smooth-switch on/off solutions


class SprintSolution:
    """A solved sprint problem with what users report: mean power (one and both legs), on/off angles."""

    def __init__(self, kind, problem: IsokineticSprint, ocp, solution, solve_time):
        self.kind, self.problem, self.ocp, self.solution = kind, problem, ocp, solution
        self.solve_time = solve_time
        self.success = solution.success if solution is not None else False
        self.status = solution.status if solution is not None else "not solved"
        self.order_history = []
        self.stages = []

    @property
    def multipliers(self):
        """(lam_x, lam_g) of the solve, for a warm start of a neighbour with the same layout."""
        return getattr(self.solution, "multipliers", None) if self.success else None

    def failed_copy(self, kind):
        out = SprintSolution(kind, self.problem, None, None, 0.0)
        out.status = f"not attempted: the free-STIM solve ended with {self.status}"
        return out

    @property
    def period(self):
        return self.problem.period

    @property
    def cadence_rpm(self):
        return self.problem.settings.cadence_rpm

    @property
    def mean_power(self):
        """Mean crank power of one leg [W] (without the free-STIM regularisation)."""
        return float(self.solution.value(self.ocp.sprint_power))

    @property
    def mean_power_legs(self):
        return self.problem.settings.legs * self.mean_power

    def _stim_of_drive(self, drive):
        return np.clip(self.problem.model.muscles.activation_dynamics.stim_of_drive(np.asarray(drive, float)), 0.0, 1.0)

    def _stim_at(self, ps, t):
        """STIM of a free-STIM phase at time t [s] (its control, or that of its drive)."""
        if "stim" in ps.names:
            return np.ravel(ps.interpolate("stim", t))
        return np.ravel(self._stim_of_drive(ps.interpolate("drive", t)))

    def stim_samples(self):
        ts, us = [], []
        for ps in self.solution.phases:
            if "stim" in ps.names:
                t, u = ps.nodes("stim")
            elif "drive" in ps.names:
                t, u = ps.nodes("drive")
                u = self._stim_of_drive(u)
            elif self.kind == SMOOTH:
                t, u = ps.sample(self.ocp.sprint_stim, grid="control")
                u = np.atleast_2d(u).reshape(self.problem.n, -1)
            else:
                t = ps.grid("control")
                k = ps.phase.index
                pat = pattern_of_phases(self.ocp.sprint_events, self.problem.n)[k]
                u = np.repeat(np.asarray(pat)[:, None], len(t), axis=1)
            ts.append(t)
            us.append(u)
        return np.concatenate(ts), np.concatenate(us, axis=1)

    def on_off_angles(self):
        """{muscle: (onset_deg, offset_deg)} for on/off solutions (crank angle, 0 = TDC)."""
        if self.kind == SMOOTH:
            on = np.degrees(self.solution.parameter("onset"))
            dur = np.degrees(self.solution.parameter("on_duration"))
            return {m: (float(np.mod(a, 360.0)), float(np.mod(a + d, 360.0)))
                    for m, a, d in zip(self.problem.model.names, np.atleast_1d(on), np.atleast_1d(dur))}
        if self.kind != "on_off":
            raise ValueError("on/off angles exist only for on/off solutions.")
        return angles_of_events(self.solved_events(), self.problem.period, self.problem.model.names)

    def phase_layout(self):
        """(durations [s], mesh intervals) of the on/off phases (smooth on/off: its one phase)."""
        return ([ps.duration for ps in self.solution.phases], [ps.phase.intervals for ps in self.solution.phases])

    def mesh_report(self):
        """How the mesh intervals cover the cycle: their number, the largest one [crank deg], and how
        many sit in collapsed phases (shorter than ``collapsed_phase_tol`` of the cycle)."""
        durations, counts = (np.asarray(a, float) for a in self.phase_layout())
        P, tol = self.period, self.problem.settings.collapsed_phase_tol or 0.0
        collapsed = durations < tol * P
        return {"intervals": int(counts.sum()),
                "largest_interval_deg": float(np.max(durations / counts) * 360.0 / P),
                "intervals_in_collapsed_phases": int(counts[collapsed].sum())}

    def solved_events(self):
        """The on/off events at their optimal times: (time [s], muscle index, +1 on / -1 off)."""
        if self.kind == SMOOTH:
            P, names = self.period, self.problem.model.names
            ang = self.on_off_angles()
            return sort_events([(ang[m][k] / 360.0 * P, i, sign) for i, m in enumerate(names)
                                for k, sign in ((0, +1), (1, -1))], P)
        return [(ps.start_time, i, sign) for ps, (_, i, sign) in zip(self.solution.phases, self.ocp.sprint_events)]

    def force_velocity_tail_nodes(self):
        """{muscle: number of collocation nodes whose v_CE lies on a linear tail of the
        force-velocity curve} (:meth:`VanSoestMuscles.force_velocity_branch`).  All zero: the
        optimum of the NLP with tails is one of the original hyperbolas too (the curves and their
        slopes agree at every node).  None without activation dynamics, where the tails are part
        of the model (STIM acts on q)."""
        if not self.problem.settings.activation_dynamics:
            return None
        mus, hatze = self.problem.model.muscles, self.problem.model.muscles.activation_dynamics
        counts = np.zeros(self.problem.n, int)
        for ps in self.solution.phases:
            t, v = ps.nodes("v_ce")
            lce = np.atleast_2d(ps.interpolate("lce_rel", t))
            q = np.asarray(hatze.active_state(hatze.c * np.atleast_2d(ps.interpolate("gamma_rel", t)), lce))
            counts += (mus.force_velocity_branch(q, lce, v) != 0).sum(axis=1)
        return dict(zip(self.problem.model.names, counts.tolist()))

    def collapsed_phases(self, tol=1e-3):
        """Indices of on/off phases shorter than ``tol`` of the cycle between switches of two
        different muscles (their events coincide)."""
        P, ev = self.problem.period, self.ocp.sprint_events
        m = len(ev)
        return [k for k, ps in enumerate(self.solution.phases)
                if ps.duration < tol * P and ev[k][1] != ev[(k + 1) % m][1]]

    def swapped_events(self, k):
        """The events with the two switches around phase ``k`` exchanged, at the solved times and
        in the same places (phase j still starts at event j, so this solution's layout still fits:
        sorting them by time once rotated the list whenever the first event fell before t = 0)."""
        ev, m = self.ocp.sprint_events, len(self.ocp.sprint_events)
        new = [(ps.start_time, i, s) for ps, (_, i, s) in zip(self.solution.phases, ev)]
        a, b = k, (k + 1) % m
        new[a], new[b] = (new[a][0], new[b][1], new[b][2]), (new[b][0], new[a][1], new[a][2])
        return new

    def switch_sensitivities(self, tol=1e-3):
        """For each collapsed phase (:meth:`collapsed_phases`): the first-order change of mean crank
        power [W, all legs] per crank degree the phase opened, as it is ("open_W_per_deg") and with
        its two switches exchanged ("swapped_W_per_deg"), from the Lagrangian gradient at this
        optimum with its multipliers.  Both negative: the switches coincide at the optimum (a
        genuine simultaneous switch); swapped positive: the order holds them together and the
        swap gains power."""
        if self.kind != "on_off" or not self.success:
            return []
        prob, sol = self.problem, self.solution
        tr = sol.transcription
        x = sol.nlp_vector * tr.variable_scales()
        lam_g = sol.multipliers[1]
        per_deg = -prob.settings.power_scale_W * prob.settings.legs * prob.period / 360.0
        names, ev = prob.model.names, self.solved_events()
        own = tr.lagrangian_gradient(x, lam_g)
        patterns = pattern_of_phases(self.ocp.sprint_events, prob.n)
        out = []
        for k in self.collapsed_phases(tol):
            # the exchange changes phase k's pattern only, a value of the NLP (a held phase constant):
            # the same NLP with that value, not another one built (1.1-1.3 s a point, 2026-12-17)
            pat = pattern_of_phases(self.swapped_events(k), prob.n)[k]
            phase = self.ocp.phases[k]
            phase.set_signal("stim", pat)
            try:
                swapped_constants = tr.constant_values()
            finally:
                phase.set_signal("stim", patterns[k])
            e1, e2 = ev[k], ev[(k + 1) % len(ev)]
            out.append({"phase": k, "switches": [f"{names[e1[1]]} {'on' if e1[2] > 0 else 'off'}",
                                                 f"{names[e2[1]]} {'on' if e2[2] > 0 else 'off'}"],
                        "crank_deg": float(np.mod(prob.omega * e1[0], 2 * np.pi) * 180 / np.pi),
                        "open_W_per_deg": float(per_deg * own[tr.duration_index(k)]),
                        "swapped_W_per_deg": float(per_deg * tr.lagrangian_gradient(x, lam_g, swapped_constants)[
                            tr.duration_index(k)])})
        return out

    def trajectory(self, samples=361):
        """DataFrame over one cycle (1 deg of crank angle by default): crank angle, crank power,
        pedal forces, STIM, active state, muscle forces and powers, energy terms."""
        import pandas as pd

        prob, sol = self.problem, self.solution
        P, n, names = prob.period, prob.n, prob.model.names
        F = prob._functions["outputs"]
        parts = []  # column blocks per phase (row by row, energy_balance's 3601 rows took 0.4 s, now 0.2)
        t_abs = sol.start_time + np.linspace(0, P, samples)
        for ps in sol.phases:
            sel = (t_abs >= ps.start_time - 1e-12) & (t_abs <= ps.start_time + ps.duration + 1e-12)
            tt = t_abs[sel]
            if len(tt) == 0:
                continue
            t_abs[sel] = np.inf  # each sample once
            phi = np.ravel(ps.interpolate("foot_angle", tt))
            w = np.ravel(ps.interpolate("foot_velocity", tt))
            lce = np.atleast_2d(ps.interpolate("lce_rel", tt)).reshape(n, -1)
            v = np.atleast_2d(ps.interpolate("v_ce", tt)).reshape(n, -1)
            if "stim" in ps.names:
                st = np.atleast_2d(ps.interpolate("stim", tt)).reshape(n, -1)
            elif "drive" in ps.names:
                st = self._stim_of_drive(np.atleast_2d(ps.interpolate("drive", tt)).reshape(n, -1))
            elif self.kind == SMOOTH:
                st = np.atleast_2d(ps.sample(self.ocp.sprint_stim, grid=tt)[1]).reshape(n, -1)
            else:
                pat = pattern_of_phases(self.ocp.sprint_events, n)[ps.phase.index]
                st = np.repeat(np.asarray(pat)[:, None], len(tt), axis=1)
            g = np.atleast_2d(ps.interpolate("gamma_rel", tt)).reshape(n, -1) if "gamma_rel" in ps.names else st
            out = [np.array(o) for o in F.map(len(tt))(tt[None, :], phi[None, :], w[None, :], lce, v, g)]
            cols = {"time_s": tt, "crank_deg": np.mod(prob.omega * tt, 2 * np.pi) * 180 / np.pi,
                    "foot_angle_deg": np.degrees(phi), "crank_power_W": out[0][0], "tangential_force_N": out[1][0],
                    "radial_force_N": out[2][0], "passive_power_W": out[5][0], "energy_rate_W": out[6][0],
                    "energy_J": out[7][0]}
            for i, name in enumerate(names):
                cols[f"{name}_stim"] = st[i]
                cols[f"{name}_active_state"] = out[9][i]
                cols[f"{name}_force_N"] = out[3][i]
                cols[f"{name}_mtc_power_W"] = out[4][i]
                cols[f"{name}_ce_velocity_lopt_s"] = v[i]
            for k, jn in enumerate(("ankle", "knee", "hip")):
                cols[f"{jn}_angle_deg"] = np.degrees(out[10][k])
            parts.append(pd.DataFrame(cols))
        return pd.concat(parts, ignore_index=True).sort_values("time_s").reset_index(drop=True)

    def energy_balance(self, samples=3601):
        """Cycle integrals [J] (trapezoid on ``samples`` points): muscles + passive moments =
        crank + change of segment energy (gravity is inside the segment energy)."""
        tr = self.trajectory(samples)
        t = tr.time_s.to_numpy()
        p_mus = tr[[f"{m}_mtc_power_W" for m in self.problem.model.names]].sum(axis=1).to_numpy()
        W_mus = float(np.trapezoid(p_mus, t))
        W_pas = float(np.trapezoid(tr.passive_power_W, t))
        W_crank = float(np.trapezoid(tr.crank_power_W, t))
        dE = float(tr.energy_J.iloc[-1] - tr.energy_J.iloc[0])
        return {"muscle_work_J": W_mus, "passive_work_J": W_pas, "crank_work_J": W_crank, "segment_energy_change_J": dE,
                "imbalance_J": W_mus + W_pas - W_crank - dE,
                "worst_power_residual_W": float(np.max(np.abs(p_mus + tr.passive_power_W - tr.crank_power_W
                                                              - tr.energy_rate_W)))}

    def state_at(self, t):
        """The state (foot angle, foot velocity, l_CE [m], gamma/c) at time t [s] (wrapped into the cycle)."""
        sol, P, n = self.solution, self.problem.period, self.problem.n
        tt = sol.start_time + np.mod(t - sol.start_time, P)
        ps = next((p for p in sol.phases if p.start_time - 1e-12 <= tt <= p.start_time + p.duration + 1e-12),
                  sol.phases[-1])
        lopt = self.problem.model.muscles.optimal_fiber_length
        return np.concatenate([[ps.interpolate("foot_angle", tt).item(), ps.interpolate("foot_velocity", tt).item()],
                               np.ravel(ps.interpolate("lce_rel", tt)) * lopt,
                               np.ravel(ps.interpolate("gamma_rel", tt)) if "gamma_rel" in ps.names else np.zeros(n)])

    def resimulate(self):
        """Mean crank power [W, one leg] of the optimal STIM applied to the exact model (hard
        switches for on/off, interval-wise constant STIM for free), integrated by scipy Radau over one
        cycle from the solution's initial state (single shooting: local errors of the collocation
        grow along the cycle as fast as the orbit is unstable: :meth:`periodic_orbit`)."""
        return self.resimulate_cycle()[0]

    def resimulate_cycle(self):
        """(:meth:`resimulate`'s power [W, one leg], how far that cycle ends from where it started:
        the largest scaled state difference, :meth:`_state_scale`; None for smooth switches).  Where
        it does not return to its start, the exact model's cycle lies elsewhere and one cycle's power
        is not its power (standard 60 rpm: ends 0.012 away, +0.02 % in one cycle, +0.72 % on the
        periodic orbit)."""
        prob, sol = self.problem, self.solution
        x0 = self.state_at(sol.phases[0].start_time)
        if self.kind == SMOOTH:  # hard switches at the optimal angles: SPEC 4.2's check of smooth on/off
            return prob.forward_power(self.on_off_angles(), cycles=1, x0=x0), None
        x, work = prob.integrate_exact(x0, [seg for _, segs in self._stim_segments() for seg in segs])
        dim, scale = self._state_scale(x0)
        return work / prob.period, float(np.abs((x[:dim] - x0[:dim]) / scale).max())

    def _stim_segments(self):
        """Per phase of positive length: (its solution, [(t_start, t_end, STIM)]) of constant STIM."""
        n = self.problem.n
        out = []
        for ps in self.solution.phases:
            if ps.duration <= 1e-12:
                continue
            if "stim" in ps.names or "drive" in ps.names:
                edges = ps.start_time + np.linspace(0, ps.duration, ps.phase.intervals + 1)
                segs = [(a, b, self._stim_at(ps, 0.5 * (a + b))) for a, b in zip(edges[:-1], edges[1:])]
            else:
                pat = np.asarray(pattern_of_phases(self.ocp.sprint_events, n)[ps.phase.index])
                segs = [(ps.start_time, ps.start_time + ps.duration, pat)]
            out.append((ps, segs))
        return out

    def resimulate_by_phase(self):
        """Mean crank power [W, one leg] with each phase of the cycle re-simulated (exact model,
        scipy Radau, hard switches) from this solution's own state at the phase's start (multiple
        shooting): the collocation's local accuracy, apart from how errors grow along the cycle."""
        if self.kind == SMOOTH:
            raise ValueError("resimulate_by_phase needs phases (on/off with hard switches, or free STIM); "
                             "this is a smooth on/off solution.")
        prob = self.problem
        work = sum(prob.integrate_exact(self.state_at(ps.start_time), segs)[1] for ps, segs in self._stim_segments())
        return work / prob.period

    def _state_scale(self, x0):
        """(number of states, their scale): foot angle [rad] 1, foot velocity [rad/s] 10, l_CE l_opt,
        gamma/c 1 (no state where STIM acts on q)."""
        prob = self.problem
        dim = 2 + prob.n * (2 if prob.settings.activation_dynamics else 1)
        scale = np.concatenate([[1.0, 10.0], prob.model.muscles.optimal_fiber_length, np.ones(len(x0) - 2 - prob.n)])
        return dim, scale[:dim]

    def periodic_orbit(self, arcs=12, tolerance=1e-6, max_newton=8, integrator="cvodes", chord_contraction=0.25):
        """The exact model's periodic orbit under this optimum's STIM (hard switches), found by
        multiple shooting: the cycle cut into ``arcs`` arcs of equal time, each
        arc's start state solved by Newton's method (sensitivities from the variational equations)
        from the collocation's states until every arc ends within ``tolerance`` (scaled:
        :meth:`_state_scale`) of the next arc's start.  Where the orbit is open-loop unstable, one
        cycle from the collocation's start (:meth:`resimulate`) departs from it; where it is
        stable, one cycle still carries the collocation's start (standard 60 rpm: +0.02 % one
        cycle, +0.72 % on the orbit the exact model settles to), so this orbit's mean power is the
        exact model's for this STIM.  Returns a :class:`PeriodicOrbit` with the orbit's Floquet
        multipliers (from sensitivities at the orbit found); ``converged`` False if ``max_newton``
        steps did not reach ``tolerance``.  The steps are chord steps (the last sensitivities
        kept, the arcs integrated without them) while each cuts the largest defect by
        ``chord_contraction``, else Newton steps (no-act 200 rpm: 8.1 s against 10.4 s with
        Newton steps only; 0 gives Newton steps only).  ``integrator``: of the arcs and their sensitivities,
        :meth:`IsokineticSprint.integrate_exact_sensitivity`'s (CVODES by default: the orbits of the
        model without activation dynamics at 150 and 180 rpm in 16.0 and 14.7 s against 23.2 and
        20.1 s with Radau, the same Newton steps, power equal to 6e-8)."""
        if self.kind == SMOOTH:
            raise ValueError("periodic_orbit needs phases; this is a smooth on/off solution.")
        t0 = time.perf_counter()
        prob, period = self.problem, self.problem.period
        segs = [seg for _, ss in self._stim_segments() for seg in ss]
        cuts = segs[0][0] + period * np.arange(arcs + 1) / arcs
        pieces = [[(max(a, c0), min(b, c1), u) for a, b, u in segs if min(b, c1) - max(a, c0) > 1e-12]
                  for c0, c1 in zip(cuts[:-1], cuts[1:])]
        starts = [self.state_at(c) for c in cuts[:-1]]
        dim, scale = self._state_scale(starts[0])
        collocation = np.array([x[:dim] / scale for x in starts])
        X = collocation.copy()  # scaled arc start states
        tail = starts[0][dim:]

        def shoot(X, sensitivities):  # (arc defects, arc sensitivities or None, crank work [J])
            ends, sens, work = [], [], 0.0
            for k in range(arcs):
                x0 = np.concatenate([X[k] * scale, tail])
                if sensitivities:
                    x, S, w = prob.integrate_exact_sensitivity(x0, pieces[k], scale, integrator=integrator)
                    sens.append(S)
                else:
                    try:
                        x, w = prob.integrate_exact_arc(x0, pieces[k], integrator=integrator)
                    except RuntimeError:  # CVODES's error test failed (160 rpm no-act): as the
                        return shoot(X, True)  # sensitivities' smaller steps, which pass there
                ends.append(x[:dim] / scale)
                work += w
            return np.array(ends) - np.roll(X, -1, axis=0), (sens if sensitivities else None), work

        def factorised(sens):  # G_k dX_k - dX_{k+1} = -defect_k: block-cyclic, arcs x dim
            A = np.zeros((arcs * dim, arcs * dim))
            for k, G in enumerate(sens):
                A[k * dim:(k + 1) * dim, k * dim:(k + 1) * dim] = G
                j = (k + 1) % arcs
                A[k * dim:(k + 1) * dim, j * dim:(j + 1) * dim] -= np.eye(dim)
            return linalg.lu_factor(A)

        # chord steps (the last sensitivities kept, the arcs integrated without them: ~8x cheaper)
        # while each cuts the defect by ``chord_contraction``, else a Newton step
        defect, sens, work = shoot(X, True)
        lu, X_sens = factorised(sens), X
        largest = float(np.abs(defect).max())
        step = 0
        while largest > tolerance and step < max_newton:
            X = X + linalg.lu_solve(lu, -defect.ravel()).reshape(arcs, dim)
            step += 1
            before = largest
            defect, new, work = shoot(X, False)
            largest = float(np.abs(defect).max())
            if new is None and largest > tolerance and largest > chord_contraction * before:
                defect, new, work = shoot(X, True)
                largest = float(np.abs(defect).max())
            if new is not None:
                sens, lu, X_sens = new, factorised(new), X
        # the multipliers from sensitivities at the orbit, or within 1e-3 of it
        # (the defect and power stay the last pass's: the integrations differ by ~1e-7)
        if np.abs(X - X_sens).max() > 1e-3:
            sens = shoot(X, True)[1]
        monodromy = np.eye(dim)
        for S in sens:
            monodromy = S @ monodromy
        mu = np.linalg.eigvals(monodromy)  # (a similarity transform of the unscaled one: same eigenvalues)
        difference = X - collocation
        return PeriodicOrbit(mean_power=work / period, converged=largest <= tolerance, newton_steps=step,
                             largest_defect=largest, largest_state_difference=float(np.abs(difference).max()),
                             state_difference_rms=float(np.sqrt(np.mean(difference ** 2))),
                             multipliers=mu[np.argsort(-np.abs(mu))], time_s=time.perf_counter() - t0)

    def power_change_over_solve(self):
        """Relative change of the mean crank power from IPOPT's first iterate to its last (from
        its iteration record; None without one): for a failed solve, where its iterates were
        heading, not an optimum."""
        obj = (self.solution.stats.get("iterations") or {}).get("obj") if self.solution is not None else None
        if not obj or not obj[0] < 0:  # (IPOPT minimises -power / scale)
            return None
        return float(obj[-1]) / float(obj[0]) - 1.0

    def summary(self):
        s = self.solution
        out = {"formulation": self.kind, "ipopt_status": self.status, "success": self.success,
               "build_and_solve_time_s": self.solve_time}
        if s is not None:
            out.update({"iterations": s.iterations, "solve_time_s": s.wall_time})
            inf_pr = s.stats.get("iterations", {}).get("inf_pr")
            if inf_pr:  # IPOPT's (scaled) constraint violation at the guess: how good the seed was
                out["start_infeasibility"] = float(inf_pr[0])
        if self.success:
            out.update({"mean_power_one_leg_W": self.mean_power, "mean_power_W": self.mean_power_legs})
        return out
