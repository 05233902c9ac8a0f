"""The van Soest & Casius (2000) study: isokinetic sprint power vs cadence, with and without
activation dynamics.  ``cyclingocp sprint`` runs it; results go to ``results/van_soest/``.

Each (model, cadence) point is solved in a worker (see :mod:`problems.sweep`).  Standard model:
free STIM, then one onset/offset per muscle seeded by it (phases) at the first point; every other
point continues its nearest solved neighbour's on/off in cadence, and where that walk fails, walks
free STIM and solves on/off from it (the free-STIM route; such a point is often on another local
optimum, which the sweep then follows back through the solved points: ``follow_new_branch``).
Model without activation dynamics: its first point comes from the standard model's on/off at the
same cadence by the Hatze-rate homotopy (or, with ``no_activation_start="active_state"``, by free
STIM started at its active state, then on/off), the others by continuation in cadence.  A point's
optimum seeds its neighbours as soon as it is known; its free-STIM bound and checks follow as a
task of their own (``finish_point``).
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from ocp.compiled import remember

from .sprint import (COLD_START_RPM, ForwardSimulationError, IsokineticSprint, SprintSettings, StoredOnOff,
                     continue_free, continue_on_off, continue_to_no_activation, is_smooth)
from .sweep import load_point, run_sweep, write_point

MODELS = {"standard": True, "no_activation_dynamics": False}  # name -> activation dynamics on?


def parse_sweep(spec: str):
    """'60:240:10' -> [60, 70, ..., 240] rpm; '90,120,150' also works."""
    spec = (spec or "").strip()
    if not spec:
        raise ValueError("empty sweep specification: use start:stop:step in rpm, e.g. 60:240:10, or a list 90,120.")
    try:
        if ":" in spec:
            a, b, c = (float(x) for x in spec.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            vals = list(np.round(np.arange(a, b + 0.5 * c, c), 6))
        else:
            vals = [float(x) for x in spec.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"cannot read sweep '{spec}': use start:stop:step with step > 0 and stop >= start "
                         f"(e.g. 60:240:10) or a comma-separated list of cadences in rpm.") from None
    if not vals:
        raise ValueError(f"sweep '{spec}' contains no cadence.")
    bad = [v for v in vals if not v > 0]
    if bad:
        raise ValueError(f"cadences must be > 0 rpm, got {bad} in '{spec}'.")
    return vals


@dataclass(frozen=True)
class SprintStudySettings:
    cadences_rpm: tuple = (120.0,)
    models: tuple = ("standard", "no_activation_dynamics")
    intervals: int = 60
    workers: int = 2
    # each point's on/off is continued from the nearest solved point's on/off in cadence steps of
    # at most this [rpm] (measured 120 -> 135: 33-50 iterations per 5 rpm step); the first point
    # (nearest 120 rpm) is solved from the reference guess: free STIM, then on/off
    cadence_step_rpm: float = 5.0
    # IPOPT iterations per continuation step before the step is halved (120 -> 115 rpm took 209).
    # Of 156 converged walk steps (two sweeps from scratch and the stored points, 2026-12-17) 11
    # took over 250 and 1 over 300 (349); 48 failed, each at the budget (400: ~12 s).  300 makes a
    # failure ~3 s cheaper at the cost of halving the rare longer step.  (200 was tried,
    # 2026-12-23: of 222 converged steps 9 took more; in a sweep from scratch the walks then failed
    # elsewhere, the free-STIM route that had found the standard model's upper branch at 210 rpm
    # was not taken, and the points at 180-240 rpm of both models ended 4-28 % lower, in about as
    # much work)
    continuation_max_iter: int = 300
    # the order update (exchange the switches at a collapsed phase, solve again) after a continued
    # point: off.  In the sweep 110-170 rpm it never converged in 400 iterations (6 of 6 points,
    # 160-330 s each), but at 130-170 rpm those trials started from a rotated event list (fixed,
    # SprintSolution.swapped_events); now 130 and 150 rpm converge (+0.02-0.03 W), 60 rpm fails.
    # The stored points were solved without it; coincident_switches.csv prices the exchanges
    order_update: bool = False
    # how the model without activation dynamics is reached from the standard model's on/off at the
    # same cadence: "hatze_rate", the Hatze-rate homotopy (m raised in steps of ``hatze_rate_step``,
    # smooth on/off: continue_to_no_activation; 120-230 s at 120 rpm, 1491.4 W; the whole model
    # waits for it), or "active_state": free STIM started at the standard cycle's active state,
    # then on/off (IsokineticSprint.solve_on_off_by_active_state), the homotopy where that fails.
    # The free optimum is reached at once (1489.6-1490.7 W at 120 rpm, 5 s), but it has two bursts
    # in some muscles and the one-burst on/off from it is path-sensitive: 1482.3 W in 16-27 s from
    # the stored standard point (with two BLAS threads; with one, out of 2000 iterations), 1450.1 W
    # or a failure (112 s) from a sweep's cold-chain point, against the homotopy's 1491.4 W; at 160
    # and 200 rpm +0.58 % and +0.30 % above the stored points, at 80 rpm a failure.  Not the
    # default until its on/off is as reliable as the homotopy
    no_activation_start: str = "hatze_rate"
    # cadences [rpm] where the point of the model without activation dynamics starts from the
    # standard model's point at its cadence, by the active-state route alone (a failure leaves it
    # to its neighbours), as a branch of its own that the sweep follows back (follow_new_branch).
    # The walk from the 120 rpm homotopy point goes on a branch whose vasti switch off at ~128 deg
    # (with ILI on): in a sweep from scratch of 2026-12-19 it gave 1601 W at 160 and 938 W at 240
    # rpm against the stored 1704 and 1932 W (vasti off at ~174 deg), a no-act optimal cadence of
    # 170 instead of 200 rpm; the branch change at its end (branch_change_max_iter) had caught the
    # upper branch in the sweeps of 2026-12-18 only because a failed step's iterates gained > 10 %
    # there, and in that sweep they did not.  From two standard points at 200 rpm (1136.7 and
    # 1156.8 W) the route reached 1846.8 W (24-29 s); at 160 rpm only 1632.3 W (the lower branch's
    # region).  Empty: no anchor (the walks and the branch change alone)
    active_state_anchors_rpm: tuple = (200.0,)
    hatze_rate_step: float = 2.0
    # cadence steps [rpm] of walks with smooth switches: for the model without activation dynamics
    # (gamma = c STIM) at 120 -> 130 rpm, 5 rpm steps failed in 400 iterations and 1.25-2.5 rpm
    # steps converged, so these walks never step further
    smooth_cadence_step_rpm: float = 2.5
    # a walk from a smooth point first turns it into phases at its own cadence (full iteration
    # budget) and walks with phases (continue_on_off's hard_switches)
    hard_switches: bool = True
    # IPOPT iterations of the free-STIM bound of each point: at 60-90 rpm it once ran out of 2000
    # (300-940 s, most of those points' time; an earlier form of the bound).  600 until 2026-12-22:
    # in a sweep from scratch 6 of 19 bounds without activation dynamics ran out of them, and from
    # those points all 6 converge in 169-667 (10-25 s each), their power still rising steadily at 600
    bound_max_iter: int = 1000
    # IPOPT iterations of each free-STIM walk step of the free-STIM route (_on_off_by_free_stim;
    # the bound's budget until the bound's was raised)
    free_walk_max_iter: int = 600
    # where a point of the model without activation dynamics starts: "neighbour" (continuation in
    # cadence from a solved point of its model, else from the standard model: no_activation_start)
    # or "standard" (always from the standard model's point at the nearest cadence, as
    # no_activation_start says; with the Hatze-rate homotopy 800-2500 s a point, failed at 110
    # rpm).  Walks from the 120 rpm phases of this model took 5 rpm steps once the fibre velocity
    # was scaled by 50 and guesses came from the nodes (solve_on_off_continued)
    no_activation_from: str = "neighbour"
    # free STIM on the uniform mesh after a smooth on/off point (kind "free_uniform_mesh", capped
    # at 300 iterations): not a bound of smooth on/off, and at 120 rpm it did not converge (~3 min);
    # off in sweeps, the phases' bound is solved for every standard point
    free_stim_after_smooth: bool = False
    # a point counts for the optimal cadence only if the re-simulation of its on/off angles with
    # hard switches (scipy, exact model) reproduces its mean power within this fraction (SPEC 5,
    # issue 4: 0.5 %); others are listed in the summary and drawn as open circles
    resimulation_tolerance: float = 5e-3
    # ... and only if that one cycle also ends within this of where it started (the largest state
    # difference, scaled: foot angle [rad], foot velocity [10 rad/s], l_CE [l_opt], gamma/c); else,
    # or where its power misses, the exact model's periodic orbit under the same STIM decides
    # (SprintSolution.periodic_orbit, ~20 s).  Standard 60 rpm: one cycle +0.02 %, ending 0.012
    # away; its orbit +0.72 %.  Of the 38 stored points 9 end further than 1e-2 (2026-12-20)
    resimulation_state_tolerance: float = 1e-2
    # a point whose exact-model power (one cycle, or its periodic orbit) misses its NLP power by more
    # than ``resimulation_tolerance`` is solved again on a mesh this many times finer (each phase's
    # intervals; IsokineticSprint.refine_on_off), in its second stage; the refined optimum replaces
    # it if its own exact power is within the tolerance (``mesh_refined`` in the point records both).
    # Standard 60 rpm: +0.72 % on its periodic orbit on 60 intervals, -0.21 % on 120 (the NLP power
    # moved by -0.01 %).  None: off
    refine_untrusted_mesh_factor: int | None = 2
    # ... only where it misses by at most this fraction: in the sweep from scratch of f177862 the
    # points without activation dynamics at 60 and 100-140 rpm missed by -1.2..-2.0 % and the
    # refinement failed at every one (19-39 s each; the mesh doubling of that model's stored points
    # fails at 100-120 rpm too), while the NLP power changes by at most 0.06 % on twice the mesh
    # wherever that converged: so large a miss is not the mesh's
    refine_untrusted_max_error: float = 0.01
    # where the on/off walk of a standard point fails: walk free STIM from the seed to the point's
    # cadence and solve on/off from it (_on_off_by_free_stim)
    free_stim_route: bool = True
    # IPOPT iterations of that route's on/off solve from the free optimum: where it converged (210,
    # 230 rpm) it took 103-175; in the sweep from scratch of 2026-12-17 it ran out of 2000 at 220 and
    # 230 rpm (497 and 112 s) and at 240 rpm held one worker for over 20 min
    free_route_max_iter: int = 600
    # each point's on/off solved once more with its intervals split over its phases in proportion to
    # their durations (IsokineticSprint.rebalance_on_off), each of its two stages capped at
    # ``rebalance_max_iter``: the split a continued point inherits drifts over the walks (up to 29 of
    # 60 intervals in zero-length phases, single intervals of 50 deg; at 160 rpm the re-simulation
    # missed by +0.59 %, on the balanced mesh by -0.03 %).  A failed rebalance keeps the point's
    # optimum on its inherited mesh and is recorded (``mesh_rebalance``)
    balanced_mesh: bool = True
    # (300 was tried, 2026-12-18: of 97 converged rebalances in five earlier sweeps none had taken
    # more than 277 a stage, but on the branches now followed back one took 329, and in the sweep
    # with 300, 13 of 19 rebalances without activation dynamics failed, 151 s against 77 s)
    rebalance_max_iter: int = 400
    # a split within this many intervals of proportional in every phase is kept as it is (a 10 rpm
    # walk leaves 1-3 intervals of difference per phase; each rebalance costs 5-50 s)
    rebalance_tolerance_intervals: int = 1
    # in a sweep's first stage (what seeds the neighbours) a point is rebalanced only where a phase
    # is more than this many intervals from proportional, the rest in its second stage (to
    # ``rebalance_tolerance_intervals``, before its bound and checks): the first stages of a model
    # form chains (120 -> 240 rpm, a branch followed back) and each rebalance on them (5-20 s, 110
    # s of 19 points without activation dynamics in a sweep from scratch) held up the rest of the
    # chain.  The drift a walk leaves stays bounded by it.  None (the default): the same tolerance
    # in both stages.  With 3, in one sweep from scratch (2026-12-18, 65c3419), the chain without
    # activation dynamics 120 -> 220 rpm took 133 s instead of ~220 s, but the sweep took 910 s
    # (36 of 38): 17 + 18 failed walk steps against 11 + 13 and another branch hunt; one run cannot
    # tell the mesh's part from IPOPT's path lottery
    chain_rebalance_tolerance_intervals: int | None = None
    # a point reached by the free-STIM route is followed back in the sweep: its solved neighbours
    # solved again from it, each kept if its on/off power is higher, and so on outwards
    # (follow_new_branch).  In the sweep from scratch the standard model's walk from 120 rpm stayed
    # on a branch that ends near 215 rpm (868 W at 210 rpm); the route reached 1100 W at 220 rpm,
    # and the committed points walked down from such a point lie 1-30 % higher at 160-210 rpm
    follow_new_branches: bool = True
    # the smallest walk step [rpm] of such a revisit where the point it may replace is solved
    # (None: as every walk, cadence_step_rpm / 8): in a sweep from scratch (2026-12-23) the standard
    # 200 rpm point's revisit from 210 rpm failed 5 steps of 0.625-5 rpm, 115 s of a worker, and
    # kept the point as it was.  With 2.5 the revisit of 170 rpm without activation dynamics from
    # 180 gave up where 1.25 rpm steps had reached 1651 W against the 1615 W kept (160 rpm then
    # 1609 against 1619 W).  A failed point solved again from a neighbour still halves to the end
    revisit_min_step_rpm: float | None = 1.25
    # a walked point whose on/off power exceeds its seed's by more than this fraction per rpm of
    # the walk has jumped to another branch (branch_jump) and is followed back like a point of
    # the free-STIM route (None: off).  Along a branch the power changes by at most ~1.2 % per
    # rpm; in a sweep from scratch without activation dynamics 220 -> 230 rpm gained 3.6 % per rpm
    branch_jump_per_rpm: float | None = 0.02
    # a failed walk step whose iterates gained more than ``branch_jump_per_rpm`` per rpm of a full
    # step (``cadence_step_rpm``: 10 %) is solved once more with this many IPOPT iterations (continue_on_off's ``branch_change_max_iter``): the
    # walk is at the end of its branch, IPOPT heading for a higher one (None: off).  The walks of the
    # sweeps from scratch ended there, halving their steps 7-9 times (45-110 s a point); given 1500
    # the first such step converged onto the other branch in 311 and 773 iterations (both models)
    branch_change_max_iter: int | None = 1500
    # a walk that fails after one of its steps changed branch (``branch_jump``: the step taken with
    # ``branch_change_max_iter``, or one that gained more than ``branch_jump_per_rpm``) leaves that
    # step's optimum as a waypoint: an off-grid point on the new branch that seeds the points still
    # to solve and is followed back (follow_new_branch) like a jump, and the free-STIM route is not
    # taken (the walk is not trapped: it found a branch).  In the sweep from scratch of 2026-12-20
    # (47cf599) the standard walk 220 -> 230 rpm changed branch at 226.25 rpm and then failed; the
    # free-STIM route failed after it (~330 s), and 240 rpm, waiting for 230, then walked the same
    # steps from 220 to 226.25 rpm again (~200 s) before going on to 240 in 5 rpm steps
    waypoints: bool = True
    # IPOPT's wall time [s] of any one solve of a point (SprintSettings.max_wall_time_s; None: no
    # cap).  A safety net, not a budget: it bounds solves whose iterations turn slow (the free-STIM
    # route's on/off solve at 240 rpm in a sweep from scratch of 2026-12-17: over 1 s an iteration,
    # for over 11 min, holding one of the two workers).  120 s was too tight for cold starts away
    # from 120 rpm: the free-STIM stage from the reference guess hit it at 80, 140 and 190 rpm in
    # the sweep benchmark's baseline (140 rpm had converged without a cap); the sweep itself, whose
    # longest solve took 27 s (40 s with its build), never did
    solve_wall_time_s: float | None = 300.0

    def __post_init__(self):
        unknown = [m for m in self.models if m not in MODELS]
        if unknown:
            raise ValueError(f"unknown model(s) {unknown}: use {sorted(MODELS)}.")
        if not self.cadences_rpm:
            raise ValueError("no cadence given.")
        if self.no_activation_start not in ("active_state", "hatze_rate"):
            raise ValueError(f"no_activation_start must be 'active_state' or 'hatze_rate', got "
                             f"{self.no_activation_start!r}.")
        if any(not c > 0 for c in self.active_state_anchors_rpm):
            raise ValueError(f"active_state_anchors_rpm must be cadences > 0 rpm, got {self.active_state_anchors_rpm}.")
        if self.no_activation_from not in ("neighbour", "standard"):
            raise ValueError(f"no_activation_from must be 'neighbour' or 'standard', got {self.no_activation_from!r}.")
        for name in ("bound_max_iter", "free_walk_max_iter", "free_route_max_iter"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be a whole number >= 1, got {getattr(self, name)}.")
        chain = self.chain_rebalance_tolerance_intervals
        if chain is not None and not (isinstance(chain, int) and chain >= 0):
            raise ValueError(f"chain_rebalance_tolerance_intervals must be a whole number >= 0 or None, got {chain}.")
        if not (isinstance(self.rebalance_tolerance_intervals, int) and self.rebalance_tolerance_intervals >= 0):
            raise ValueError(f"rebalance_tolerance_intervals must be a whole number >= 0, got "
                             f"{self.rebalance_tolerance_intervals}.")
        if self.branch_change_max_iter is not None and not (isinstance(self.branch_change_max_iter, int)
                                                            and self.branch_change_max_iter >= 1):
            raise ValueError(f"branch_change_max_iter must be a whole number >= 1 or None, got {self.branch_change_max_iter}.")
        if self.branch_jump_per_rpm is not None and not self.branch_jump_per_rpm > 0:
            raise ValueError(f"branch_jump_per_rpm must be > 0 or None, got {self.branch_jump_per_rpm}.")
        f = self.refine_untrusted_mesh_factor
        if f is not None and not (isinstance(f, int) and f >= 2):
            raise ValueError(f"refine_untrusted_mesh_factor must be a whole number >= 2 or None, got {f}.")
        if self.solve_wall_time_s is not None and not self.solve_wall_time_s > 0:
            raise ValueError(f"solve_wall_time_s must be > 0 [s] or None, got {self.solve_wall_time_s}.")
        if self.revisit_min_step_rpm is not None and not self.revisit_min_step_rpm > 0:
            raise ValueError(f"revisit_min_step_rpm must be > 0 [rpm] or None, got {self.revisit_min_step_rpm}.")
        for name in ("cadence_step_rpm", "smooth_cadence_step_rpm", "resimulation_tolerance",
                     "resimulation_state_tolerance", "refine_untrusted_max_error"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}.")


def point_args(settings: "SprintStudySettings", model, cadence):
    """What ``solve_point`` gets for one (model, cadence) of a study."""
    return {"model": model, "cadence_rpm": float(cadence), "intervals": settings.intervals,
            "balanced_mesh": settings.balanced_mesh}


def point_key(model, cadence):
    return f"{model}_{cadence:g}rpm"


def distance(a, b, no_activation_from="neighbour", anchors_rpm=()):
    """How good a seed point b is for a: nearest cadence of the same model; the standard model
    seeds the model without activation dynamics (SprintStudySettings.no_activation_start) only if no
    point of that model is solved, or always with ``no_activation_from="standard"``; at a cadence
    of ``anchors_rpm`` (SprintStudySettings.active_state_anchors_rpm) the standard point of that
    cadence comes first (and the anchor waits for it: :func:`anchor_waits`)."""
    d = abs(a["cadence_rpm"] - b["cadence_rpm"])
    anchor = a["model"] == "no_activation_dynamics" and _among(a["cadence_rpm"], anchors_rpm)
    if anchor and b["model"] == "standard" and d < 1e-9:
        return 0.0
    if no_activation_from == "standard" and a["model"] == "no_activation_dynamics":
        return d + (0.0 if b["model"] == "standard" else 1e4)
    return d + (0.0 if a["model"] == b["model"] else 1e4)


FREE_BOUND = "at least the on/off power"
# how a point was reached after its on/off walk failed: free STIM walked, on/off from it (a switch
# order of its own, so often another local optimum: run_study follows it back, follow_new_branch)
FREE_ROUTE = "continued, then from free STIM walked"
# a point of the model without activation dynamics from the standard point of its cadence by free
# STIM started at that point's active state (SprintStudySettings.active_state_anchors_rpm)
ACTIVE_STATE_ROUTE = "from the standard model's active state"
# a stored point solved again by free STIM at its own cadence, then on/off from that free optimum
# (reroute_point): a switch order of its own, so a branch of its own
REROUTED = "free STIM at its own cadence, then on/off"


def formulation(args):
    """What a point's answer depends on beyond (model, cadence): its mesh, force-velocity curve and
    the form of its free-STIM bound.
    A stored point solved with another is solved again (seeded by itself) when a sweep meets it."""
    s = SprintSettings(cadence_rpm=args["cadence_rpm"], activation_dynamics=MODELS[args["model"]],
                       intervals=args["intervals"])
    out = {"intervals": s.intervals, "force_velocity_tails": s.linear_tails}
    if args.get("balanced_mesh"):  # absent in points solved before it existed (2026-12-17)
        out["balanced_mesh"] = True
    # the free-STIM bound constrained to at least the on/off power it starts from (2026-12-17;
    # before, it converged below it at 190 and 210 rpm)
    out["free_bound"] = FREE_BOUND
    return out


def stored_formulation(point):
    """The formulation of a stored point; points written before it was recorded (until 2026-12-16)
    were solved on 60 intervals, with the linear tails only without activation dynamics."""
    return point.get("formulation") or {"intervals": 60,
                                         "force_velocity_tails": point["model"] == "no_activation_dynamics"}


# how IsokineticSprint.remesh_on_off guesses its first stage; a point whose rebalance failed with
# another guess is solved again (from itself): before 2026-12-17 (a guess through the whole cycle,
# 7.5-20 infeasible at the start without activation dynamics) 15 of the 38 stored points failed it
REBALANCE_GUESS = "phase by phase"


def is_current(args, point):
    """Whether a stored point answers ``args`` as today's study would: its formulation, and a failed
    mesh rebalance only if it was tried with today's guess (``REBALANCE_GUESS``)."""
    if stored_formulation(point) != formulation(args):
        return False
    rebalance = point.get("mesh_rebalance") or {}
    failed = bool(rebalance) and rebalance.get("status") != "already balanced" and "after" not in rebalance
    return not (args.get("balanced_mesh") and failed and rebalance.get("guess") != REBALANCE_GUESS)


def _log(message):  # from a worker process: progress of the continuation steps
    print(message, flush=True)


def _on_off_from_seed(args, settings, seed, study):
    """(problem, on/off solution, steps) continued from a solved neighbour, or None."""
    stored = StoredOnOff.from_dict(seed["on_off_seed"])
    full_budget = settings  # the Hatze-rate steps: 233-379 iterations each at 120 and 150 rpm
    settings = replace(settings, max_iter=study.continuation_max_iter)
    if seed["model"] == args["model"] and abs(seed["cadence_rpm"] - args["cadence_rpm"]) < 1e-9:
        # the point itself, solved with another formulation: once again from it, full budget
        prob = IsokineticSprint(full_budget)
        sol = prob.solve_on_off_continued(stored, update_order=study.order_update)
        _log(f"    on/off {args['cadence_rpm']:g} rpm from its own point ({stored_formulation(seed)}): {sol.status}")
        return prob, sol, [dict(sol.summary(), cadence_rpm=float(args["cadence_rpm"]),
                                from_rpm=float(args["cadence_rpm"]), from_formulation=stored_formulation(seed))]
    if seed["model"] == args["model"]:
        # (a revisit that may only replace a solved point gives up sooner)
        least = study.revisit_min_step_rpm if seed.get("solved_already") else None
        return continue_on_off(settings, stored, study.cadence_step_rpm, log=_log, update_order=study.order_update,
                               min_step_rpm=least,
                               smooth_step_rpm=study.smooth_cadence_step_rpm, hard_switches=study.hard_switches,
                               conversion_settings=full_budget, branch_change_gain_per_rpm=study.branch_jump_per_rpm,
                               branch_change_max_iter=(study.branch_change_max_iter
                                                       if study.branch_jump_per_rpm is not None else None))
    if seed["model"] != "standard" or args["model"] != "no_activation_dynamics":
        return None
    # standard -> no activation dynamics: cadence first (standard model), then the Hatze-rate homotopy
    steps = []
    source = stored
    std = replace(settings, activation_dynamics=True)
    if abs(stored.cadence_rpm - settings.cadence_rpm) > 1e-9:
        prob, source, steps = continue_on_off(std, stored, study.cadence_step_rpm, log=_log, update_order=False)
        if not source.success:
            return prob, source, steps
    anchor = not steps and _among(args["cadence_rpm"], study.active_state_anchors_rpm)
    if study.no_activation_start == "active_state" or anchor:
        # (the budget of the free-STIM route: its free STIM took 233-565 iterations, its on/off 84-383)
        prob = IsokineticSprint(replace(full_budget, max_iter=study.free_route_max_iter))
        free, sol = prob.solve_on_off_by_active_state(source)
        _log(f"    on/off {args['cadence_rpm']:g} rpm from the standard model's active state: free STIM {free.status}, "
             f"on/off {sol.status}")
        # (not steps of a Hatze-rate homotopy: hatze_rate_table has none to show for such a point)
        steps = steps + [dict(free.summary(), from_active_state="free STIM"),
                         dict(sol.summary(), from_active_state="on/off",
                              **({"mean_power_W": sol.mean_power_legs} if sol.success else {}))]
        if sol.success or anchor:  # (an anchor's failure is left to its neighbours: no homotopy there)
            return prob, sol, steps
    prob, sol, more = continue_to_no_activation(full_budget, source, log=_log, rate_factor=study.hatze_rate_step)
    return prob, sol, steps + more


def _waypoint(args, seed, on_off, steps, study):
    """{"args", "result"} of the off-grid point a failed walk from ``seed`` reached (continue_on_off's
    ``reached``) if the walk changed branch on the way there (:func:`branch_jump`), else None.  The
    result is a solved point like any other (it seeds walks; its ``branch_of`` is the failed point's
    key, so the branch it starts is followed back from where the walk was headed)."""
    reached = getattr(on_off, "reached", None)
    if (not study.waypoints or reached is None or not reached.success or is_smooth(reached)
            or seed.get("model") != args["model"] or seed.get("follows_branch")):
        return None
    c = float(reached.cadence_rpm)
    jump = branch_jump(seed, c, reached.mean_power_legs, study.branch_jump_per_rpm, steps=steps)
    if jump is None:
        return None
    key = point_key(args["model"], args["cadence_rpm"])
    wp_args = dict(args, cadence_rpm=c)
    result = {"key": f"{key}@{c:g}rpm", "model": args["model"], "cadence_rpm": c, "success": True,
              "status": reached.status, "route": "continued", "seeded_by": seed.get("key"), "waypoint_of": key,
              "branch_jump": jump, "branch_of": key, "on_off_power_W": reached.mean_power_legs,
              "on_off_seed": StoredOnOff.of(reached).to_dict()}
    return {"args": wp_args, "result": result}


def _on_off_by_free_stim(settings, seed, study):
    """After a failed on/off walk: free STIM walked in cadence from the seed's on/off (no switch
    order to keep), then on/off from that free optimum, its switch order taken from it (SPEC 4.2),
    coarse first as in the cold chain (:meth:`IsokineticSprint.solve_on_off_coarse_first`).
    At 220 rpm, standard model, from the 200 rpm point: free STIM in 5 rpm steps, then on/off in
    198 s (835.1 W, re-simulated 835.0 W), where the on/off walk had failed beyond 202.5 rpm."""
    stored = StoredOnOff.from_dict(seed["on_off_seed"])
    prob, free, steps = continue_free(replace(settings, max_iter=study.free_walk_max_iter), stored,
                                      study.cadence_step_rpm, log=_log)
    if not free.success:
        return prob, free, steps
    prob = IsokineticSprint(replace(settings, max_iter=study.free_route_max_iter), prob.model)
    # coarse first, as the cold chain (on 60 intervals it failed at 220-240 rpm), without MUMPS's
    # permuting scaling and, if that fails, with it: from the free optimum walked to 220 rpm the
    # coarse solve took 25 iterations without it and ran out of 600 with it (another walk's rounding:
    # 35 with it)
    for solver in (prob.seeded_unscaled_solver, prob.seeded_solver):
        on_off = prob.solve_on_off_coarse_first(free, solver=solver)
        scaling = "without" if solver is prob.seeded_unscaled_solver else "with"
        _log(f"    on/off {settings.cadence_rpm:g} rpm from its free STIM ({scaling} permuting scaling): {on_off.status}")
        steps = steps + [dict(on_off.summary(), cadence_rpm=float(settings.cadence_rpm), from_rpm=float(settings.cadence_rpm),
                              seeded_by="free STIM", mumps_permuting_scaling=scaling)]
        if on_off.success:
            break
    return prob, on_off, steps


def resolve_stored_point(point, max_iter=None, settings=None):
    """(problem, on/off solution) of a stored point (its JSON dict) solved again at its own cadence
    from its stored seed (the same NLP, started at its optimum), or None for a failed point or one
    with smooth switches.  ``settings``: the problem's (default: the point's model and cadence)."""
    seed = point.get("on_off_seed")
    if not point.get("success") or seed is None or seed.get("formulation", "phases") != "phases":
        return None
    settings = settings or SprintSettings(cadence_rpm=point["cadence_rpm"], activation_dynamics=MODELS[point["model"]])
    if max_iter is not None:
        settings = replace(settings, max_iter=max_iter)
    prob = IsokineticSprint(settings)
    return prob, prob.solve_on_off_continued(StoredOnOff.from_dict(seed), update_order=False)


def _rebalanced(on_off, settings, study, tolerance=None):
    """(on/off to keep, record) after :meth:`IsokineticSprint.rebalance_on_off` within ``tolerance``
    intervals (default ``study.rebalance_tolerance_intervals``): the rebalanced optimum if it
    converged, else ``on_off`` itself with the failed status on record."""
    t0 = time.perf_counter()
    before = on_off.mesh_report()
    prob = IsokineticSprint(replace(settings, max_iter=study.rebalance_max_iter), on_off.problem.model)
    tol = study.rebalance_tolerance_intervals if tolerance is None else tolerance
    # onto the study's number of intervals: a point continued from one whose mesh was refined
    # (``mesh_refined``) would otherwise inherit its finer mesh
    new = prob.rebalance_on_off(on_off, intervals=settings.intervals, tolerance=tol)
    record = {"before": dict(before, on_off_power_W=on_off.mean_power_legs), "time_s": None, "guess": REBALANCE_GUESS,
              "tolerance_intervals": tol}
    if new is on_off:
        record.update(status="already balanced", time_s=time.perf_counter() - t0)
        return on_off, record
    record["stages"] = getattr(new, "stages", []) + [new.summary()]
    record.update(status=new.status, time_s=time.perf_counter() - t0)
    if not new.success:
        return on_off, record
    record["after"] = dict(new.mesh_report(), on_off_power_W=new.mean_power_legs)
    new.order_history = getattr(on_off, "order_history", None)
    return new, record


def _point_settings(args, study):
    return SprintSettings(cadence_rpm=args["cadence_rpm"], activation_dynamics=MODELS[args["model"]],
                          intervals=args["intervals"], max_wall_time_s=study.solve_wall_time_s)


# the on/off optimum of points this process solved, for their bound and checks if they run here
# too (finish_point): {key: (on/off power [W], problem, solution)}, the latest ones.  A sweep's
# second stages come last, after ~19 points per worker; a held point is ~15 MB (8 held: 166 ->
# 269 MB), a rebuild ~1 s
_solved_here: dict = {}
_SOLVED_KEPT = 24


def solve_point(args, seed=None, study: "SprintStudySettings | None" = None, checks_apart=False,
                reroute=False):
    """One (model, cadence): a JSON-serialisable dict with powers, on/off angles and trajectories.
    ``reroute``: ``seed`` is the stored point itself, solved again by free STIM at its cadence and
    on/off from that (:func:`reroute_point`) instead of from its own on/off.
    ``checks_apart``: return once the on/off optimum (mesh rebalanced) is known, marked
    ``"finished": False``; its free-STIM bound and checks are then :func:`finish_point`'s, so that
    a sweep's neighbours, which need only the optimum, start without waiting for them."""
    study = study or SprintStudySettings()
    t0 = time.perf_counter()
    settings = _point_settings(args, study)
    out = {"model": args["model"], "cadence_rpm": args["cadence_rpm"], "period_s": settings.period,
           "seeded_by": seed.get("key") if seed else None, "formulation": formulation(args)}
    itself = bool(seed and seed.get("key") == point_key(args["model"], args["cadence_rpm"]))
    if itself:
        out["replaces"] = {"formulation": stored_formulation(seed),
                           **{k: seed.get(k) for k in ("on_off_power_W", "resimulated_on_off_power_W", "free_power_W")}}
        # where the point came from stays with it (its branch, its homotopy: hatze_rate_table)
        out.update({k: seed[k] for k in ("other_branch", "branch_of", "on_branch", "smooth_switches") if k in seed})
    elif seed is not None and seed.get("model") == args["model"] and _branch_start(seed):
        out["on_branch"] = _branch_start(seed)  # continued from a point of another branch (follow_new_branch)
    found = None
    if reroute and not (itself and seed.get("success") and "on_off_seed" in seed):
        raise ValueError(f"reroute solves a stored, solved point again from itself: seed {seed and seed.get('key')!r} "
                         f"is not the solved {point_key(args['model'], args['cadence_rpm'])!r}.")
    if seed is not None and seed.get("success") and "on_off_seed" in seed:
        found = (_on_off_by_free_stim(settings, seed, study) if reroute
                 else _on_off_from_seed(args, settings, seed, study))
    if found is not None:
        prob, on_off, steps = found
        route = (REROUTED if reroute else ACTIVE_STATE_ROUTE if steps and steps[-1].get("from_active_state") == "on/off"
                 else "continued")
        waypoint = None if on_off.success or reroute else _waypoint(args, seed, on_off, steps, study)
        if waypoint is not None:
            out["waypoint"] = waypoint
            _log(f"    {args['model']} {args['cadence_rpm']:g} rpm: the walk changed branch at "
                 f"{waypoint['args']['cadence_rpm']:g} rpm ({waypoint['result']['on_off_power_W']:.0f} W), then failed: "
                 f"a waypoint for the neighbours, no free-STIM route")
        # (not for a point solved again from another branch: that branch ends where its walk fails)
        if (not on_off.success and study.free_stim_route and seed["model"] == args["model"] == "standard"
                and not seed.get("follows_branch") and not reroute and waypoint is None):
            prob, on_off, more = _on_off_by_free_stim(settings, seed, study)
            steps, route = steps + more, FREE_ROUTE
        out["continuation"] = (seed.get("continuation", []) if itself else []) + steps
        out["route"] = route
        if not on_off.success:
            out.update(success=False, status=f"on/off ({route} from {seed.get('key')}): {on_off.status}",
                       time_s=time.perf_counter() - t0)
            return out
        if route == "continued" and seed["model"] == args["model"] and not itself and not seed.get("follows_branch"):
            jump = branch_jump(seed, args["cadence_rpm"], on_off.mean_power_legs, study.branch_jump_per_rpm,
                               steps=steps)
            if jump:
                out["branch_jump"] = jump
                _log(f"    {args['model']} {args['cadence_rpm']:g} rpm: {jump['power_change']:+.0%} of its seed's "
                     f"power over {jump['cadence_change_rpm']:g} rpm, another branch (followed back)")
    else:
        out["route"] = "cold start"
        lo, hi = COLD_START_RPM
        if not lo <= args["cadence_rpm"] <= hi:
            out["cold_start_warning"] = (f"a cold start at {args['cadence_rpm']:g} rpm: the cold chain is made for "
                                         f"{lo:g}-{hi:g} rpm (at 90 rpm it reached a worse optimum, at 60 and "
                                         f"180-240 rpm it failed); solve a point there and sweep from it")
            _log(f"    {args['model']} {args['cadence_rpm']:g} rpm: {out['cold_start_warning']}")
        prob = IsokineticSprint(settings)
        free, on_off = prob.solve_cold()
        out["free_status"] = free.status
        if not free.success:
            out.update(success=False, status=f"free STIM: {free.status}", time_s=time.perf_counter() - t0)
            return out
        out["free_uniform_mesh_power_W"] = free.mean_power_legs
        out["free_uniform_mesh_intervals"] = free.solution.phases[0].phase.intervals
        out["free_solve_s"] = free.solve_time
        if getattr(on_off, "stages", None):
            out["cold_stages"] = on_off.stages
        if not on_off.success:
            out.update(success=False, status=f"on/off: {on_off.status}", time_s=time.perf_counter() - t0)
            return out
    out.update({"on_off_status": on_off.status, "order_updates": getattr(on_off, "order_history", None)})
    # wall time [s] of each part of the point (benchmarks/sprint_sweep.py adds them up): its on/off
    # optimum (cold chain, walk or homotopy, builds included), mesh rebalance, bound, checks
    timing = out["timing_s"] = {"on_off": time.perf_counter() - t0}
    if args.get("balanced_mesh") and not is_smooth(on_off):
        chain = study.chain_rebalance_tolerance_intervals if checks_apart else None
        on_off, out["mesh_rebalance"] = _rebalanced(on_off, settings, study, tolerance=chain)
        _log(f"    {args['model']} {args['cadence_rpm']:g} rpm, mesh rebalanced: {out['mesh_rebalance']['status']}")
    out["mesh"] = on_off.mesh_report()
    out.update({"success": True, "status": on_off.status, "on_off_power_W": on_off.mean_power_legs,
                "on_off_seed": StoredOnOff.of(on_off).to_dict(), "on_off_solve_s": on_off.solve_time,
                "muscles": list(prob.model.names)})
    if seed is not None and seed.get("follows_branch"):
        # a revisit from another branch is re-simulated at once (~1 s): accept_branch keeps the
        # stored point where the exact model leaves the new cycle
        _resimulated(out, on_off, settings)
    if checks_apart and not is_smooth(on_off):  # (a smooth optimum is not rebuilt from its seed)
        out.update(finished=False, time_s=time.perf_counter() - t0,
                   progress=f"on/off {out['on_off_power_W']:.0f} W, {time.perf_counter() - t0:.0f} s (bound and "
                            f"checks to follow)")
        remember(_solved_here, point_key(args["model"], args["cadence_rpm"]), (out["on_off_power_W"], prob, on_off),
                 kept=_SOLVED_KEPT)
        return out
    return _bound_and_checks(out, prob, on_off, settings, study, time.perf_counter() - t0)


def finish_point(args, point, study: "SprintStudySettings | None" = None):
    """The free-STIM bound and checks of a point that :func:`solve_point` returned with
    ``checks_apart``: its on/off optimum is that process's, or else rebuilt from its stored seed
    (the same NLP started at its optimum and multipliers: 0 iterations where tried, ~1 s)."""
    study = study or SprintStudySettings()
    t0 = time.perf_counter()
    settings = _point_settings(args, study)
    out = {k: v for k, v in point.items() if k != "finished"}
    here = _solved_here.pop(point_key(args["model"], args["cadence_rpm"]), None)
    if here is not None and here[0] == point["on_off_power_W"]:
        _, prob, on_off = here
    else:
        prob, on_off = resolve_stored_point(point, settings=settings)
        out["rebuilt"] = {"status": on_off.status, "iterations": on_off.solution.iterations,
                          "on_off_power_W": on_off.mean_power_legs if on_off.success else None}
        if not on_off.success:
            out.update(success=False, status=f"its on/off optimum, rebuilt from its seed for the bound and checks: "
                                             f"{on_off.status}", time_s=point.get("time_s"))
            return out
    out["timing_s"] = dict(out.get("timing_s") or {}, rebuild=time.perf_counter() - t0)
    first = out.get("mesh_rebalance") or {}
    if (args.get("balanced_mesh") and first.get("status") == "already balanced"
            and first.get("tolerance_intervals", study.rebalance_tolerance_intervals) > study.rebalance_tolerance_intervals):
        # the first stage kept a split within study.chain_rebalance_tolerance_intervals: now to the
        # point's own tolerance (a new optimum on the new mesh replaces the first stage's; one whose
        # split was off by more was rebalanced there, to the same proportional split)
        new, record = _rebalanced(on_off, settings, study)
        _log(f"    {args['model']} {args['cadence_rpm']:g} rpm, mesh rebalanced in the second stage: {record['status']}")
        out["mesh_rebalance"], out["mesh_rebalance_first_stage"] = record, first
        if new is not on_off:
            on_off = new
            _describe_optimum(out, on_off)
            for k in EXACT_MODEL_KEYS:  # (a revisit's, of the old mesh: again below)
                out.pop(k, None)
    return _bound_and_checks(out, prob, on_off, settings, study, (point.get("time_s") or 0.0) + time.perf_counter() - t0)


def _resimulated(out, on_off, settings):
    """``out`` with the re-simulated on/off power [W, all legs] (SPEC 5), or None and the reason
    (``resimulation_failed``) where the exact model under the optimal angles leaves the cycle (an
    open-loop unstable orbit: in a sweep from scratch, the branch without activation dynamics
    followed back to 60-110 rpm).  Such a point stays solved but does not count for the optimal
    cadence; before, it failed after its solve."""
    try:
        power, gap = on_off.resimulate_cycle()
        out["resimulated_on_off_power_W"], out["resimulated_cycle_gap"] = settings.legs * power, gap
    except ForwardSimulationError as exc:
        out["resimulated_on_off_power_W"] = None
        out["resimulation_failed"] = str(exc)
    return out


def one_cycle_within(point, study: "SprintStudySettings"):
    """Whether a point's one-cycle re-simulation ran, reproduced its NLP power within
    ``study.resimulation_tolerance`` and ended within ``study.resimulation_state_tolerance`` of its
    start (points re-simulated before that was recorded: by their power alone)."""
    single, gap = point.get("resimulated_on_off_power_W"), point.get("resimulated_cycle_gap")
    return (single is not None and abs(single / point["on_off_power_W"] - 1) <= study.resimulation_tolerance
            and (gap is None or gap <= study.resimulation_state_tolerance))


def _periodic_orbit_checked(out, on_off, settings, study):
    """``out`` with ``periodic_orbit`` where the one-cycle re-simulation (:func:`_resimulated`)
    stopped, missed the NLP's power or did not return to its start (:func:`one_cycle_within`): the exact
    model's periodic orbit under the same STIM by multiple shooting (``SprintSolution.periodic_orbit``,
    ~20 s), its mean power [W, all legs] and how far its states lie from the collocation's.  An
    open-loop unstable optimum (the upper branch without activation dynamics at 130-170 rpm:
    multipliers of 100-500 a cycle) is a true cycle of the exact model that one cycle from the
    collocation's start leaves; this finds it instead of starting near it."""
    if is_smooth(on_off) or one_cycle_within(out, study):
        out.pop("periodic_orbit", None)
        return out
    try:
        orbit = on_off.periodic_orbit()
    except ForwardSimulationError as exc:
        out["periodic_orbit"] = {"converged": False, "failed": str(exc)}
        return out
    out["periodic_orbit"] = {"power_W": settings.legs * orbit.mean_power, "converged": orbit.converged,
                             "newton_steps": orbit.newton_steps, "largest_defect": orbit.largest_defect,
                             "largest_state_difference": orbit.largest_state_difference,
                             "state_difference_rms": orbit.state_difference_rms,
                             "largest_floquet_multiplier": float(np.abs(orbit.multipliers[0])), "time_s": orbit.time_s}
    return out


# what a point's exact-model checks write (_resimulated, _periodic_orbit_checked)
EXACT_MODEL_KEYS = ("resimulated_on_off_power_W", "resimulated_cycle_gap", "periodic_orbit", "resimulation_failed")


def _exact_error(point):
    """Relative difference of a point's exact-model power (:func:`exact_cycle_power`) from its NLP
    power, or None where there is none (the re-simulation stopped, or its orbit was not found)."""
    p, how = exact_cycle_power(point)
    return None if p is None or how == ORBIT_NOT_FOUND else p / point["on_off_power_W"] - 1.0


def _refined_where_untrusted(out, prob, on_off, settings, study):
    """The on/off optimum to keep: ``on_off``, or its optimum on a mesh
    ``study.refine_untrusted_mesh_factor`` times finer where ``on_off``'s exact power misses by more
    than ``study.resimulation_tolerance`` (and at most ``study.refine_untrusted_max_error``) and the
    refined one's does not (``out`` then describes the refined optimum; ``mesh_refined`` records the
    coarse one and why).  A refinement that fails or misses too is recorded and the coarse optimum
    kept."""
    error = _exact_error(out)
    factor = study.refine_untrusted_mesh_factor
    if (factor is None or is_smooth(on_off) or error is None or abs(error) <= study.resimulation_tolerance
            or abs(error) > study.refine_untrusted_max_error):
        return on_off
    t0 = time.perf_counter()
    fine = IsokineticSprint(replace(settings, max_iter=study.rebalance_max_iter), prob.model).refine_on_off(
        on_off, factor)
    coarse = {k: out.get(k) for k in ("on_off_power_W", "mesh") + EXACT_MODEL_KEYS if k in out}
    record = {"factor": factor, "status": fine.status, "coarse": dict(coarse, exact_power_error=error),
              "reason": f"exact-model power {error:+.2%} off its NLP power on the study's mesh"}
    _log(f"    {out['model']} {out['cadence_rpm']:g} rpm: exact power {error:+.2%} off; on {factor} x the intervals: "
         f"{fine.status}")
    if not fine.success:
        out["mesh_refined"] = dict(record, kept="the study's mesh (the refinement failed)",
                                   time_s=time.perf_counter() - t0)
        return on_off
    trial = {"model": out["model"], "cadence_rpm": out["cadence_rpm"], "on_off_power_W": fine.mean_power_legs}
    _resimulated(trial, fine, settings)
    _periodic_orbit_checked(trial, fine, settings, study)
    fine_error = _exact_error(trial)
    record.update(on_off_power_W=fine.mean_power_legs, exact_power_error=fine_error, time_s=time.perf_counter() - t0)
    if fine_error is None or abs(fine_error) > study.resimulation_tolerance:
        record["kept"] = "the study's mesh (the refined optimum misses too)"
        out["mesh_refined"] = dict(record, refined={k: trial[k] for k in EXACT_MODEL_KEYS if k in trial})
        return on_off
    for k in EXACT_MODEL_KEYS:
        out.pop(k, None)
        if k in trial:
            out[k] = trial[k]
    fine.order_history = getattr(on_off, "order_history", None)
    _describe_optimum(out, fine)
    out["mesh_refined"] = dict(record, kept="the refined mesh")
    return fine


def _describe_optimum(out, on_off):
    """``out`` describing ``on_off`` as the point's optimum (its power, stored seed, solve time,
    status and mesh), where a second stage replaced the first stage's (a rebalance, a refinement)."""
    out.update({"on_off_power_W": on_off.mean_power_legs, "on_off_seed": StoredOnOff.of(on_off).to_dict(),
                "on_off_solve_s": on_off.solve_time, "status": on_off.status, "mesh": on_off.mesh_report()})
    return out


def _bound_and_checks(out, prob, on_off, settings, study, time_so_far):
    """``out`` (a solved point) with its free-STIM bound, re-simulation, energy balance,
    trajectories and switch prices; ``time_so_far`` [s]: of the point until now."""
    t_start = time.perf_counter()
    timing = out["timing_s"]
    t_part = time.perf_counter()
    # the exact model's power first: where it misses, the refined mesh's optimum may take the
    # point's place, and the bound is then solved on its mesh
    if "resimulated_on_off_power_W" not in out:
        _resimulated(out, on_off, settings)
    _periodic_orbit_checked(out, on_off, settings, study)
    on_off = _refined_where_untrusted(out, prob, on_off, settings, study)
    exact_model_s = time.perf_counter() - t_part
    t_part = time.perf_counter()
    # the bound with its own budget (continuation steps have fewer); if it fails the on/off optimum
    # stands, without a bound
    bound = None
    if study.free_stim_after_smooth or not is_smooth(on_off):
        bound = IsokineticSprint(replace(settings, max_iter=study.bound_max_iter), prob.model).solve_free_bound(on_off)
        out.update({"free_bound_status": bound.status, "free_bound_solve_s": bound.solve_time})
    else:
        out["free_bound_status"] = "not solved (SprintStudySettings.free_stim_after_smooth)"
    out["free_power_W"] = bound.mean_power_legs if bound is not None and bound.success else None
    timing["bound"] = time.perf_counter() - t_part
    t_part = time.perf_counter()
    tr = on_off.trajectory(361)
    s = (tr.time_s.to_numpy() - tr.time_s.iloc[0]) / prob.period
    balance = on_off.energy_balance()
    out.update({
        "energy_balance": balance,
        "on_off_deg": on_off.on_off_angles(),
        "trajectory": {"crank_deg": tr.crank_deg.round(3).tolist(), "s": s.tolist(),
                       "tangential_force_N": tr.tangential_force_N.tolist(), "radial_force_N": tr.radial_force_N.tolist(),
                       "crank_power_W": tr.crank_power_W.tolist(),
                       "VAS_ce_velocity_lopt_s": tr.VAS_ce_velocity_lopt_s.tolist(),
                       "VAS_active_state": tr.VAS_active_state.tolist(), "VAS_stim": tr.VAS_stim.tolist()},
        # coincident switches priced to first order: simultaneous, or held together by the order
        "switch_sensitivities": on_off.switch_sensitivities(),
        # collocation nodes on the force-velocity curve's linear tails (None: part of the model)
        "force_velocity_tail_nodes": on_off.force_velocity_tail_nodes(),
    })
    timing["checks"] = time.perf_counter() - t_part + exact_model_s
    timing["rebalance"] = sum((out.get(k) or {}).get("time_s") or 0.0
                              for k in ("mesh_rebalance", "mesh_rebalance_first_stage"))
    out["time_s"] = time_so_far + time.perf_counter() - t_start
    free = (f"free {out['free_power_W']:.0f} W" if out["free_power_W"] is not None
            else f"free STIM: {out['free_bound_status']}")
    out["progress"] = f"on/off {out['on_off_power_W']:.0f} W ({free}), {out['time_s']:.0f} s"
    return out


def run_study(settings: SprintStudySettings, out="results/van_soest", executor=None, log=print, retry_failed=True,
              solve_missing=True, seed_key=None):
    """Solve every (model, cadence) not yet in ``<out>/points`` and write the tables and figures.
    ``retry_failed=False`` keeps stored failures; ``solve_missing=False`` solves nothing (outputs
    from the stored points; the missing ones listed in the summary's ``not_solved``).  ``seed_key``:
    a stored solved point (any cadence) that seeds every point to solve instead of its nearest
    solved neighbour (the standard model's 230 rpm point came from 200 rpm that way)."""
    out = Path(out)
    # the first point to run is the one nearest 120 rpm (solved from the reference guess); the rest
    # follow outwards, each continued from its nearest solved neighbour
    points = [(point_key(m, c), point_args(settings, m, c))
              for m in settings.models for c in sorted(settings.cadences_rpm, key=lambda c: abs(c - 120.0))]
    log(f"sprint study: {len(points)} point(s) ({', '.join(settings.models)}; "
        f"{', '.join(f'{c:g}' for c in settings.cadences_rpm)} rpm), {settings.workers} worker(s)")
    t0 = time.perf_counter()
    if solve_missing and settings.hard_switches:
        harden_smooth_points(points, out / "points", settings, log)
    seeds = None
    if seed_key is not None:
        seed = load_point(out / "points", seed_key)
        if not (seed and seed.get("success")):
            raise ValueError(f"no solved point {seed_key!r} in {out / 'points'} to seed from: give a stored point's key "
                             f"(e.g. standard_200rpm).")
        seeds = {k: seed for k, _ in points}
    own = dict(points)
    stored = stored_points(out / "points", settings)  # this formulation's, from earlier runs
    if solve_missing:
        # stored points outside this run seed it too: one new cadence continues from its stored
        # neighbour instead of a cold start
        neighbours = {k: (a, r) for k, (a, r) in stored.items() if k not in own}
        # each point's bound and checks as a task of its own: its neighbours need only its optimum
        # (in the sweep from scratch of 2026-12-17 the chain 120 -> 240 rpm without activation
        # dynamics waited 20-35 s a point for them)
        results = run_sweep(points, partial(solve_point, study=settings, checks_apart=True), out / "points",
                            executor=executor, workers=settings.workers,
                            distance=partial(distance, no_activation_from=settings.no_activation_from,
                                             anchors_rpm=_anchors(settings)),
                            log=log, retry_failed=retry_failed, current=is_current, seeds=seeds, neighbours=neighbours,
                            first=first_points(points, _anchors(settings)), finish=partial(finish_point, study=settings),
                            warm_up=warm_up_tasks(settings),
                            after=anchor_waits(settings),
                            **({"follow_up": partial(follow_new_branch, grid=tuple(sorted(settings.cadences_rpm))),
                                "accept": accept_branch} if settings.follow_new_branches else {}))
    else:  # already read by stored_points where of this formulation
        results = {k: stored[k][1] if k in stored else load_point(out / "points", k) for k, _ in points}
    # the tables cover every stored point of this formulation, not only this run's (a one-cadence
    # run used to overwrite the sweep's table with its single row)
    table_points = {**{k: r for k, (_, r) in stored.items() if k not in own}, **results}
    shown = [r for r in table_points.values() if r is not None]
    covered = replace(settings, models=tuple(m for m in MODELS if m in settings.models or any(
                          r.get("model") == m for r in shown)),
                      cadences_rpm=tuple(sorted({float(c) for c in settings.cadences_rpm}
                                                | {float(r["cadence_rpm"]) for r in shown})))
    summary = write_outputs(table_points, covered, out, time.perf_counter() - t0)
    summary["not_solved"] = [k for k, r in results.items() if r is None]
    if summary["not_solved"]:  # also on disk: a reader of summary.json sees the gaps
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    log(f"wrote {out}/: " + "; ".join(f"{m}: best {v['optimal_cadence_rpm']:g} rpm, {v['max_power_W']:.0f} W"
                                       + (" (at the edge of the solved cadences)" if v["optimum_at_sweep_edge"] else "")
                                       + (f", best re-simulated {v['best_resimulated_cadence_rpm']:g} rpm, "
                                          f"{v['best_resimulated_power_W']:.0f} W"
                                          if v.get("best_resimulated_cadence_rpm") != v["optimal_cadence_rpm"] else "")
                                       for m, v in summary["models"].items() if v.get("optimal_cadence_rpm")))
    return summary


def _branch_start(point):
    """The key of the point a point's branch was followed from: itself if the free-STIM route
    reached it (after a failed walk, or rerouted: :func:`reroute_point`), the active-state route
    started it, or its walk jumped branches (``branch_jump``),
    else ``branch_of`` (replaced from that branch) or ``on_branch`` (continued from a point of it,
    as the seed was when it seeded); None for the sweep's first branch."""
    if point.get("branch_of"):
        return point["branch_of"]
    if point.get("route") in (FREE_ROUTE, ACTIVE_STATE_ROUTE, REROUTED) or point.get("branch_jump"):
        return point.get("key")
    return point.get("on_branch")


def branch_jump(seed, cadence_rpm, power_W, per_rpm, steps=()):
    """A record of the jump if a walk from ``seed`` (a solved point of the same model) to
    ``cadence_rpm`` reached more power than the seed's by more than ``per_rpm`` per rpm of the walk,
    or if one of its ``steps`` (continue_on_off's records) converged onto another branch by its
    longer budget (``branch_change``) or gained more than ``per_rpm`` per rpm of that step (None:
    off); else None.  Along a branch the power changes by at most ~1.2 % per rpm (60 -> 70 rpm,
    both models); a walk that landed on another branch can gain
    far more (without activation dynamics 220 -> 230 rpm: 1405 -> 1914 W), and its neighbours may
    be better there too.  (A walk of 20 rpm whose last 10 jumped gained less per rpm of the whole
    walk: 210 -> 230 rpm, 1481 -> 1885 W, 1.4 % per rpm.)"""
    d = abs(float(cadence_rpm) - float(seed["cadence_rpm"]))
    change = power_W / seed["on_off_power_W"] - 1.0
    if per_rpm is None or d <= 0:
        return None
    # step by step: a 30 rpm walk (200 -> 230 rpm without activation dynamics, 1529 -> 1888 W) that
    # jumped in one 2.5 rpm step gained 0.8 % per rpm of the whole walk
    at, last = None, seed["on_off_power_W"]
    for s in steps or ():
        if (not s.get("success") or s.get("mean_power_W") is None or s.get("from_rpm") is None
                or abs(s["cadence_rpm"] - s["from_rpm"]) < 1e-9):  # (not a step in cadence: no slope)
            continue
        if s.get("branch_change") or s["mean_power_W"] / last - 1.0 > per_rpm * abs(s["cadence_rpm"] - s["from_rpm"]):
            at = s["cadence_rpm"]
            break
        last = s["mean_power_W"]
    if change <= per_rpm * d and at is None:
        return None
    out = {"from": seed.get("key"), "power_change": change, "cadence_change_rpm": d, "threshold_per_rpm": per_rpm}
    if at is not None:
        out["jump_at_rpm"] = at
    return out


def follow_new_branch(key, point, results, grid):
    """``run_sweep``'s follow-up: [(key, seed)] of points to solve again from another branch.
    From a point the free-STIM route reached, its neighbours on the cadence ``grid`` (both sides);
    from a point that replaced one by following a branch, the next one away from where the branch
    started; and a point solved beside a branch it is not on, from its neighbour on that branch
    (solved in parallel, it could not be seeded by it).  Failed neighbours are tried too, and a
    failed point asks to be solved from each solved neighbour.  A failed point with a ``waypoint``
    (its walk changed branch, then failed: :func:`_waypoint`) asks for the grid neighbours of the
    waypoint on either side, past the point itself, from the waypoint."""
    model = point.get("model")
    grid = [float(c) for c in grid]
    hits = [i for i, c in enumerate(grid) if abs(c - float(point.get("cadence_rpm", np.nan))) < 1e-9]
    if not hits or model is None:
        return []
    i = hits[0]

    def at(j):
        return (point_key(model, grid[j]), results.get(point_key(model, grid[j]))) if 0 <= j < len(grid) else (None, None)

    def away(j, start, from_j):  # whether j lies beyond from_j, seen from the branch's start
        c0 = (results.get(start) or {}).get("cadence_rpm")
        return c0 is not None and (abs(c0 - grid[from_j]) < 1e-9 or (grid[j] - grid[from_j]) * (grid[from_j] - c0) > 0)

    out = []
    start = _branch_start(point) if point.get("success") else None
    for j in (i - 1, i + 1):
        k2, nb = at(j)
        if nb is None:
            continue
        if start is not None and _branch_start(nb) != start and away(j, start, i):
            out.append((k2, dict(point, branch_of=start, follows_branch=True, solved_already=bool(nb.get("success")))))
        elif point.get("success") and not nb.get("success"):
            # a failed neighbour from this point, on this point's branch (None: the first): in a
            # sweep from scratch the walk 120 -> 130 rpm without activation dynamics failed where
            # the walk to 140 passed 130 (127.5 -> 132.5 rpm), and 130 was never tried from 140
            out.append((k2, dict(point, branch_of=start, follows_branch=True)))
        s2 = _branch_start(nb) if nb.get("success") else None
        if s2 is not None and s2 != start and away(i, s2, j):
            out.append((key, dict(nb, branch_of=s2, follows_branch=True, solved_already=bool(point.get("success")))))
        elif not point.get("success") and nb.get("success"):
            # a failed point from each solved neighbour (run_sweep skips the one it failed from):
            # in a sweep from scratch the walk 220 -> 240 rpm without activation dynamics failed
            # 0.625 rpm short while 230, solved beside it, had reached another branch
            out.append((key, dict(nb, branch_of=s2 or k2, follows_branch=True)))
    waypoint = (point.get("waypoint") or {}).get("result") if not point.get("success") else None
    if waypoint:  # its grid neighbours on either side (past the failed point itself), solved or failed
        c = waypoint["cadence_rpm"]
        below = [j for j in range(len(grid)) if grid[j] < c - 1e-9 and j != i]
        above = [j for j in range(len(grid)) if grid[j] > c + 1e-9 and j != i]
        for j in ([max(below)] if below else []) + ([min(above)] if above else []):
            k2, nb = at(j)
            if nb is not None:
                out.append((k2, dict(waypoint, follows_branch=True, solved_already=bool(nb.get("success")))))
    return out


def accept_branch(new, old, seed):
    """``run_sweep``'s accept for :func:`follow_new_branch` (its seeds name their branch's start in
    ``branch_of``): the point solved from the other branch
    replaces ``old`` where it solved and its on/off power is higher (both NLP optima of the same
    problem; the re-simulation check follows as for every point), unless the exact model leaves
    its cycle (``resimulation_failed``, re-simulated at once for a revisit) where ``old``'s did not,
    with the replaced one kept in short under ``other_branch``."""
    if not new.get("success"):
        return None
    if old and old.get("success") and not new["on_off_power_W"] > old["on_off_power_W"] * (1.0 + 1e-9):
        return None
    if old and old.get("success") and _leaves_its_cycle(new, old):
        return None  # the branch is not followed past it
    out = dict(new, branch_of=seed["branch_of"])  # (None: a failed point solved from the first branch)
    if old and old.get("success"):
        out["other_branch"] = _replaced_summary(old)
    return out


def _leaves_its_cycle(new, old):
    """Whether the exact model leaves ``new``'s cycle (its re-simulation stopped) and not the
    solved ``old``'s: then ``new`` does not replace ``old``, whatever its power (accept_branch and
    follow_branch; an untrusted point must not displace a trusted one of the same cadence)."""
    return bool(new.get("resimulation_failed")) and not old.get("resimulation_failed")


def _replaced_summary(point):
    """What a point replaced by another branch keeps of its old solution (``other_branch``): its
    continuation too, which :func:`hatze_rate_table` reads for a replaced homotopy point."""
    return {k: point.get(k) for k in ("cadence_rpm", "on_off_power_W", "resimulated_on_off_power_W", "on_off_deg",
                                      "seeded_by", "route", "continuation")}


def compile_ahead(model, formulation):
    """Compile the node functions of one formulation of ``model`` into the disk cache (a sweep's
    warm-up, :func:`problems.sweep.run_sweep`'s ``warm_up``); returns what was compiled."""
    t0 = time.perf_counter()
    stats = IsokineticSprint(SprintSettings(activation_dynamics=MODELS[model])).compile_ahead(formulation)
    return f"{model} {formulation}: {stats['compiled']} compiled in {time.perf_counter() - t0:.0f} s"


def warm_up_tasks(settings: "SprintStudySettings"):
    """What a sweep's idle worker compiles while the first point solves alone, in the order the
    sweep needs it: the standard model's phases (the first point's on/off), the free STIM that
    starts the model without activation dynamics (``no_activation_start="active_state"``; the smooth
    switches of the Hatze-rate homotopy with "hatze_rate"), that model's phases, then the free-STIM
    bounds of both.  In a sweep from scratch that worker was idle for ~45 s; each formulation
    compiles in 7-12 s.  None where compilation is off."""
    from ocp.compiled import enabled

    if not enabled():
        return []
    kinds = [("standard", "on_off")] if "standard" in settings.models else []
    if "no_activation_dynamics" in settings.models:
        start = (("no_activation_dynamics", "free") if settings.no_activation_start == "active_state"
                 else ("standard", "smooth"))
        kinds += [start, ("no_activation_dynamics", "on_off")]
        if settings.no_activation_start != "active_state" and _anchors(settings):
            kinds.append(("no_activation_dynamics", "free"))  # the active-state anchors' free STIM
    kinds += [(m, "free_bound") for m in settings.models]  # (the bounds come last in a sweep)
    return [partial(compile_ahead, m, f) for m, f in kinds]


def _anchors(settings):
    """The active-state anchors of a study: its cadences in ``active_state_anchors_rpm``, if it
    solves both models."""
    if not {"standard", "no_activation_dynamics"} <= set(settings.models):
        return ()
    return tuple(c for c in settings.active_state_anchors_rpm if _among(c, settings.cadences_rpm))


def anchor_waits(settings):
    """``run_sweep``'s ``after``: each active-state anchor starts once the standard point of its
    cadence is solved (or has failed; then it is seeded as any point is).  Without it, in a sweep
    from scratch, it started as soon as the standard 120 rpm point was solved, from that point: a
    walk of the standard model to the anchor's cadence, then the Hatze-rate homotopy there."""
    return {point_key("no_activation_dynamics", c): [point_key("standard", c)] for c in _anchors(settings)}


def _among(cadence_rpm, cadences_rpm):
    return any(abs(cadence_rpm - c) < 1e-9 for c in cadences_rpm)


def first_points(points, anchors_rpm=()):
    """The key of each model's point nearest 120 rpm, and of the points of the model without
    activation dynamics at ``anchors_rpm`` (active-state anchors): every other point of its model
    is continued from one of them, so each starts as soon as its seed is solved."""
    nearest = {}
    for key, args in points:
        m, d = args["model"], abs(args["cadence_rpm"] - 120.0)
        if m not in nearest or d < nearest[m][0]:
            nearest[m] = (d, key)
    more = [key for key, args in points if args["model"] == "no_activation_dynamics"
            and _among(args["cadence_rpm"], anchors_rpm)]
    return [key for _, key in nearest.values()] + [k for k in more if k not in [v[1] for v in nearest.values()]]


def stored_points(folder, settings: SprintStudySettings):
    """{key: (args, point)} of every point stored in ``folder`` whose formulation is that of the
    study ``settings`` (solved or failed; other formulations left out)."""
    found = {}
    for f in sorted(Path(folder).glob("*.json")):
        r = load_point(folder, f.stem)
        if not r or r.get("model") not in MODELS or r.get("cadence_rpm") is None:
            continue
        args = point_args(settings, r["model"], r["cadence_rpm"])
        if is_current(args, r):
            found[f.stem] = (args, r)
    return found


def follow_branch(settings: SprintStudySettings, start_key, out="results/van_soest", log=print):
    """Walk the stored point ``start_key`` through the other cadences of ``settings`` of its model,
    nearest first on each side, each seeded by the last point of this walk.  Continuation keeps a
    sweep on one local optimum; from a point on another branch this finds where that branch gives
    more power, compared as re-simulated (exact model, hard switches).  Where it does, its point
    replaces the stored one (kept, in short, under
    ``other_branch``); a side ends where the walk fails or gives less power than the stored point.
    A point this walk wrote before is taken as it is (a killed run resumes): one whose
    ``branch_start_W`` is the start's on/off power, so that the points of a branch walked from an
    earlier solution of the same start (replaced since: :func:`reroute_point`) are walked again,
    not taken as this branch's.  Returns the keys replaced.  (Without activation dynamics the
    sweep from 120 rpm stayed on a branch that a walk from 230 rpm beat by 40-450 W, re-simulated,
    at 130-220 rpm.)"""
    folder = Path(out) / "points"
    start = load_point(folder, start_key)
    if not (start and start.get("success")):
        raise ValueError(f"no solved point {start_key!r} in {folder}: solve it first (cyclingocp sprint --sweep ...).")
    model, c0 = start["model"], start["cadence_rpm"]
    replaced = []
    for side in (sorted(c for c in settings.cadences_rpm if c < c0)[::-1],
                 sorted(c for c in settings.cadences_rpm if c > c0)):
        seed = start
        for c in side:
            key = point_key(model, c)
            stored = load_point(folder, key)
            if (stored and stored.get("success") and stored.get("branch_of") == start_key
                    and stored.get("branch_start_W") == start["on_off_power_W"]):
                seed = stored  # walked by an earlier run from this start: resume from it
                continue
            args = point_args(settings, model, c)
            r = solve_point(args, seed=seed, study=settings)
            r["key"] = key
            better = r.get("success") and (not (stored and stored.get("success"))
                                           or (_exact_power(r) > _exact_power(stored)
                                               and not _leaves_its_cycle(r, stored)))
            log(f"  branch of {start_key} at {c:g} rpm: "
                + (f"{_exact_power(r):.1f} W re-simulated" if r.get("success") else r.get("status", "failed"))
                + (f" against the stored {_exact_power(stored):.1f} W" if stored and stored.get("success") else "")
                + (": replaces it" if better else ": branch ends here"))
            if not better:
                break
            if stored and stored.get("success"):
                r["other_branch"] = _replaced_summary(stored)
            r["branch_of"], r["branch_start_W"] = start_key, start["on_off_power_W"]
            write_point(folder, key, r)
            replaced.append(key)
            seed = r
    return replaced


def reroute_point(settings: SprintStudySettings, key, out="results/van_soest", log=print):
    """The stored point ``key`` solved again by free STIM at its own cadence, started at its on/off,
    and on/off from that free optimum in the switch order it gives (:func:`_on_off_by_free_stim`).
    A walk in cadence keeps its switch order; where that order is trapped (switches that coincide
    and would gain by exchanging: ``coincident_switches.csv``) this can reach another local optimum.
    The new point replaces the stored one if its re-simulated power is higher (the old one kept in
    short under ``other_branch``) and is then walked through the other cadences of ``settings``
    (:func:`follow_branch`).  Returns the keys replaced.  (Standard model at 80 rpm, from the point
    of the sweep: 1105.2 -> 1124.8 W in 29 s, free STIM 124 iterations, on/off 18.)"""
    folder = Path(out) / "points"
    stored = load_point(folder, key)
    if not (stored and stored.get("success")):
        raise ValueError(f"no solved point {key!r} in {folder}: solve it first (cyclingocp sprint --sweep ...).")
    if stored.get("on_off_seed") is None:
        raise ValueError(f"{key!r} has no stored on/off optimum (on_off_seed) to start from: solve it again first.")
    if stored["on_off_seed"].get("formulation", "phases") != "phases":
        raise ValueError(f"{key!r} has smooth switches: run cyclingocp sprint on it once (turns it into phases), "
                         f"then reroute it.")
    r = solve_point(point_args(settings, stored["model"], stored["cadence_rpm"]), seed=dict(stored, key=key),
                    study=settings, reroute=True)
    r["key"] = key
    better = r.get("success") and _exact_power(r) > _exact_power(stored) and not _leaves_its_cycle(r, stored)
    log(f"  {key} rerouted: " + (f"{_exact_power(r):.1f} W re-simulated" if r.get("success") else r.get("status", "failed"))
        + f" against the stored {_exact_power(stored):.1f} W" + (": replaces it" if better else ": kept as it was"))
    if not better:
        return []
    r.pop("branch_of", None)  # the start of a branch of its own (_branch_start)
    r["other_branch"] = _replaced_summary(stored)
    write_point(folder, key, r)
    return [key] + follow_branch(settings, key, out, log)


def _between_trusted(cadence, grid, trusted):
    """Whether both neighbours of ``cadence`` in the sorted sweep ``grid`` are ``trusted``."""
    grid = sorted(float(c) for c in grid)
    i = int(np.argmin(np.abs(np.asarray(grid) - cadence)))
    return 0 < i < len(grid) - 1 and all(np.any(np.isclose(trusted, grid[j])) for j in (i - 1, i + 1))


def exact_cycle_power(point):
    """(a point's mean power [W, all legs] in the exact model under its on/off angles with hard
    switches, how it was found): on its periodic orbit where one cycle from the collocation's start
    did not pass (:func:`one_cycle_within`) and the orbit was found (:func:`_periodic_orbit_checked`), else that
    one cycle ("one cycle"; None if it stopped or was not run; :data:`ORBIT_NOT_FOUND` where the
    orbit was looked for and not found)."""
    orbit = point.get("periodic_orbit")
    if orbit is not None and orbit.get("converged"):
        return orbit["power_W"], "periodic orbit"
    return point.get("resimulated_on_off_power_W"), ("one cycle" if orbit is None else ORBIT_NOT_FOUND)


# a point whose one cycle did not pass and whose periodic orbit was not found: not trusted
ORBIT_NOT_FOUND = "one cycle; its periodic orbit not found"


def _exact_power(point):
    """:func:`exact_cycle_power`, or the NLP's own power if there is none."""
    p = exact_cycle_power(point)[0]
    return point["on_off_power_W"] if p is None else p


def harden_smooth_points(points, folder, study: SprintStudySettings, log=print):
    """Stored points solved with smooth switches solved again with phases (hard switches, exact),
    each seeded by itself (``continue_on_off``'s conversion at its own cadence).  The smooth result
    stays in the point as ``smooth_switches`` and its continuation steps (the Hatze-rate homotopy)
    before the new one; a failed conversion leaves the point as it was."""
    for key, args in points:
        old = load_point(folder, key)
        if not (old and old.get("success") and (old.get("on_off_seed") or {}).get("formulation") == "smooth"):
            continue
        log(f"  {key}: smooth switches -> phases (hard switches)")
        new = solve_point(args, seed=dict(old, key=key), study=study)
        if not new.get("success") or new["on_off_seed"].get("formulation", "phases") != "phases":
            log(f"  {key}: kept smooth ({new.get('status')})")
            continue
        new["continuation"] = old.get("continuation", []) + new.get("continuation", [])
        new["smooth_switches"] = {k: old.get(k) for k in ("on_off_power_W", "resimulated_on_off_power_W", "on_off_deg",
                                                          "energy_balance", "time_s")}
        new["key"] = key
        write_point(folder, key, new)
        log(f"  {key}: {new.get('progress')}")


def ce_velocity_of_max_power(muscles, index):
    """CE shortening velocity [l_opt/s] (negative) at which the force-velocity curve at q = 1,
    l_CE = l_opt gives maximal power."""
    from scipy.optimize import minimize_scalar

    def neg_power(v):
        f = muscles.ce_force(np.ones(muscles.n), np.ones(muscles.n), np.full(muscles.n, v))[index]
        return f * v  # power = -F v for v < 0

    r = minimize_scalar(neg_power, bounds=(-12.0, -0.01), method="bounded")
    return float(r.x)


def hatze_rate_table(point):
    """Power vs Hatze's rate constant m along the homotopy that reached ``point`` (a point of the
    model without activation dynamics seeded by the standard model): m [1/s], the calcium time
    constant 1/m [ms], smooth on/off power [W, two legs]; None if the point has no such steps."""
    if not (point and point.get("success")):
        return None
    if not any("hatze_m" in st for st in point.get("continuation", [])):
        point = point.get("other_branch") or {}  # replaced by another branch (follow_branch): its homotopy
    rows = []
    for st in point.get("continuation", []):
        label = str(st.get("hatze_m", ""))
        c = point.get("cadence_rpm")
        # phases at the end (hard switches at the point's own cadence, seeded by the smooth optimum)
        exact = (st.get("formulation") == "on_off" and not label and c is not None and "from_formulation" not in st
                 and st.get("cadence_rpm") == st.get("from_rpm") == c)
        if not (label or exact) or not st.get("success"):
            continue
        m = None if exact or label.startswith("gamma") else float(label.split()[0])  # None: gamma = c STIM
        every = st.get("stages", []) + [st]  # a step solved in stages counts all of them

        def total(k):
            return None if st.get(k) is None else sum(float(x.get(k) or 0.0) for x in every)
        rows.append({"hatze_m_per_s": m, "calcium_time_constant_ms": 0.0 if m is None else 1e3 / m,
                     "switches": "hard (phases)" if exact or st.get("hard_switches") else "smooth",
                     "on_off_power_W": st["mean_power_W"],
                     "iterations": None if st.get("iterations") is None else int(total("iterations")),
                     "solve_time_s": total("build_and_solve_time_s")})
    return pd.DataFrame(rows) if rows else None


def coincident_switch_table(results):
    """One row per collapsed on/off phase of each solved point that priced its switches
    (``switch_sensitivities``, SprintSolution.switch_sensitivities): the two switches, their crank
    angle, and the first-order power change [W, two legs] per crank degree of opening the phase as
    it is and with the switches exchanged.  ``verdict``: "simultaneous" where both cost more than
    SprintSettings.order_update_min_gain_W_per_deg (the optimum switches them together), "held by
    the order" where the exchange gains more than that (the phase order keeps them together; an
    order update would move them), else "flat".  None if no point has them."""
    rows = []
    for r in results.values():
        for d in (r or {}).get("switch_sensitivities") or []:
            rows.append({"model": r["model"], "cadence_rpm": r["cadence_rpm"], "first_switch": d["switches"][0],
                         "second_switch": d["switches"][1], "crank_deg": d["crank_deg"],
                         "open_W_per_deg": d["open_W_per_deg"], "swapped_W_per_deg": d["swapped_W_per_deg"],
                         "verdict": _verdict(d)})
    return pd.DataFrame(rows).sort_values(["model", "cadence_rpm", "crank_deg"], kind="stable") if rows else None


def _verdict(d, tol=SprintSettings.order_update_min_gain_W_per_deg):
    if d["swapped_W_per_deg"] > tol:
        return "held by the order"
    return "simultaneous" if max(d["open_W_per_deg"], d["swapped_W_per_deg"]) < -tol else "flat"


def write_outputs(results, settings, out: Path, wall_time):
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for key, r in results.items():
        if r is None:
            continue
        rows.append({"model": r.get("model"), "cadence_rpm": r.get("cadence_rpm"), "success": bool(r.get("success")),
                     "status": r.get("status"),
                     # phases (hard switches) or smooth switches (build_smooth_on_off)
                     "formulation": ((r.get("on_off_seed") or {}).get("formulation", "phases") if r.get("success")
                                     else None),
                     "on_off_power_W": r.get("on_off_power_W"),
                     # the study's, or more where the exact model asked for it (mesh_refined)
                     "intervals": (r.get("mesh") or {}).get("intervals"),
                     "free_power_W": r.get("free_power_W"), "resimulated_on_off_power_W": r.get("resimulated_on_off_power_W"),
                     **dict(zip(("exact_power_W", "resimulation_method"), exact_cycle_power(r))),
                     "vasti_on_deg": (r.get("on_off_deg") or {}).get("VAS", [None, None])[0],
                     "vasti_off_deg": (r.get("on_off_deg") or {}).get("VAS", [None, None])[1],
                     "time_s": r.get("time_s")})
    table = pd.DataFrame(rows).sort_values(["model", "cadence_rpm"])
    # relative error of the exact model's power (one cycle, or the periodic orbit where one cycle
    # missed); a solved point outside the tolerance is not trusted
    err = table.exact_power_W.astype(float) / table.on_off_power_W.astype(float) - 1.0
    table["resimulation_error"] = err
    table["resimulation_ok"] = (table.success & (err.abs() <= settings.resimulation_tolerance)
                                & (table.resimulation_method != ORBIT_NOT_FOUND))
    table.to_csv(out / "power_cadence.csv", index=False, float_format="%.6g")
    summary = {"wall_time_s": wall_time, "settings": asdict(settings), "models": {},
               "failed_points": [k for k, r in results.items() if r is not None and not r.get("success")],
               "power_reported_for": "two legs (single-leg model doubled, as van Soest & Casius)",
               # (None: the re-simulation itself failed, resimulation_failed in the point)
               "points_failing_resimulation": {
                   point_key(r.model, r.cadence_rpm): None if pd.isna(r.resimulation_error) else float(r.resimulation_error)
                   for r in table[table.success & ~table.resimulation_ok].itertuples()},
               "resimulation_tolerance": settings.resimulation_tolerance}
    from .van_soest_casius import build_model

    vmodel = build_model()
    v_opt = ce_velocity_of_max_power(vmodel.muscles, list(vmodel.names).index("VAS"))
    for m in settings.models:
        ok = table[(table.model == m) & table.resimulation_ok]
        exact = table[(table.model == m) & table.success & table.exact_power_W.notna()]
        # each re-simulated power is the exact model's power for one feasible on/off pattern: a
        # lower bound of that cadence's optimum, trusted or not
        best_exact = {} if exact.empty else {
            "best_resimulated_cadence_rpm": float(exact.loc[exact.exact_power_W.astype(float).idxmax()].cadence_rpm),
            "best_resimulated_power_W": float(exact.exact_power_W.astype(float).max())}
        if best_exact:
            best_exact["best_resimulated_at_sweep_edge"] = not _between_trusted(
                best_exact["best_resimulated_cadence_rpm"], settings.cadences_rpm, exact.cadence_rpm)
        if ok.empty:
            summary["models"][m] = {"optimal_cadence_rpm": None, **best_exact}
            continue
        best = ok.loc[ok.on_off_power_W.idxmax()]
        summary["models"][m] = {"optimal_cadence_rpm": float(best.cadence_rpm), "max_power_W": float(best.on_off_power_W),
                                "free_power_at_optimum_W": (None if pd.isna(best.free_power_W)
                                                            else float(best.free_power_W)),
                                # inside only between two trusted neighbours of the sweep's grid (a
                                # missing, failed or untrusted neighbour may hide more power)
                                "optimum_at_sweep_edge": not _between_trusted(best.cadence_rpm, settings.cadences_rpm,
                                                                              ok.cadence_rpm),
                                "cadences_solved": int(((table.model == m) & table.success).sum()),
                                "cadences_trusted": int(len(ok)), **best_exact}
    summary["vasti_ce_velocity_of_max_power_lopt_s"] = v_opt
    r120 = {m: results.get(point_key(m, 120.0)) for m in settings.models}
    for m, r in r120.items():
        if r and r.get("success"):
            pd.DataFrame([{"muscle": k, "onset_deg": v[0], "offset_deg": v[1]} for k, v in r["on_off_deg"].items()]) \
                .to_csv(out / ("stim_120rpm.csv" if m == "standard" else f"stim_120rpm_{m}.csv"), index=False,
                        float_format="%.3f")
    coincident = coincident_switch_table(results)
    if coincident is not None:
        coincident.to_csv(out / "coincident_switches.csv", index=False, float_format="%.4g")
    rate = hatze_rate_table(results.get(point_key("no_activation_dynamics", 120.0)))
    if rate is not None:
        rate.to_csv(out / "hatze_rate_120rpm.csv", index=False, float_format="%.6g")
        summary["hatze_rate_120rpm"] = [{k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in r.items()}
                                        for r in rate.to_dict(orient="records")]
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    from .sprint_figures import make_figures

    make_figures(results, table, summary, settings, out)
    return summary
