"""Isokinetic sprint pedalling (van Soest & Casius 2000) at 120 rpm: SPEC 5 properties of the optimum."""
import json
from dataclasses import replace

import numpy as np
import pytest

from ocp import Transcription
from problems.sprint import IsokineticSprint, SprintSettings, pattern_of_phases


@pytest.fixture(scope="module")
def solved():
    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    res = prob.solve()
    assert res["free"].success, res["free"].status
    assert res["on_off"].success, res["on_off"].status
    return prob, res


def test_on_off_power_at_most_free_power(solved):
    _, res = solved
    assert res["on_off"].mean_power <= res["free"].mean_power * (1 + 1e-6)
    assert res["on_off"].mean_power > 0.9 * res["free"].mean_power  # bang-bang is near the bound


def test_resimulation_reproduces_mean_power(solved):
    """Hard on/off switches on the exact (unsmoothed) model, scipy Radau: within 0.5 %."""
    _, res = solved
    for kind in ("on_off", "free_uniform_mesh"):
        p = res[kind].resimulate()
        assert p == pytest.approx(res[kind].mean_power, rel=5e-3), kind


def test_resimulation_functions_are_the_exact_model(solved):
    """The re-simulation's packed (and, with a compiler, compiled) dynamics and Jacobian give what
    the exact model's Functions give, at states and STIM along the optimum."""
    prob, res = solved
    F, J = prob._functions["forward"], prob._functions["forward_jac"]
    packed, packed_jac, both = prob._forward_functions()
    sol = res["on_off"]
    rng = np.random.default_rng(0)
    for t in np.linspace(0.0, prob.period, 7)[:-1]:
        x, u = sol.state_at(t), rng.uniform(0.0, 1.0, prob.n)
        dx, power = F(t, x, u, prob.omega)
        out = np.array(packed(np.concatenate(([t], x, u, [prob.omega])))).ravel()
        assert np.allclose(out, np.append(np.array(dx).ravel(), float(power)), rtol=1e-12, atol=1e-12)
        jac = np.array(packed_jac(np.concatenate(([t], x, u, [prob.omega]))))
        assert np.allclose(jac, np.array(J(t, x, u, prob.omega)), rtol=1e-12, atol=1e-9)
        stacked = np.array(both(np.concatenate(([t], x, u, [prob.omega])))).ravel()
        assert np.array_equal(stacked, np.concatenate([out, jac.ravel(order="F")]))


def test_energy_bookkeeping_closes(solved):
    """Muscle work + passive work = crank work + change of segment energy over the cycle."""
    _, res = solved
    for kind in ("on_off", "free"):
        b = res[kind].energy_balance()
        assert abs(b["imbalance_J"]) < 1e-3 * b["muscle_work_J"], (kind, b)
        assert abs(b["segment_energy_change_J"]) < 1e-6 * b["muscle_work_J"]  # periodic
        assert b["worst_power_residual_W"] < 1e-6 * np.abs(b["crank_work_J"])


def test_collapsed_phases_price_their_switches(solved):
    """No free collapsed phase of the optimum gains power by opening as it is (it sits at its
    zero-length bound: KKT); a phase held at its collapsed length (frozen: no bound multiplier to
    balance it) gains a negligible amount.  Exchanging its two switches keeps every phase in its
    place (event j still starts phase j) and changes the pattern of that phase only.  The order
    update was priced first."""
    prob, res = solved
    on = res["on_off"]
    sens = on.switch_sensitivities()
    assert sens, "the 120 rpm optimum has coincident switches"
    angles = on.on_off_angles()
    for s in sens:
        spec = on.ocp.phases[s["phase"]].duration_spec
        if spec.lower < spec.upper:
            assert s["open_W_per_deg"] < 1e-3, s
        else:  # (0.002 W/deg at 120 rpm, 1.5e-6 of the power)
            assert s["open_W_per_deg"] < 1e-5 * on.mean_power_legs, s
        muscle, which = s["switches"][0].split()
        assert s["crank_deg"] == pytest.approx(angles[muscle][0 if which == "on" else 1], abs=1e-9)
        k = s["phase"]
        ev = on.swapped_events(k)
        assert [e[0] for e in ev] == pytest.approx([ps.start_time for ps in on.solution.phases], abs=1e-12)
        old, new = pattern_of_phases(on.ocp.sprint_events, prob.n), pattern_of_phases(ev, prob.n)
        assert [j for j in range(len(ev)) if not np.array_equal(old[j], new[j])] == [k]
        # the price of the exchange from the swapped problem built as its own NLP (the same layout)
        swapped = prob.build_on_off(ev, layout=on.phase_layout(), frozen=on.ocp.sprint_frozen)
        swapped.lift_phase_times = on.ocp.lift_phase_times
        tr, sw = on.solution.transcription, Transcription(swapped, "MX")
        assert sw.same_layout(tr)
        x = on.solution.nlp_vector * tr.variable_scales()
        per_deg = -prob.settings.power_scale_W * prob.settings.legs * prob.period / 360.0
        built = per_deg * sw.lagrangian_gradient(x, on.solution.multipliers[1])[sw.duration_index(k)]
        assert s["swapped_W_per_deg"] == pytest.approx(built, rel=1e-9, abs=1e-9)
    assert any("switch_sensitivities" in h for h in on.order_history)


def test_on_off_is_one_interval_per_muscle(solved):
    prob, res = solved
    ang = res["on_off"].on_off_angles()
    assert set(ang) == set(prob.model.names)
    for on, off in ang.values():
        assert 0 <= on < 360 and 0 <= off < 360
    # extensors work in the downstroke: VAS and GLU are on at some point in 0..90 deg
    tr = res["on_off"].trajectory(361)
    down = (tr.crank_deg > 0) & (tr.crank_deg < 90)
    assert tr.VAS_stim[down].max() == 1 and tr.GLU_stim[down].max() == 1


def test_forward_simulation_from_its_own_start_reaches_the_optimal_power(solved):
    """The paper's method on the optimum: the exact model, the foot free, started away from the
    optimal trajectory (reference foot motion, driven muscles) settles within 0.5 % of its power."""
    prob, res = solved
    on_off = res["on_off"]
    assert prob.forward_power(on_off.on_off_angles(), cycles=3) == pytest.approx(on_off.mean_power, rel=5e-3)


def test_the_optimal_cycle_is_stable_and_reproduced_phase_by_phase(solved):
    """Standard model: each phase re-simulated from the optimum's own state reproduces the power
    within 0.5 %, and the exact model's periodic orbit under the optimal STIM is open-loop stable
    (every Floquet multiplier inside the unit circle), which is why the one-cycle re-simulation and
    the paper's settling check agree; that orbit's power is the NLP's within 0.5 %."""
    _, res = solved
    on_off = res["on_off"]
    assert on_off.resimulate_by_phase() == pytest.approx(on_off.mean_power, rel=5e-3)
    orbit = on_off.periodic_orbit()
    mu = orbit.multipliers
    assert orbit.converged and orbit.mean_power == pytest.approx(on_off.mean_power, rel=5e-3)
    assert mu.size == 2 + 2 * 8 and np.all(np.diff(np.abs(mu)) <= 1e-12)
    assert np.abs(mu[0]) < 1.0


def test_the_variational_sensitivity_is_the_derivative_of_the_exact_simulation(solved):
    """integrate_exact_sensitivity's scaled sensitivity over the optimum's first phase equals the
    central differences of integrate_exact (scipy Radau), and its state and work are
    integrate_exact's, with either integrator (scipy Radau; CVODES, which the periodic orbits use)."""
    prob, res = solved
    on_off = res["on_off"]
    _, segs = on_off._stim_segments()[0]
    x0 = on_off.state_at(segs[0][0])
    dim, scale = on_off._state_scale(x0)
    x_plain, work_plain = prob.integrate_exact(x0, segs)
    fd = np.zeros((dim, dim))
    for j in range(dim):
        h = 1e-5 * scale[j]
        dx = np.zeros_like(x0)
        dx[j] = h
        fd[:, j] = (prob.integrate_exact(x0 + dx, segs)[0][:dim] - prob.integrate_exact(x0 - dx, segs)[0][:dim]) \
            / (2 * h) * scale[j] / scale
    for integrator in ("radau", "cvodes"):
        x, S, work = prob.integrate_exact_sensitivity(x0, segs, scale, integrator=integrator)
        assert np.allclose(x, x_plain, rtol=1e-6, atol=1e-8), integrator
        assert work == pytest.approx(work_plain, rel=1e-6), integrator
        assert np.abs(S - fd).max() <= 1e-3 * max(1.0, np.abs(fd).max()), integrator
    x, work = prob.integrate_exact_arc(x0, segs, integrator="cvodes")  # (the orbits' chord steps)
    assert np.allclose(x, x_plain, rtol=1e-6, atol=1e-8) and work == pytest.approx(work_plain, rel=1e-6)
    with pytest.raises(ValueError, match="integrator must be"):
        prob.integrate_exact_sensitivity(x0, segs, scale, integrator="rk4")


def test_the_upper_branch_without_activation_dynamics_is_open_loop_unstable():
    """The stored 150 rpm optimum of the model without activation dynamics (upper branch): its
    phases re-simulate within 0.5 %, one cycle from its start does not, because its orbit is
    unstable (a multiplier beyond 1: a local error grows along the cycle); the exact model's
    periodic orbit under the same STIM, found by multiple shooting, has the NLP's power within
    0.5 % and lies near the collocation's states."""
    from pathlib import Path

    from problems.sprint_study import resolve_stored_point

    d = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points"
                    / "no_activation_dynamics_150rpm.json").read_text())
    prob, sol = resolve_stored_point(d)
    assert sol.success, sol.status
    assert not prob.settings.activation_dynamics and prob.settings.cadence_rpm == 150.0
    assert sol.mean_power_legs == pytest.approx(d["on_off_power_W"], rel=1e-6)  # the stored optimum itself
    assert resolve_stored_point(dict(d, success=False)) is None
    single, multiple = sol.resimulate(), sol.resimulate_by_phase()
    assert multiple == pytest.approx(sol.mean_power, rel=5e-3)
    assert abs(single / sol.mean_power - 1) > 5e-3
    orbit = sol.periodic_orbit()
    assert orbit.converged and orbit.largest_defect <= 1e-6 and 1 <= orbit.newton_steps <= 5
    assert orbit.mean_power == pytest.approx(sol.mean_power, rel=5e-3)
    # CVODES and chord steps by default: the same orbit as scipy's Radau and Newton steps only
    by_radau = sol.periodic_orbit(integrator="radau", chord_contraction=0.0)
    assert by_radau.converged and by_radau.mean_power == pytest.approx(orbit.mean_power, rel=1e-6)
    assert abs(by_radau.multipliers[0]) == pytest.approx(abs(orbit.multipliers[0]), rel=1e-3)
    assert orbit.state_difference_rms < 0.02  # (scaled: l_CE in l_opt, foot angle in rad)
    assert orbit.multipliers.size == 2 + 8 and np.abs(orbit.multipliers[0]) > 1.0
    assert np.all(np.diff(np.abs(orbit.multipliers)) <= 1e-12)


def test_the_reserve_stage_starts_on_the_foot_dynamics():
    """The reference guess with its reserve moment obeys the foot's equation of motion (the reserve
    is what the guess needs, within its bounds); without it the guess is far off (it needs up to
    ~290 N m), which made the cold chain's first stage chaotic."""
    from problems.sprint import RESERVE_BOUND_NM

    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    g, F, h = prob.reference_guess(), prob._functions, 1e-6
    with_reserve, without, reserve = [], [], []
    for t in np.linspace(0.0, prob.period, 97)[:-1] + 1.3e-3:
        args = [t] + [g[k](t) for k in ("foot_angle", "foot_velocity", "lce_rel", "v_ce", "gamma_rel")]
        target = (g["foot_velocity"](t + h) - g["foot_velocity"](t - h)) / (2 * h)
        reserve.append(g["foot_reserve"](t))
        with_reserve.append(float(F["foot_acceleration"](*args, reserve[-1])) - target)
        without.append(float(F["foot_acceleration"](*args, 0.0)) - target)
    assert max(np.abs(reserve)) < RESERVE_BOUND_NM
    assert max(np.abs(with_reserve)) < 1e-2 * max(np.abs(without))


def test_a_pattern_that_overextends_the_leg_stops_the_forward_simulation():
    from problems.sprint import GUESS_PATTERN_DEG, ForwardSimulationError

    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    with pytest.raises(ForwardSimulationError, match="stopped at t = "):
        prob.forward_power(GUESS_PATTERN_DEG, cycles=2)


def test_a_forward_simulation_stops_at_its_deadline_and_the_baseline_search_keeps_its_budget():
    """integrate_exact's wall-clock deadline (the baseline search's budget within a generation):
    past it the simulation stops with ForwardSimulationError; the baseline objective does not
    simulate past the search's deadline and scores a pattern cut by its per-evaluation cap as a
    failed one (worse than any feasible pattern)."""
    import time

    from benchmarks.sprint_120 import ForwardObjective
    from problems.sprint import ForwardSimulationError

    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    angles = _stored("standard_120rpm")["on_off_deg"]
    with pytest.raises(ForwardSimulationError, match="deadline"):
        prob.forward_power(angles, cycles=1, deadline=time.time())
    x = np.ravel([angles[m] for m in prob.model.names])
    t0 = time.perf_counter()
    assert ForwardObjective(1, deadline=time.time() - 1.0)(x) == 1000.0
    capped = ForwardObjective(1, evaluation_cap_s=1e-3)(x)
    assert 0.0 <= capped <= 1000.0
    assert time.perf_counter() - t0 < 20.0


def test_failed_solve_is_never_an_optimum():
    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0, max_iter=3))
    free = prob.solve_free()
    assert not free.success
    with pytest.raises(Exception, match="failed"):
        free.mean_power


def test_force_velocity_tail_nodes_are_where_the_curves_part_and_carry_little_force(solved):
    """The count of nodes on the linear tails is where ce_force with and without them differ, and
    there (inactive muscles stretched fast) the two differ by little of F_max: the tails that the
    NLP uses for both models hardly change the standard model's forces."""
    prob, res = solved
    on_off = res["on_off"]
    mus, hatze = prob.model.muscles, prob.model.muscles.activation_dynamics
    parted, gap = np.zeros(prob.n, int), 0.0
    for ps in on_off.solution.phases:
        t, v = ps.nodes("v_ce")
        lce = np.atleast_2d(ps.interpolate("lce_rel", t))
        q = np.asarray(hatze.active_state(hatze.c * np.atleast_2d(ps.interpolate("gamma_rel", t)), lce))
        d = np.abs(mus.ce_force(q, lce, v, linear_tails=True) - mus.ce_force(q, lce, v))
        parted += (d > 1e-12).sum(axis=1)
        gap = max(gap, float(d.max()))
    assert on_off.force_velocity_tail_nodes() == dict(zip(prob.model.names, parted.tolist()))
    assert sum(parted) > 0 and gap < 0.05


def test_mesh_doubling(solved):
    """The on/off optimum on twice the intervals (same switch order, seeded by it): mean power
    changes by < 0.5 %."""
    prob, res = solved
    fine = prob.refine_on_off(res["on_off"], factor=2)
    assert fine.success, fine.status
    assert sum(fine.phase_layout()[1]) == 2 * sum(res["on_off"].phase_layout()[1])
    assert fine.mean_power == pytest.approx(res["on_off"].mean_power, rel=5e-3)


def test_the_freed_stage_of_a_mesh_doubling_ends_inside_its_trust_region():
    """The stored 110 rpm point without activation dynamics on twice its intervals: unbounded, with
    IPOPT's second-order corrections, its freed stage ran out of 1500 iterations (2026-12-20).  Now
    its phase durations move within +- remesh_duration_box_deg of where the held stage left them,
    and it ends inside that region (an optimum of the freed problem, not of the region), its mean
    power within SPEC 5's 0.5 % of the stored optimum; the problem's own duration bounds are back."""
    from problems.sprint_study import resolve_stored_point

    prob, on_off = resolve_stored_point(_stored("no_activation_dynamics_110rpm"), max_iter=400)
    assert on_off.success, on_off.status
    fine = prob.refine_on_off(on_off, factor=2)
    assert fine.success, fine.status
    assert fine.duration_box_inside
    assert [st["phase_durations"] for st in fine.stages][0] == "held"
    assert all(st["phase_durations"].startswith("within") for st in fine.stages[1:])
    assert sum(fine.phase_layout()[1]) == 2 * sum(on_off.phase_layout()[1])
    assert fine.mean_power == pytest.approx(on_off.mean_power, rel=5e-3)
    free = [ph.duration_spec for k, ph in enumerate(fine.ocp.phases) if k not in fine.ocp.sprint_frozen]
    assert all(d.lower == 0.0 and d.upper == pytest.approx(prob.period) for d in free)
    rounds = len(fine.stages)  # the held stage, the regions before the last, the last
    reach = prob.settings.remesh_duration_box_deg * (2 ** rounds - 1) / 360 * prob.period
    moved = np.abs(np.asarray(fine.phase_layout()[0]) - np.asarray(on_off.phase_layout()[0]))
    assert np.all(moved <= reach * (1 + 1e-9))
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="remesh_duration_box_deg"):
            SprintSettings(remesh_duration_box_deg=bad)
    with pytest.raises(ValueError, match="remesh_box_rounds"):
        SprintSettings(remesh_box_rounds=0)


def _skewed_counts(on_off):
    """The on/off optimum's interval counts per phase, and a skewed split of the same total: half
    the longest phase's intervals given to the shortest phase, as continuation leaves them."""
    durations, counts = (np.asarray(a) for a in on_off.phase_layout())
    skewed = counts.copy()
    longest, shortest = int(np.argmax(durations)), int(np.argmin(durations))
    moved = counts[longest] // 2
    skewed[longest] -= moved
    skewed[shortest] += moved
    return counts, skewed


def test_a_drifted_mesh_split_is_rebalanced_in_two_stages(solved):
    """The on/off optimum moved onto a skewed split (half the longest phase's intervals given to the
    shortest phase, as continuation leaves them), then rebalanced: intervals in proportion to the
    phase durations, the durations held in stage 1, and the same power and re-simulation within
    SPEC 5's 0.5 %."""
    from problems.sprint import mesh_split

    prob, res = solved
    on_off = res["on_off"]
    counts, skewed = _skewed_counts(on_off)
    drifted = prob.remesh_on_off(on_off, skewed)
    assert drifted.success, drifted.status
    assert drifted.phase_layout()[1] == skewed.tolist()
    assert drifted.stages[0]["phase_durations"] == "held"
    balanced = prob.rebalance_on_off(drifted)
    assert balanced.success, balanced.status
    d = np.asarray(drifted.phase_layout()[0])
    assert balanced.phase_layout()[1] == mesh_split(d, int(skewed.sum())).tolist()
    assert balanced.mesh_report()["largest_interval_deg"] < drifted.mesh_report()["largest_interval_deg"]
    assert balanced.mean_power == pytest.approx(on_off.mean_power, rel=5e-3)
    assert balanced.resimulate() == pytest.approx(balanced.mean_power, rel=5e-3)
    with pytest.raises(ValueError, match="counts"):
        prob.remesh_on_off(on_off, counts[:-1])


def test_a_held_stage_ending_at_a_feasible_point_seeds_the_freed_stage(solved, monkeypatch):
    """IPOPT ended the held stage of three stored rebalances with Feasible_Point_Found, which
    CasADi calls a success: that stage is not an optimum (its solution sealed, not a success), yet
    the periodic response it found seeds stage 2 as an optimum of it would, to the same result."""
    prob, res = solved
    on_off = res["on_off"]
    skewed = _skewed_counts(on_off)[1]
    plain = prob.remesh_on_off(on_off, skewed)
    real = prob._solve

    def feasible_only(kind, ocp, **kw):  # the held stage, as IPOPT ended it there
        out = real(kind, ocp, **kw)
        if len(getattr(ocp, "sprint_frozen", ())) == len(ocp.phases):
            s = out.solution
            s.status, s.success, s.feasible, s._sealed = "Feasible_Point_Found", False, True, True
            out.success, out.status = False, s.status
        return out
    monkeypatch.setattr(prob, "_solve", feasible_only)
    drifted = prob.remesh_on_off(on_off, skewed)
    assert drifted.stages[0]["ipopt_status"] == "Feasible_Point_Found" and not drifted.stages[0]["success"]
    assert drifted.success, drifted.status
    assert drifted.mean_power == pytest.approx(plain.mean_power, rel=1e-9)


def test_a_remesh_without_activation_dynamics_starts_phase_by_phase():
    """The stored 70 rpm point of the model without activation dynamics solved again on 72
    intervals split over its phases: each new phase is guessed from the same phase of the optimum.
    (A guess through the whole cycle gave each phase's last node the next phase's polynomial,
    across a switch where an off muscle recoils at up to ~1000 l_opt/s: the start was 20
    infeasible, and 10 of the sweep's 13 failed rebalances converge since.)"""
    from pathlib import Path

    from problems.sprint_study import resolve_stored_point

    points = Path(__file__).parent.parent / "results" / "van_soest" / "points"
    prob, on_off = resolve_stored_point(json.loads((points / "no_activation_dynamics_70rpm.json").read_text()))
    assert on_off.success, on_off.status
    fine = prob.rebalance_on_off(on_off, 72)
    assert fine.success, fine.status
    held = fine.stages[0]
    assert held["phase_durations"] == "held"
    assert held["start_infeasibility"] < 1.0  # 20 from the whole-cycle guess
    assert sum(fine.phase_layout()[1]) == 72
    assert fine.mean_power == pytest.approx(on_off.mean_power, rel=1e-3)


def test_a_ten_rpm_step_holds_the_phase_durations_first():
    """From the stored 120 rpm point to 130 rpm in one step, in two stages (the phase durations
    stretched and held, then freed): the stored 130 rpm optimum within 0.1 %."""
    from pathlib import Path

    from problems.sprint import StoredOnOff

    points = Path(__file__).parent.parent / "results" / "van_soest" / "points"
    seed = StoredOnOff.from_dict(json.loads((points / "standard_120rpm.json").read_text())["on_off_seed"])
    target = json.loads((points / "standard_130rpm.json").read_text())
    prob = IsokineticSprint(SprintSettings(cadence_rpm=130.0, max_iter=400))
    sol = prob.solve_on_off_continued(seed, update_order=False, durations_held_first=True)
    assert sol.success, sol.status
    assert sol.stages[0]["phase_durations"] == "held" and sol.stages[0]["success"]
    assert sol.mean_power_legs == pytest.approx(target["on_off_power_W"], rel=1e-3)


def test_a_balanced_split_is_kept_without_a_solve():
    from problems.sprint import mesh_split

    class Balanced:
        def phase_layout(self):
            d = [0.1, 0.0, 0.3, 0.1]
            return d, mesh_split(d, 20).tolist()

    prob = IsokineticSprint.__new__(IsokineticSprint)  # no solve may happen: nothing is built
    sol = Balanced()
    assert prob.rebalance_on_off(sol) is sol


def test_a_split_within_the_tolerance_is_kept_and_one_beyond_is_solved(monkeypatch):
    from problems.sprint import mesh_split

    d = [0.1, 0.0, 0.3, 0.1, 0.2]
    balanced = mesh_split(d, 30)

    class Drifted:
        def __init__(self, counts):
            self.counts = counts

        def phase_layout(self):
            return d, list(self.counts)

    one_off = balanced.copy()
    one_off[2] -= 1
    one_off[4] += 1
    two_off = balanced.copy()
    two_off[2] -= 2
    two_off[0] += 2
    prob = IsokineticSprint.__new__(IsokineticSprint)
    remeshed = []
    monkeypatch.setattr(prob, "remesh_on_off", lambda sol, counts, **kw: remeshed.append(list(counts)) or "solved",
                        raising=False)
    kept = Drifted(one_off)
    assert prob.rebalance_on_off(kept, tolerance=1) is kept
    assert prob.rebalance_on_off(Drifted(one_off), tolerance=0) == "solved"
    assert prob.rebalance_on_off(Drifted(two_off), tolerance=1) == "solved"
    assert remeshed == [balanced.tolist(), balanced.tolist()]
    from problems.sprint_study import SprintStudySettings

    with pytest.raises(ValueError, match="rebalance_tolerance_intervals"):
        SprintStudySettings(rebalance_tolerance_intervals=-1)


def test_stored_on_off_reproduces_the_solution(solved):
    """What a sweep point hands its neighbours (JSON samples) is the optimum it stores."""
    import json

    from problems.sprint import StoredOnOff, _PhaseWindow

    _, res = solved
    on_off = res["on_off"]
    stored = StoredOnOff.from_dict(json.loads(json.dumps(StoredOnOff.of(on_off).to_dict())))
    assert stored.cadence_rpm == 120.0 and stored.solved_events() == [tuple(e) for e in on_off.solved_events()]
    exact = _PhaseWindow(on_off.solution, 0.0, on_off.period, on_off.period)
    P = on_off.period
    # a collapsed phase has all its nodes at one instant, where a variable without continuity
    # (v_ce) has several values: one time, one stored value, so those instants are left out
    collapsed = [ps.start_time for ps in on_off.solution.phases if ps.duration < 1e-6 * P]
    for name in ("foot_angle", "lce_rel", "gamma_rel", "v_ce"):
        # at the optimum's own nodes (where a neighbour's scaled mesh puts its nodes): its values
        for ps in on_off.solution.phases:
            t_nodes, values = ps.nodes(name)
            keep = np.array([min([abs(t - c) for c in collapsed] + [np.inf]) > 1e-9 for t in t_nodes])
            got = np.atleast_2d(stored.solution.interpolate(name, t_nodes[keep]))
            assert np.allclose(got, np.atleast_2d(values)[:, keep], atol=1e-9), name
    for name in ("foot_angle", "lce_rel", "gamma_rel"):
        # between the nodes of the states, linear: close to the collocation polynomials
        t = np.linspace(0, P, 181)[:-1] + 1e-4
        assert np.allclose(stored.solution.interpolate(name, t), exact.interpolate(name, t), atol=2e-2), name


def test_on_off_continues_to_a_neighbouring_cadence(solved):
    """One 5 rpm continuation step from the 120 rpm on/off optimum converges, keeps one interval
    per muscle at nearby crank angles, and stays below its own free-STIM bound."""
    from problems.sprint import StoredOnOff, continue_on_off

    prob, res = solved
    seed = StoredOnOff.of(res["on_off"])
    # the order update (a second solve from the collapsed phase of the 120 rpm optimum) is left out
    p125, sol, steps = continue_on_off(SprintSettings(cadence_rpm=125.0, max_iter=400), seed, update_order=False)
    assert sol.success, sol.status
    assert [s["cadence_rpm"] for s in steps] == [125.0]
    assert p125.period == pytest.approx(60 / 125)
    a120, a125 = res["on_off"].on_off_angles(), sol.on_off_angles()
    for m in a120:
        for x, y in zip(a120[m], a125[m]):
            assert abs((x - y + 180) % 360 - 180) < 20, (m, a120[m], a125[m])
    assert sol.mean_power == pytest.approx(res["on_off"].mean_power, rel=0.05)
    bound = p125.solve_free_bound(sol)
    assert bound.success and sol.mean_power <= bound.mean_power * (1 + 1e-6)


def test_walk_steps_share_one_nlp_and_reach_what_a_fresh_build_reaches(solved):
    """Along a walk the phase durations keep their scales (within a factor 8 of the new guess) and
    the period is a constant, so the second 5 rpm step solves the first step's NLP again with other
    constants (no build); its optimum is the one a problem built apart (each duration scaled by its
    own guess) reaches from the same seed."""
    import ocp.solver as solver_module
    from problems.sprint import IsokineticSprint, StoredOnOff, continue_on_off, duration_scales_of

    seed = StoredOnOff.of(solved[1]["on_off"])
    p125, first, _ = continue_on_off(SprintSettings(cadence_rpm=125.0, max_iter=400), seed, update_order=False)
    assert first.success, first.status
    before = dict(solver_module.stats)
    p130, walked, steps = continue_on_off(SprintSettings(cadence_rpm=130.0, max_iter=400), first, update_order=False)
    assert walked.success, walked.status
    assert solver_module.stats["shared"] >= before["shared"] + 1
    assert solver_module.stats["built"] == before["built"]
    assert duration_scales_of(walked.ocp) == duration_scales_of(first.ocp)
    alone = StoredOnOff.of(first)
    alone.duration_scales = None  # as a seed stored before the scales were: each scaled by its guess
    fresh = IsokineticSprint(SprintSettings(cadence_rpm=130.0, max_iter=400)).solve_on_off_continued(alone,
                                                                                                       update_order=False)
    assert fresh.success, fresh.status
    assert duration_scales_of(fresh.ocp) != duration_scales_of(walked.ocp)
    assert walked.mean_power == pytest.approx(fresh.mean_power, rel=1e-6)


def test_kept_duration_scales_stay_within_a_factor_eight_of_the_guess():
    from problems.sprint import kept_duration_scales

    class Source:
        duration_scales = [0.01, 0.01, 0.001, 0.05]

    got = kept_duration_scales(Source(), [0.079, 0.0012, 1e-7, 0.5])
    # 7.9x and 1/8.3x: kept and not; at the 1e-3 s floor kept; 10x off: its own guess
    assert got == pytest.approx([0.01, 0.0012, 0.001, 0.5])
    assert kept_duration_scales(Source(), [0.01, 0.01]) is None  # another number of phases
    Source.duration_scales = None
    assert kept_duration_scales(Source(), [0.01] * 4) is None


def test_free_stim_walks_in_cadence_from_an_on_off_point(solved):
    """Free STIM seeded by the 120 rpm on/off optimum (its pattern and states, stretched) converges
    at 125 rpm in one step, and its own optimum seeds the way back to 120 rpm, which ends at the
    120 rpm free-STIM power of the cold solve (uniform mesh, the same NLP)."""
    from problems.sprint import StoredOnOff, continue_free

    prob, res = solved
    p125, free125, steps = continue_free(SprintSettings(cadence_rpm=125.0, max_iter=400), StoredOnOff.of(res["on_off"]))
    assert free125.success, free125.status
    assert [s["cadence_rpm"] for s in steps] == [125.0] and p125.period == pytest.approx(60 / 125)
    _, back, _ = continue_free(SprintSettings(cadence_rpm=120.0, max_iter=400), free125)
    assert back.success, back.status
    assert back.mean_power == pytest.approx(res["free_uniform_mesh"].mean_power, rel=2e-3)
    with pytest.raises(ValueError, match="step_rpm"):
        continue_free(SprintSettings(cadence_rpm=125.0), free125, step_rpm=0.0)


def test_continuation_step_must_be_positive(solved):
    from problems.sprint import StoredOnOff, continue_on_off

    with pytest.raises(ValueError, match="step_rpm"):
        continue_on_off(SprintSettings(cadence_rpm=125.0), StoredOnOff.of(solved[1]["on_off"]), step_rpm=0)



def test_a_smooth_source_walks_with_phases_after_its_conversion(monkeypatch):
    """A smooth source is first solved with phases at its own cadence, then walks with phase steps;
    without the conversion, or when it fails, the walk keeps smooth switches in their smaller
    steps (solves replaced by stand-ins that converge)."""
    from types import SimpleNamespace

    from problems import sprint

    class Stand:
        def __init__(self, kind, cadence, success=True):
            self.kind, self.cadence_rpm, self.success = kind, cadence, success
            self.status = "Solve_Succeeded" if success else "Maximum_Iterations_Exceeded"
            self.solution = SimpleNamespace(phases=[SimpleNamespace(duration=0.1)])

        def summary(self):
            return {"formulation": self.kind, "success": self.success}

    converts = []

    def convert(prob, smooth):
        return Stand("on_off", prob.settings.cadence_rpm, converts[0])

    monkeypatch.setattr(sprint.IsokineticSprint, "solve_on_off_from_smooth", convert)
    monkeypatch.setattr(sprint.IsokineticSprint, "solve_on_off_continued",
                        lambda prob, source, update_order=True: Stand("on_off", prob.settings.cadence_rpm))
    monkeypatch.setattr(sprint.IsokineticSprint, "solve_smooth_on_off",
                        lambda prob, source, rise_deg=None, simulate=False: Stand(sprint.SMOOTH, prob.settings.cadence_rpm))
    source = Stand(sprint.SMOOTH, 120.0)
    settings = SprintSettings(cadence_rpm=125.0)

    def walk(**kw):
        prob, sol, steps = sprint.continue_on_off(settings, source, step_rpm=5.0, smooth_step_rpm=2.5, **kw)
        assert sol.success and prob.settings.cadence_rpm == 125.0
        return sol.kind, [(s["cadence_rpm"], s["formulation"], s["success"]) for s in steps]

    converts[:] = [True]
    assert walk(hard_switches=True) == ("on_off", [(120.0, "on_off", True), (125.0, "on_off", True)])
    assert walk() == (sprint.SMOOTH, [(122.5, sprint.SMOOTH, True), (125.0, sprint.SMOOTH, True)])
    converts[:] = [False]
    assert walk(hard_switches=True) == (sprint.SMOOTH, [(120.0, "on_off", False), (122.5, sprint.SMOOTH, True),
                                                        (125.0, sprint.SMOOTH, True)])


@pytest.mark.parametrize("activation_dynamics", [True, False])
def test_the_driven_muscles_function_is_the_muscle_library(activation_dynamics):
    """The CasADi right-hand side of the driven muscles (guesses along a solution's foot motion)
    equals the muscle library's numpy forms, concentric and eccentric, active and passive."""
    prob = IsokineticSprint(SprintSettings(activation_dynamics=activation_dynamics))
    mus, n = prob.model.muscles, prob.n
    lopt, hatze = mus.optimal_fiber_length, mus.activation_dynamics
    F = prob._driven_muscles_rhs()
    rng = np.random.default_rng(4)
    for _ in range(20):
        lce_m = lopt * rng.uniform(0.6, 1.4, n)
        g = rng.uniform(0.0, 1.0, n)
        stim = rng.integers(0, 2, n).astype(float)
        lmt = lce_m + mus.tendon_slack_length * rng.uniform(0.98, 1.06, n)
        g_eff = g if activation_dynamics else stim
        qa = hatze.active_state(hatze.c * g_eff, lce_m / lopt)
        f_ce = mus.see_force(lmt - lce_m) - mus.pee_force(lce_m)
        vce = mus.ce_velocity(qa, lce_m / lopt, f_ce, linear_tails=prob.linear_tails) * lopt
        dg = hatze.m * (stim - g) if activation_dynamics else np.zeros(n)
        out = np.array(F(np.concatenate([lce_m, g]), stim, lmt)).ravel()
        assert out == pytest.approx(np.concatenate([vce, dg]), rel=1e-12, abs=1e-12)


def test_a_failed_last_step_is_halved_not_tried_again(monkeypatch):
    """After a failed step shorter than the step allowed (the last 2.5 rpm of a 5 rpm walk), the
    next step is half the step taken: halving the allowed step had tried the same solve again
    (stand-ins that fail on steps over 2 rpm)."""
    from types import SimpleNamespace

    from problems import sprint

    class Stand:
        kind = "on_off"

        def __init__(self, cadence, success=True):
            self.cadence_rpm, self.success = cadence, success
            self.status = "Solve_Succeeded" if success else "Maximum_Iterations_Exceeded"
            self.solution = SimpleNamespace(phases=[SimpleNamespace(duration=0.1)])

        def summary(self):
            return {"formulation": self.kind, "success": self.success}

        def power_change_over_solve(self):
            return None

    monkeypatch.setattr(sprint.IsokineticSprint, "solve_on_off_continued",
                        lambda prob, source, update_order=True: Stand(
                            prob.settings.cadence_rpm, abs(prob.settings.cadence_rpm - source.cadence_rpm) <= 2.0))
    prob, sol, steps = sprint.continue_on_off(SprintSettings(cadence_rpm=130.0), Stand(127.5), step_rpm=5.0)
    assert sol.success and prob.settings.cadence_rpm == 130.0
    assert [(s["from_rpm"], s["cadence_rpm"], s["success"]) for s in steps] == [
        (127.5, 130.0, False), (127.5, 128.75, True), (128.75, 130.0, True)]


def test_a_failed_step_heading_for_another_branch_gets_the_longer_budget(monkeypatch):
    """A failed step whose iterates gained more power than the threshold per rpm is solved once
    more with ``branch_change_max_iter`` (it converges there: the other branch), before any
    halving; one that gained less, or with the rule off, is halved as before (stand-ins that
    converge only with the longer budget or on steps of at most 2.5 rpm)."""
    from types import SimpleNamespace

    from problems import sprint

    class Stand:
        kind = "on_off"

        def __init__(self, cadence, success=True, gain=None):
            self.cadence_rpm, self.success, self.gain = cadence, success, gain
            self.status = "Solve_Succeeded" if success else "Maximum_Iterations_Exceeded"
            self.solution = SimpleNamespace(phases=[SimpleNamespace(duration=0.1)])

        def summary(self):
            return {"formulation": self.kind, "success": self.success}

        def power_change_over_solve(self):
            return self.gain

    def walk(gain, **kw):
        def solve(prob, source, update_order=True):
            ok = prob.settings.max_iter >= 1500 or abs(prob.settings.cadence_rpm - source.cadence_rpm) <= 2.5
            return Stand(prob.settings.cadence_rpm, ok, None if ok else gain)
        monkeypatch.setattr(sprint.IsokineticSprint, "solve_on_off_continued", solve)
        prob, sol, steps = sprint.continue_on_off(SprintSettings(cadence_rpm=125.0, max_iter=300), Stand(120.0), 5.0, **kw)
        assert sol.success and prob.settings.cadence_rpm == 125.0
        return prob.settings.max_iter, [(s["from_rpm"], s["cadence_rpm"], s["success"], s.get("branch_change", False))
                                        for s in steps]

    assert walk(0.12, branch_change_max_iter=1500) == (1500, [(120.0, 125.0, False, False), (120.0, 125.0, True, True)])
    halved = (300, [(120.0, 125.0, False, False), (120.0, 122.5, True, False), (122.5, 125.0, True, False)])
    assert walk(0.08, branch_change_max_iter=1500) == halved  # (0.02 per rpm x 5 rpm = 0.10)
    assert walk(0.12) == halved
    # the threshold is of the full step: a halved step that fails with 8 % is halved again
    def solve(prob, source, update_order=True):
        d = abs(prob.settings.cadence_rpm - source.cadence_rpm)
        ok = d <= 1.25 or prob.settings.max_iter >= 1500 and d > 2.5
        return Stand(prob.settings.cadence_rpm, ok, None if ok else (0.12 if d > 2.5 else 0.08))
    monkeypatch.setattr(sprint.IsokineticSprint, "solve_on_off_continued", solve)
    prob, sol, steps = sprint.continue_on_off(SprintSettings(cadence_rpm=122.5, max_iter=300), Stand(120.0), 5.0,
                                              branch_change_max_iter=1500)
    assert [(s["cadence_rpm"], s["success"], s.get("branch_change", False)) for s in steps] == [
        (122.5, False, False), (121.25, True, False), (122.5, True, False)]


def test_at_the_lower_branchs_end_the_walk_changes_to_the_higher_branch():
    """The model without activation dynamics, from a sweep's lower-branch point at 220 rpm (fixture)
    to 225 rpm, the sweep's walk settings: the 300-iteration step fails with its iterates heading
    up by over 10 %, and the longer budget lands on a branch with over 20 % more power (1872 W
    against 1425 W when measured), which the sweep counts as a jump to follow back."""
    from pathlib import Path

    from problems.sprint import StoredOnOff, continue_on_off
    from problems.sprint_study import SprintStudySettings, branch_jump

    seed = json.loads((Path(__file__).parent / "fixtures" / "no_activation_lower_branch_220rpm.json").read_text())
    study = SprintStudySettings()
    settings = SprintSettings(cadence_rpm=225.0, activation_dynamics=False, max_iter=study.continuation_max_iter)
    prob, sol, steps = continue_on_off(settings, StoredOnOff.from_dict(seed["on_off_seed"]), study.cadence_step_rpm,
                                       update_order=False, branch_change_max_iter=study.branch_change_max_iter,
                                       branch_change_gain_per_rpm=study.branch_jump_per_rpm)
    assert sol.success and prob.settings.cadence_rpm == 225.0
    assert sol.mean_power_legs > 1.2 * seed["on_off_power_W"]
    if not steps[0]["success"]:  # (as measured; on another path the step may land there at once)
        assert steps[0]["failed_iterate_power_change"] > 0.1
        assert steps[1]["branch_change"] and steps[1]["success"] and steps[1]["iterations"] > study.continuation_max_iter
    jump = branch_jump(seed, 225.0, sol.mean_power_legs, study.branch_jump_per_rpm, steps=steps)
    assert jump is not None and jump["power_change"] > 0.2



@pytest.mark.slow
def test_rerouting_a_trapped_point_reaches_a_higher_optimum_below_its_bound():
    """The standard point at 80 rpm the sweep had walked down from 120 rpm (fixture: GLU, GAS and
    SOL switch on together, its free-STIM bound 2.5 % above it), solved again by free STIM at its
    cadence and on/off from that (solve_point's reroute, ~45 s with bound and checks): more power in
    another switch order, re-simulated within 0.5 %, still at most its own free-STIM bound."""
    from pathlib import Path

    from problems.sprint_study import REROUTED, SprintStudySettings, point_args, solve_point

    seed = json.loads((Path(__file__).parent / "fixtures" / "standard_trapped_80rpm.json").read_text())
    study = SprintStudySettings()
    out = solve_point(point_args(study, "standard", 80.0), seed=seed, study=study, reroute=True)
    assert out["success"] and out["route"] == REROUTED
    assert out["on_off_power_W"] > 1.01 * seed["on_off_power_W"]
    assert abs(out["resimulated_on_off_power_W"] / out["on_off_power_W"] - 1.0) < 5e-3
    assert out["on_off_power_W"] <= out["free_power_W"] * (1.0 + 1e-6)

def test_the_power_change_over_a_solve_is_read_from_ipopts_record():
    """power_change_over_solve: the last iterate's mean power against the first's, from IPOPT's
    objective record (-power / scale), also for a failed solve; None without a record."""
    from types import SimpleNamespace

    from problems.sprint import SprintSolution

    def of(obj):
        return SprintSolution("on_off", None, None, SimpleNamespace(stats={"iterations": {"obj": obj}}, success=False,
                                                                 status="Maximum_Iterations_Exceeded"), 0.0)

    assert of([-1.459, -1.40, -1.872]).power_change_over_solve() == pytest.approx(1.872 / 1.459 - 1.0)
    assert of([]).power_change_over_solve() is None
    assert of([0.5, -1.0]).power_change_over_solve() is None


def test_stored_seed_carries_the_multipliers(solved):
    """A neighbour in another process starts from the optimum's multipliers too (warm start)."""
    import json

    from problems.sprint import StoredOnOff

    on_off = solved[1]["on_off"]
    back = StoredOnOff.from_dict(json.loads(json.dumps(StoredOnOff.of(on_off).to_dict())))
    for a, b in zip(back.multipliers, on_off.multipliers):
        np.testing.assert_array_equal(a, b)
    from problems.sprint import duration_scales_of

    assert back.duration_scales == duration_scales_of(on_off.ocp) and len(back.duration_scales) == len(back.durations)


@pytest.fixture(scope="module")
def smooth(solved):
    """The smooth-switch on/off problem seeded by the phase optimum (SPEC 4.2's alternative)."""
    prob, res = solved
    sol = prob.solve_smooth_on_off(res["on_off"])
    assert sol.success, sol.status
    return sol


def test_smooth_on_off_reproduces_the_phase_optimum_and_its_hard_switches(solved, smooth):
    """Seeded by the phase optimum, the smooth formulation finds its neighbour: power within 0.3 %,
    each angle within half the smooth switch's rise (5 deg) but TA's onset; the smooth switches
    replaced by hard ones (scipy, exact model) keep the power within 0.5 %.  TA's onset is where
    the two hard optima of 120 rpm differ (152.7 deg from the cold chain, 1294.69 W; 159.3 deg in
    the stored sweep, 1295.5 W): from the first the smooth problem moves it to 160.2 deg (with ILI's
    onset and GAS's offset, 1.2 and 1.0 deg), so it is held only to the gap between them."""
    prob, res = solved
    assert smooth.mean_power == pytest.approx(res["on_off"].mean_power, rel=3e-3)
    a, b = smooth.on_off_angles(), res["on_off"].on_off_angles()
    for m in a:
        for which, x, y in zip(("on", "off"), a[m], b[m]):
            tol = 10.0 if (m, which) == ("TA", "on") else 0.5 * prob.settings.smooth_rise_deg
            assert abs((x - y + 180.0) % 360.0 - 180.0) < tol, (m, a[m], b[m])
    assert smooth.resimulate() == pytest.approx(smooth.mean_power, rel=5e-3)
    assert abs(smooth.energy_balance()["imbalance_J"]) < 1e-3 * smooth.energy_balance()["muscle_work_J"]


def test_phases_from_a_smooth_optimum_can_hold_their_durations_first(solved, smooth):
    """Phases seeded by a smooth optimum, their durations first held at its switches' spacing (the
    Hatze-rate homotopy's last smooth step ends this way: 666 iterations in one stage from a
    sweep's point, 190 held first): the held stage is recorded, and the freed optimum is the phase
    optimum's neighbour, as from one stage, and re-simulates within 0.5 %."""
    prob, res = solved
    on = prob.solve_on_off_from_smooth(smooth, durations_held_first=True)
    assert on.success, on.status
    assert on.stages and on.stages[0]["phase_durations"] == "held" and on.stages[0]["success"]
    assert on.mean_power == pytest.approx(res["on_off"].mean_power, rel=3e-3)
    assert on.resimulate() == pytest.approx(on.mean_power, rel=5e-3)


def test_smooth_seed_round_trips_with_its_angles_and_multipliers(solved, smooth):
    import json

    from problems.sprint import StoredOnOff, is_smooth, on_off_angles_of

    prob, _ = solved
    back = StoredOnOff.from_dict(json.loads(json.dumps(StoredOnOff.of(smooth).to_dict())))
    assert is_smooth(back) and not is_smooth(StoredOnOff.of(solved[1]["on_off"]))
    for m, (on, off) in on_off_angles_of(back, prob.model.names).items():
        assert (on, off) == pytest.approx(smooth.on_off_angles()[m], abs=1e-9)
    np.testing.assert_array_equal(back.multipliers[0], smooth.multipliers[0])
    np.testing.assert_allclose(back.solution.parameter("onset"), smooth.solution.parameter("onset"))


def test_smooth_box_is_the_hard_box_away_from_its_edges():
    """The smooth STIM equals the bang-bang one (also across 0 deg) beyond a few rise widths of an edge."""
    import casadi as ca

    from problems.sprint import _on, smooth_on

    th = ca.SX.sym("th")
    f = ca.Function("f", [th], [smooth_on(th, math_rad(300.0), math_rad(100.0), math_rad(2.0))])
    for deg in np.arange(0.0, 360.0, 0.5):
        if min(abs((deg - e + 180) % 360 - 180) for e in (300.0, 40.0)) < 8.0:  # 4 rise widths
            continue
        assert float(f(math_rad(deg))) == pytest.approx(_on(deg, 300.0, 40.0, 360.0), abs=1e-6), deg
    assert float(f(math_rad(300.0))) == pytest.approx(0.5, abs=1e-9)


def math_rad(deg):
    return float(np.radians(deg))


def test_simulated_guess_satisfies_the_muscle_equilibrium_of_the_model_without_activation_dynamics(solved):
    """For a change of model the guess is the new model's muscles simulated along the old optimum's
    foot motion under its on/off angles: its muscle states balance their forces in the new model
    (up to the smooth forms' rounding), where the old optimum's own states do not."""
    from dataclasses import replace

    prob, res = solved
    on_off = res["on_off"]
    new = IsokineticSprint(replace(prob.settings, activation_dynamics=False))
    deg = on_off.on_off_angles()
    foot = (lambda t: on_off.state_at(t)[0], lambda t: on_off.state_at(t)[1])
    guess = new.simulated_guess(deg, foot)
    stim_of, eq = new._stim_of(deg), new._functions["equilibrium"]
    switches = np.array([a for pair in deg.values() for a in pair]) / 360.0 * new.period
    t0 = on_off.solution.start_time
    times = [t for t in t0 + np.linspace(0, new.period, 200, endpoint=False)
             if np.min(np.mod(t - switches, new.period)) > 3e-3]  # 3 ms after a switch: the SEE recoil is over
    lopt = new.model.muscles.optimal_fiber_length
    simulated, old = [], []
    for t in times:
        phi, w = foot[0](t), foot[1](t)
        simulated.append(np.abs(np.ravel(eq(t, phi, w, guess["lce_rel"](t), guess["v_ce"](t), stim_of(t)))).max())
        x = on_off.state_at(t)
        ps = next(p for p in on_off.solution.phases if p.start_time <= t <= p.start_time + p.duration)
        v_old = np.ravel(ps.interpolate("v_ce", t))
        old.append(np.abs(np.ravel(eq(t, phi, w, x[2:2 + new.n] / lopt, v_old, stim_of(t)))).max())
    assert max(simulated) < 0.02  # [F_max]
    assert max(old) > 10 * max(simulated)


@pytest.mark.slow
def test_hatze_rate_homotopy_reaches_the_model_without_activation_dynamics():
    """Standard on/off -> gamma = c STIM at 120 rpm (~5 min): every step converges, power rises
    with Hatze's rate m (a faster active state), and the end (phases at m x 16 from its smooth
    optimum, then gamma = c STIM with those phases) re-simulates with hard switches within 0.5 %.
    From the stored standard point, where the study starts it.  (Until 2026-12-17 the end was a
    smooth step to gamma = c STIM, path-sensitive: it failed from two m x 16 optima 0.01 W from one
    it converged from, and this test was an xfail.)"""
    from pathlib import Path

    from problems.sprint import StoredOnOff, continue_to_no_activation

    point = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json")
                       .read_text())
    new, sol, steps = continue_to_no_activation(SprintSettings(cadence_rpm=120.0, activation_dynamics=False),
                                                StoredOnOff.from_dict(point["on_off_seed"]))
    assert sol.success, steps
    assert not new.settings.activation_dynamics and sol.kind == "on_off"  # hard switches at the end
    assert [st.get("hard_switches") is not None for st in steps[-2:]] == [True, True]  # not the fallback
    powers = [st["mean_power_W"] for st in steps if st["success"]]
    assert powers[-1] > powers[0] and powers[1] > powers[0]
    assert sol.resimulate() == pytest.approx(sol.mean_power, rel=5e-3)


def test_hatze_rate_table_reads_the_homotopy_steps_of_a_point():
    """The power-vs-m table of a no-activation point: converged steps only, gamma = STIM as m = None
    with a zero time constant, tau = 1/m in ms; None for a failed point or one without such steps;
    a point that another branch replaced gives the homotopy of the point it replaced."""
    from problems.sprint_study import hatze_rate_table

    steps = [{"hatze_m": "11.25 1/s", "success": True, "mean_power_W": 1296.0},
             {"hatze_m": "45 1/s", "success": False},
             {"hatze_m": "22.5 1/s", "success": True, "mean_power_W": 1442.0},
             {"hatze_m": "gamma = c STIM", "success": True, "mean_power_W": 1500.0},
             {"formulation": "on_off", "cadence_rpm": 125.0, "from_rpm": 120.0, "success": True, "mean_power_W": 1.0},
             {"formulation": "on_off", "cadence_rpm": 120.0, "from_rpm": 120.0, "success": True, "mean_power_W": 1501.0},
             # the point solved again from itself (another formulation): not a step of the homotopy
             {"formulation": "on_off", "cadence_rpm": 120.0, "from_rpm": 120.0, "success": True, "mean_power_W": 1502.0,
              "from_formulation": {"intervals": 60}}]
    t = hatze_rate_table({"success": True, "cadence_rpm": 120.0, "continuation": steps})
    assert list(t.on_off_power_W) == [1296.0, 1442.0, 1500.0, 1501.0]
    assert list(t.switches) == ["smooth"] * 3 + ["hard (phases)"]
    assert t.calcium_time_constant_ms.iloc[0] == pytest.approx(1e3 / 11.25)
    assert np.isnan(t.hatze_m_per_s.iloc[-1]) and t.calcium_time_constant_ms.iloc[-1] == 0.0
    # today's end of the homotopy: phases at the fastest m, then gamma = c STIM with them
    phases = [{"hatze_m": "180 1/s", "success": True, "mean_power_W": 1490.0, "hard_switches": "phases seeded by"},
              {"hatze_m": "gamma = c STIM", "success": True, "mean_power_W": 1491.0, "hard_switches": "phases continued"}]
    t = hatze_rate_table({"success": True, "cadence_rpm": 120.0, "continuation": steps[:3] + phases})
    assert list(t.switches) == ["smooth", "smooth", "hard (phases)", "hard (phases)"]
    assert list(t.hatze_m_per_s.iloc[:3]) == [11.25, 22.5, 180.0] and np.isnan(t.hatze_m_per_s.iloc[-1])
    # gamma = c STIM solved in stages (durations held first): its iterations and time over all of them
    staged = dict(phases[1], iterations=64, build_and_solve_time_s=3.0,
                  stages=[{"iterations": 45, "build_and_solve_time_s": 5.0}, {"iterations": 53,
                                                                             "build_and_solve_time_s": 2.0}])
    t = hatze_rate_table({"success": True, "cadence_rpm": 120.0, "continuation": steps[:3] + [phases[0], staged]})
    assert t.iterations.iloc[-1] == 64 + 45 + 53 and t.solve_time_s.iloc[-1] == pytest.approx(10.0)
    assert hatze_rate_table({"success": False, "continuation": steps}) is None
    assert hatze_rate_table({"success": True, "continuation": [{"cadence_rpm": 125.0, "success": True}]}) is None
    # a point replaced by another branch (sprint_study.follow_branch) keeps the homotopy it replaced
    walked = {"success": True, "cadence_rpm": 120.0, "continuation": [{"cadence_rpm": 120.0, "from_rpm": 130.0}],
              "other_branch": {"cadence_rpm": 120.0, "continuation": steps}}
    assert list(hatze_rate_table(walked).on_off_power_W) == [1296.0, 1442.0, 1500.0, 1501.0]


def test_coincident_switch_table_sorts_out_simultaneous_switches_from_held_ones():
    """One row per priced collapsed phase; an exchange that gains more than the order-update
    threshold is "held by the order", one where both ways cost more than it is "simultaneous",
    the rest "flat"; points without prices (failed, smooth, older) add no rows."""
    from problems.sprint_study import coincident_switch_table

    def priced(open_, swapped):
        return {"phase": 1, "switches": ["GLU on", "SOL on"], "crank_deg": 1.0, "open_W_per_deg": open_,
                "swapped_W_per_deg": swapped}

    tol = SprintSettings().order_update_min_gain_W_per_deg
    results = {"a": {"model": "standard", "cadence_rpm": 60.0,
                     "switch_sensitivities": [priced(-0.4, 0.44), priced(-0.4, -0.6), priced(-0.4, 0.5 * tol)]},
               "b": {"model": "standard", "cadence_rpm": 70.0, "success": False}, "c": None}
    t = coincident_switch_table(results)
    assert list(t.verdict) == ["held by the order", "simultaneous", "flat"]
    assert list(t.first_switch) == ["GLU on"] * 3 and set(t.cadence_rpm) == {60.0}
    assert coincident_switch_table({"b": results["b"]}) is None


def test_the_model_without_activation_dynamics_steps_in_cadence_from_its_phases():
    """A 2.5 rpm step of the model without activation dynamics from its stored 120 rpm phase
    optimum converges and re-simulates within 0.5 %.  (With the fibre velocity scaled by 5 l_opt/s,
    as for the standard model, such steps stalled at a dual infeasibility of ~6e-6 in v_CE and ran
    out of 400 iterations; SprintSettings.ce_velocity_scale.)  The solved step seeds the next one
    through its values at its nodes, which satisfy the constraints at the same cadence; its
    polynomials, evaluated at the phase ends, do not (8.6 at 117.5 rpm: that seed failed six walk
    steps that converged from the nodes)."""
    import json
    from pathlib import Path

    from problems.sprint import StoredOnOff

    point = Path(__file__).parents[1] / "results" / "van_soest" / "points" / "no_activation_dynamics_120rpm.json"
    seed = StoredOnOff.from_dict(json.loads(point.read_text())["on_off_seed"])
    prob = IsokineticSprint(SprintSettings(cadence_rpm=117.5, activation_dynamics=False, max_iter=400))
    sol = prob.solve_on_off_continued(seed, update_order=False)
    assert sol.success, sol.status
    assert sol.resimulate() == pytest.approx(sol.mean_power, rel=5e-3)
    from ocp import Transcription
    from problems.sprint import _CycleGuess
    ocp, guess, _ = prob.continued_problem(sol)
    tr = Transcription(ocp, "MX")
    # a few 1e-6 (since the stored point's mesh was rebalanced: 2.9e-6 in one force equilibrium,
    # in F_max units), five orders of magnitude below the polynomials' start
    assert tr.constraint_violation(tr.initial_guess(guess)) < 1e-5
    polynomials = _CycleGuess(sol.solution, ocp.sprint_phase_guess, prob.period)
    assert tr.constraint_violation(tr.initial_guess(polynomials)) > 1.0


def test_the_homotopy_ends_with_phases_continued_from_the_fastest_rate():
    """The end of the Hatze-rate homotopy (stubs, no solve): phases at the fastest m from its smooth
    optimum (durations held first), m doubled with those phases (a failed doubling keeps the last), then gamma = c STIM
    with them, their durations held first; every step is recorded with its m and how its switches were held."""
    from types import SimpleNamespace

    from problems.sprint import _phases_by_hatze_rate

    class Sol:
        def __init__(self, ok, power=1.0):
            self.success, self.status, self.mean_power_legs = ok, "Solve_Succeeded" if ok else "Infeasible", power

        def summary(self):
            return {"success": self.success, "formulation": "on_off"}

    calls = []

    def problem(m, continued_ok=True):
        def with_hatze_rate(m2):
            return problem(m2, continued_ok=False)  # the doubling fails

        def continued(source, update_order, durations_held_first=False):
            calls.append((m, source.mean_power_legs, durations_held_first))
            return Sol(continued_ok, 3.0)
        return SimpleNamespace(model=SimpleNamespace(muscles=SimpleNamespace(activation_dynamics=SimpleNamespace(m=m))),
                               settings=SimpleNamespace(cadence_rpm=120.0), with_hatze_rate=with_hatze_rate,
                               solve_on_off_from_smooth=from_smooth, solve_on_off_continued=continued)

    def from_smooth(smooth, durations_held_first=False):
        calls.append(("smooth", smooth, durations_held_first))
        return Sol(True, 2.0)

    steps = []
    out = _phases_by_hatze_rate(problem(180.0), "smooth", problem(None), steps, doublings=1)
    assert out.success and out.mean_power_legs == 3.0
    # the failed m x 2 is skipped: gamma = STIM from m = 180, its durations held first (in one stage
    # it did not converge in 900 s from a sweep's own 120 rpm point)
    assert calls == [("smooth", "smooth", True), (360.0, 2.0, False), (None, 2.0, True)]
    assert [(st["hatze_m"], st["success"]) for st in steps] == [("180 1/s", True), ("360 1/s", False),
                                                                 ("gamma = c STIM", True)]
    assert all(st["hard_switches"] for st in steps)


def test_a_stored_point_guesses_each_phase_from_its_own_nodes():
    """A continued problem on the stored point's own mesh (same cadence) starts where that point
    is, phase by phase: the whole-cycle interpolation gave a zero-length phase's nodes arbitrary
    ones of its duplicated times."""
    from pathlib import Path

    from ocp import Transcription
    from problems.sprint import StoredOnOff

    point = Path(__file__).parents[1] / "results" / "van_soest" / "points" / "standard_150rpm.json"
    stored = StoredOnOff.from_dict(json.loads(point.read_text())["on_off_seed"])
    nodes = stored.phase_nodes(3)
    counts = stored.phase_layout()[1]
    assert len(nodes) == len(counts)
    for k, c in enumerate(counts):
        assert nodes[k]["lce_rel"][1].shape == (8, 3 * c + 1)  # a state: the phase's end too
        assert nodes[k]["v_ce"][1].shape == (8, 3 * c)  # an algebraic
        rel = nodes[k]["v_ce"][0]
        assert rel is None or (rel.min() > 0 and rel.max() <= 1 + 1e-9)
    prob = IsokineticSprint(SprintSettings(cadence_rpm=150.0))
    ocp, guess, _ = prob.continued_problem(stored)
    tr = Transcription(ocp, "MX")
    assert tr.constraint_violation(tr.initial_guess(guess)) < 1e-5


def test_the_free_stim_route_caps_its_on_off_solve(monkeypatch):
    """After a failed walk the on/off solve from the walked free optimum has its own budget (it
    converged in 103-175 iterations where it converged; failures ran 2000, up to 20 min), as have
    the free walk's steps, and is solved on the cold chain's coarse mesh first."""
    from problems import sprint_study

    class Free:
        success = True

    seen = {}

    def fake_continue_free(settings, stored, step, log=None):
        seen["walk_max_iter"] = settings.max_iter
        return sprint_study.IsokineticSprint(settings), Free(), []

    def fake_solve_on_off(self, free, intervals=None, solver=None):
        seen["max_iter"], seen["intervals"] = self.settings.max_iter, intervals
        seen.setdefault("solvers", []).append(solver.options.get("mumps_permuting_scaling"))

        class OnOff:
            status = "Maximum_Iterations_Exceeded"
            success = False

            def summary(self):
                return {}
        return OnOff()

    monkeypatch.setattr(sprint_study, "continue_free", fake_continue_free)
    monkeypatch.setattr(sprint_study.IsokineticSprint, "solve_on_off", fake_solve_on_off)
    monkeypatch.setattr(sprint_study.StoredOnOff, "from_dict", staticmethod(lambda d: None))
    study = sprint_study.SprintStudySettings(free_route_max_iter=123, free_walk_max_iter=45)
    sprint_study._on_off_by_free_stim(SprintSettings(cadence_rpm=220.0), {"on_off_seed": {}}, study)
    # the free walk's steps have a budget of their own, not the bound's (raised to 1000: every
    # bound that ran out of 600 in a sweep converged by 667)
    assert seen["max_iter"] == 123 and seen["walk_max_iter"] == 45 != study.bound_max_iter
    # coarse first, as the cold chain (on 60 intervals this solve failed at 220-240 rpm); without
    # MUMPS's permuting scaling, then (the fake fails) with IPOPT's default
    assert seen["intervals"] == SprintSettings().cold_intervals == 30
    assert seen["solvers"] == [0, None]
    with pytest.raises(ValueError, match="free_route_max_iter"):
        sprint_study.SprintStudySettings(free_route_max_iter=0)
    with pytest.raises(ValueError, match="free_walk_max_iter"):
        sprint_study.SprintStudySettings(free_walk_max_iter=0)
    with pytest.raises(ValueError, match="branch_change_max_iter"):
        sprint_study.SprintStudySettings(branch_change_max_iter=0)


def test_a_solve_past_its_wall_time_is_reported_failed():
    """SprintSettings.max_wall_time_s bounds every IPOPT solve of the problem (a safety net for
    iterations turned slow); the solve stops with IPOPT's status and is not an optimum."""
    from ocp.solution import SolveFailedError

    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0, intervals=16, max_wall_time_s=1e-3))
    assert all(s.options.get("max_wall_time") == 1e-3 for s in (prob.solver, prob.warm_solver, prob.bound_solver))
    free = prob.solve_free(intervals=16)
    assert free.status == "Maximum_WallTime_Exceeded" and not free.success
    with pytest.raises(SolveFailedError):
        free.mean_power
    assert "max_wall_time" not in IsokineticSprint(SprintSettings(cadence_rpm=120.0)).warm_solver.options
    with pytest.raises(ValueError, match="max_wall_time_s"):
        SprintSettings(max_wall_time_s=0.0)
    from problems.sprint_study import SprintStudySettings
    with pytest.raises(ValueError, match="solve_wall_time_s"):
        SprintStudySettings(solve_wall_time_s=-1.0)


def test_the_bound_and_checks_apart_give_what_one_stage_gives():
    """solve_point(checks_apart=True) returns at the optimum (finished=False); finish_point, in a
    process that has not got that optimum, rebuilds it from its seed (0 iterations) and gives the
    bound, re-simulation and energy balance of the one-stage point, to rounding."""
    from pathlib import Path

    from problems import sprint_study

    stored = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points"
                         / "standard_130rpm.json").read_text())
    study = sprint_study.SprintStudySettings(cadences_rpm=(130.0,), models=("standard",))
    args = sprint_study.point_args(study, "standard", 130.0)
    # the point seeded by itself (solved again from its own optimum: cheap, no walk)
    half = sprint_study.solve_point(args, seed=stored, study=study, checks_apart=True)
    assert half["success"] and half["finished"] is False
    assert "resimulated_on_off_power_W" not in half and "free_power_W" not in half and half["on_off_seed"]
    sprint_study._solved_here.clear()  # as in another worker process
    done = sprint_study.finish_point(args, half, study=study)
    assert "finished" not in done and done["rebuilt"]["iterations"] == 0
    assert done["rebuilt"]["on_off_power_W"] == pytest.approx(half["on_off_power_W"], rel=1e-12)
    whole = sprint_study.solve_point(args, seed=stored, study=study)
    assert "finished" not in whole
    for k in ("on_off_power_W", "resimulated_on_off_power_W", "free_power_W"):
        assert done[k] == pytest.approx(whole[k], rel=1e-9), k
    assert done["energy_balance"]["imbalance_J"] == pytest.approx(whole["energy_balance"]["imbalance_J"], abs=1e-6)
    assert done["free_power_W"] >= done["on_off_power_W"]


def test_a_failed_re_simulation_leaves_the_point_solved_but_not_trusted(monkeypatch, tmp_path):
    """Where the exact model under the optimal angles leaves the cycle (ForwardSimulationError),
    the point keeps its optimum, bound and checks, records why, and does not count for the optimal
    cadence (resimulation_ok False); before, the whole point failed after its solve."""
    from pathlib import Path

    import pandas as pd

    from problems import sprint, sprint_study

    stored = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points"
                         / "standard_130rpm.json").read_text())
    study = sprint_study.SprintStudySettings(cadences_rpm=(130.0,), models=("standard",))
    args = sprint_study.point_args(study, "standard", 130.0)
    half = sprint_study.solve_point(args, seed=stored, study=study, checks_apart=True)

    def leaves_the_cycle(self):
        raise sprint.ForwardSimulationError(0.29, "Required step size is less than spacing between numbers.")

    monkeypatch.setattr(sprint.SprintSolution, "resimulate_cycle", leaves_the_cycle)
    monkeypatch.setattr(sprint.SprintSolution, "periodic_orbit", leaves_the_cycle)  # (its shooting too)
    done = sprint_study.finish_point(args, half, study=study)
    assert done["success"] and done["resimulated_on_off_power_W"] is None
    assert "stopped at t = 0.2900 s" in done["resimulation_failed"]
    assert done["periodic_orbit"]["converged"] is False and "stopped at t = 0.2900 s" in done["periodic_orbit"]["failed"]
    assert done["free_power_W"] >= done["on_off_power_W"] and done["energy_balance"]
    summary = sprint_study.write_outputs({"standard_130rpm": dict(done, key="standard_130rpm")}, study, tmp_path, 1.0)
    row = pd.read_csv(tmp_path / "power_cadence.csv").iloc[0]
    assert row.success and not row.resimulation_ok
    assert summary["points_failing_resimulation"] == {"standard_130rpm": None}
    assert summary["models"]["standard"]["optimal_cadence_rpm"] is None

    class FoundOrbit:  # where the orbit is found, its power decides
        def periodic_orbit(self):
            return sprint.PeriodicOrbit(mean_power=0.999 * done["on_off_power_W"] / 2, converged=True, newton_steps=3,
                                        largest_defect=1e-8, largest_state_difference=0.01, state_difference_rms=1e-3,
                                        multipliers=np.array([40.0, 0.5]), time_s=20.0)

    checked = sprint_study._periodic_orbit_checked(dict(done), FoundOrbit(), sprint.SprintSettings(), study)
    assert checked["periodic_orbit"]["power_W"] == pytest.approx(0.999 * done["on_off_power_W"])
    assert checked["periodic_orbit"]["largest_floquet_multiplier"] == 40.0
    sprint_study.write_outputs({"standard_130rpm": dict(checked, key="standard_130rpm")}, study, tmp_path, 1.0)
    row = pd.read_csv(tmp_path / "power_cadence.csv").iloc[0]
    assert row.resimulation_ok and row.resimulation_method == "periodic orbit"


def test_a_revisit_is_re_simulated_in_its_first_stage():
    """A point solved again from another branch (seed marked follows_branch) carries its
    re-simulation in its first stage, for accept_branch; its second stage keeps it."""
    from pathlib import Path

    from problems import sprint_study

    stored = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points"
                         / "standard_130rpm.json").read_text())
    study = sprint_study.SprintStudySettings(cadences_rpm=(130.0,), models=("standard",))
    args = sprint_study.point_args(study, "standard", 130.0)
    half = sprint_study.solve_point(args, seed=dict(stored, follows_branch=True), study=study, checks_apart=True)
    assert half["finished"] is False and "resimulation_failed" not in half
    assert half["resimulated_on_off_power_W"] == pytest.approx(half["on_off_power_W"], rel=5e-3)
    plain = sprint_study.solve_point(args, seed=stored, study=study, checks_apart=True)
    assert "resimulated_on_off_power_W" not in plain
    done = sprint_study.finish_point(args, half, study=study)
    assert done["resimulated_on_off_power_W"] == half["resimulated_on_off_power_W"]


def test_a_point_solved_again_from_another_branch_does_not_take_the_free_stim_route(monkeypatch):
    """A revisit (seed marked follows_branch by follow_new_branch) whose walk fails ends there:
    the branch is not followed further (the free-STIM route, 100-250 s, is for the sweep's own
    points); the same failure from an ordinary seed takes the route."""
    from problems import sprint_study

    class Failed:
        success = False
        status = "Maximum_Iterations_Exceeded"

    routes = []
    monkeypatch.setattr(sprint_study, "_on_off_from_seed", lambda args, settings, seed, study: (None, Failed(), []))
    monkeypatch.setattr(sprint_study, "_on_off_by_free_stim",
                        lambda settings, seed, study: routes.append(seed["key"]) or (None, Failed(), []))
    args = {"model": "standard", "cadence_rpm": 200.0, "intervals": 60, "balanced_mesh": True}
    seed = {"key": "standard_210rpm", "model": "standard", "cadence_rpm": 210.0, "success": True, "on_off_seed": {}}
    out = sprint_study.solve_point(args, seed=dict(seed, branch_of="standard_240rpm", follows_branch=True))
    assert not out["success"] and routes == []
    out = sprint_study.solve_point(args, seed=seed)
    assert not out["success"] and routes == ["standard_210rpm"] and out["route"] == sprint_study.FREE_ROUTE


def _stored(key):
    from pathlib import Path

    return json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points" / f"{key}.json").read_text())


def test_the_bound_runs_without_second_order_corrections():
    """SprintSettings.bound_second_order_corrections (0): IPOPT's max_soc in the free-STIM bound
    alone.  From the stored 190 rpm optimum without activation dynamics the bound ran out of the
    sweep's 600 iterations with IPOPT's 4 corrections (2026-12-19); without them it converges (333
    iterations; the point stored since 2026-12-20, of another local optimum, converges too), at or
    above the on/off power."""
    from problems.sprint_study import SprintStudySettings, resolve_stored_point

    prob, on_off = resolve_stored_point(_stored("no_activation_dynamics_190rpm"))
    assert on_off.success
    capped = IsokineticSprint(replace(prob.settings, max_iter=SprintStudySettings().bound_max_iter), prob.model)
    assert capped.bound_solver.options["max_soc"] == 0
    assert all("max_soc" not in sv.options for sv in (capped.solver, capped.warm_solver, capped.seeded_solver,
                                                       capped.seeded_free_solver))
    bound = capped.solve_free_bound(on_off)
    assert bound.success, bound.status
    assert bound.mean_power >= on_off.mean_power * (1 - 1e-9)
    default = IsokineticSprint(replace(prob.settings, bound_second_order_corrections=None), prob.model)
    assert "max_soc" not in default.bound_solver.options
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="bound_second_order_corrections"):
            SprintSettings(bound_second_order_corrections=bad)


def test_the_bound_without_activation_dynamics_converges_in_the_drive():
    """The free-STIM bound of the model without activation dynamics, in the drive u (one-to-one
    with STIM; HatzeActivation.drive_of_stim): from the stored 170 rpm optimum it converges within
    the sweep's 600 iterations (in STIM it ran out of them), at or above the on/off power, and its
    STIM (from u) lies in [0, 1] and re-creates the active state the NLP used."""
    from problems.sprint_study import SprintStudySettings, resolve_stored_point

    prob, on_off = resolve_stored_point(_stored("no_activation_dynamics_170rpm"))
    assert on_off.success
    capped = IsokineticSprint(replace(prob.settings, max_iter=SprintStudySettings().bound_max_iter), prob.model)
    bound = capped.solve_free_bound(on_off)
    assert bound.success, bound.status
    assert "drive" in bound.solution.phases[0].names and "stim" not in bound.solution.phases[0].names
    assert bound.mean_power >= on_off.mean_power * (1 - 1e-9)
    _, stim = bound.stim_samples()
    assert stim.min() >= 0.0 and stim.max() <= 1.0 and stim.max() > 0.99
    tr = bound.trajectory(91)  # its active state from STIM (gamma = c STIM), as the exact model has it
    ps = bound.solution.phases[0]
    hatze = prob.model.muscles.activation_dynamics
    t = ps.start_time + 0.5 * ps.duration
    q_nlp = hatze.active_state_of_drive(ps.interpolate("drive", t)[2], ps.interpolate("lce_rel", t)[2])
    q_stim = hatze.active_state(hatze.c * bound._stim_at(ps, t)[2], ps.interpolate("lce_rel", t)[2])
    assert q_stim == pytest.approx(q_nlp, rel=1e-9)
    assert np.all(np.isfinite(tr.crank_power_W))


# slow (35-60 s): the 120 rpm start by this route is an option, off by default; the route itself
# is in the default run at 200 rpm (test_the_active_state_route_reaches_the_upper_branch_at_200_rpm)
@pytest.mark.slow
def test_the_model_without_activation_dynamics_starts_from_the_standard_active_state():
    """solve_on_off_by_active_state from the stored standard 120 rpm optimum: the standard cycle's
    active state, mapped through the drive, starts free STIM of the model without activation
    dynamics far closer to feasible than the reference guess does, and free STIM converges from it
    at once to within 1 % of that model's stored on/off optimum (the homotopy's), above the
    standard power.  The on/off from that free optimum is path-sensitive (README: with one BLAS
    thread it ran out of 2000 iterations, with two it gave 1482.3 W): it is only checked to be an
    on/off result and, where it converged, to re-simulate within 0.5 %."""
    from problems.sprint import StoredOnOff

    point = _stored("standard_120rpm")
    source = StoredOnOff.from_dict(point["on_off_seed"])
    # (the study's budget for this route, SprintStudySettings.free_route_max_iter)
    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0, activation_dynamics=False, max_iter=600))
    free, on_off = prob.solve_on_off_by_active_state(source)
    assert free.success, free.status
    stored = _stored("no_activation_dynamics_120rpm")["on_off_power_W"]
    assert free.mean_power_legs == pytest.approx(stored, rel=1e-2) and free.mean_power_legs > point["on_off_power_W"]
    n = prob.settings.cold_intervals
    unsolved = IsokineticSprint(replace(prob.settings, max_iter=0))
    reference = unsolved._solve("free", unsolved.build_free(guess=prob.reference_guess(), intervals=n),
                                solver=unsolved.seeded_free_solver)
    assert free.summary()["start_infeasibility"] < reference.summary()["start_infeasibility"] / 3
    assert on_off.kind == "on_off"
    if on_off.success:
        assert on_off.resimulate() == pytest.approx(on_off.mean_power, rel=5e-3)
    with pytest.raises(ValueError, match="without activation dynamics"):
        IsokineticSprint(SprintSettings(cadence_rpm=120.0)).solve_on_off_by_active_state(source)
    with pytest.raises(ValueError, match="continue it in cadence"):
        IsokineticSprint(SprintSettings(cadence_rpm=130.0, activation_dynamics=False)).solve_on_off_by_active_state(source)


def test_the_active_state_route_reaches_the_upper_branch_at_200_rpm():
    """The sweep's anchor without activation dynamics (active_state_anchors_rpm = (200,)): from the
    stored standard 200 rpm optimum the route reaches the upper branch (the stored point: vasti
    off at ~175 deg, 1834.9 W; the walk from 120 rpm can stay on a branch with them off at ~124
    deg, 1490 W), its on/off solved from the free optimum's own cycle (the first attempt: 1846.8 W
    on 2026-12-19, where the simulated-guess solve ran out of 600 iterations)."""
    from problems.sprint import StoredOnOff

    source = StoredOnOff.from_dict(_stored("standard_200rpm")["on_off_seed"])
    prob = IsokineticSprint(SprintSettings(cadence_rpm=200.0, activation_dynamics=False, max_iter=600))
    free, on_off = prob.solve_on_off_by_active_state(source)
    assert free.success and on_off.success, (free.status, on_off.status)
    stored = _stored("no_activation_dynamics_200rpm")
    assert on_off.mean_power_legs > (1 - 1e-2) * stored["on_off_power_W"]
    assert on_off.on_off_angles()["VAS"][1] == pytest.approx(stored["on_off_deg"]["VAS"][1], abs=10.0)
    assert on_off.mean_power_legs >= free.mean_power_legs * (1 - 1e-2)  # (the free one is on the coarse mesh)


def test_the_study_falls_back_to_the_homotopy_where_the_active_state_start_fails(monkeypatch):
    """_on_off_from_seed, standard seed -> model without activation dynamics at the same cadence:
    with no_activation_start="active_state" the active-state start first and, where its on/off
    fails, the Hatze-rate homotopy; by default the homotopy alone, except at an active-state
    anchor, where that route alone."""
    from problems import sprint, sprint_study

    class Sol:
        def __init__(self, ok):
            self.success, self.status, self.mean_power_legs = ok, "Solve_Succeeded" if ok else "Maximum_Iterations_Exceeded", 1.0

        def summary(self):
            return {"success": self.success}

    calls = []
    outcome = {"ok": True}
    monkeypatch.setattr(sprint.IsokineticSprint, "solve_on_off_by_active_state",
                        lambda self, source: calls.append("active state") or (Sol(True), Sol(outcome["ok"])))
    monkeypatch.setattr(sprint_study, "continue_to_no_activation",
                        lambda settings, source, **kw: calls.append("homotopy") or (None, Sol(True), [{"hatze_m": "x"}]))
    seed = dict(_stored("standard_120rpm"), key="standard_120rpm")
    args = {"model": "no_activation_dynamics", "cadence_rpm": 120.0, "intervals": 60, "balanced_mesh": True}
    settings = sprint_study._point_settings(args, sprint_study.SprintStudySettings())
    study = sprint_study.SprintStudySettings(no_activation_start="active_state")
    _, sol, steps = sprint_study._on_off_from_seed(args, settings, seed, study)
    assert calls == ["active state"] and sol.success and [st["from_active_state"] for st in steps] == ["free STIM", "on/off"]
    outcome["ok"] = False
    calls.clear()
    _, sol, steps = sprint_study._on_off_from_seed(args, settings, seed, study)
    assert calls == ["active state", "homotopy"] and sol.success and len(steps) == 3
    calls.clear()
    sprint_study._on_off_from_seed(args, settings, seed, sprint_study.SprintStudySettings())  # the default
    assert calls == ["homotopy"]
    # at an active-state anchor that route alone: a failure is left to the neighbours
    calls.clear()
    at160 = dict(args, cadence_rpm=160.0)
    seed160 = dict(_stored("standard_160rpm"), key="standard_160rpm")
    _, sol, _ = sprint_study._on_off_from_seed(at160, sprint_study._point_settings(at160, study), seed160,
                                               sprint_study.SprintStudySettings(active_state_anchors_rpm=(160.0,)))
    assert calls == ["active state"] and not sol.success
    with pytest.raises(ValueError, match="no_activation_start"):
        sprint_study.SprintStudySettings(no_activation_start="cold")


# slow (45-50 s): chain_rebalance_tolerance_intervals is an option, off by default
@pytest.mark.slow
def test_a_mesh_left_unbalanced_on_the_chain_is_rebalanced_in_the_second_stage():
    """A sweep's first stage leaves a split within chain_rebalance_tolerance_intervals (here: any),
    which seeds the neighbours; the second stage rebalances it to rebalance_tolerance_intervals
    before the bound and checks, and then gives what one stage gives (walk 130 -> 150 rpm from the
    stored point: 3 intervals in collapsed phases, the largest 10.0 deg; rebalanced 2, 7.6 deg),
    its first-stage record kept."""
    from problems import sprint_study

    stored = dict(_stored("standard_130rpm"), key="standard_130rpm")
    study = sprint_study.SprintStudySettings(cadences_rpm=(150.0,), models=("standard",),
                                             chain_rebalance_tolerance_intervals=60)
    args = sprint_study.point_args(study, "standard", 150.0)
    half = sprint_study.solve_point(args, seed=stored, study=study, checks_apart=True)
    assert half["success"] and half["mesh_rebalance"]["status"] == "already balanced"
    assert half["mesh_rebalance"]["tolerance_intervals"] == 60
    done = sprint_study.finish_point(args, half, study=study)
    assert done["mesh_rebalance_first_stage"] == half["mesh_rebalance"]
    assert done["mesh_rebalance"]["tolerance_intervals"] == study.rebalance_tolerance_intervals
    assert done["mesh_rebalance"]["status"] == "Solve_Succeeded" and "after" in done["mesh_rebalance"]
    assert done["on_off_power_W"] != half["on_off_power_W"] and done["on_off_seed"] != half["on_off_seed"]
    whole = sprint_study.solve_point(args, seed=stored, study=study)  # one stage: tolerance 1 at once
    assert done["mesh_rebalance"]["status"] == whole["mesh_rebalance"]["status"]
    for k in ("on_off_power_W", "resimulated_on_off_power_W", "free_power_W"):
        assert done[k] == pytest.approx(whole[k], rel=1e-9), k
    assert done["timing_s"]["rebalance"] >= done["mesh_rebalance"]["time_s"]
    with pytest.raises(ValueError, match="chain_rebalance_tolerance_intervals"):
        sprint_study.SprintStudySettings(chain_rebalance_tolerance_intervals=-1)
