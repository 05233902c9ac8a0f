"""Isokinetic sprint pedalling (van Soest & Casius 2000) at 120 rpm: SPEC 5 properties of the optimum."""
import numpy as np
import pytest

from problems.sprint import IsokineticSprint, SprintSettings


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


def test_energy_bookkeeping_closes(solved):
    """Muscle work + passive work = crank work + change of segment energy over the cycle."""
    _, res = solved
    for kind in ("on_off", "free"):
        b = res[kind].energy_balance()
        assert abs(b["imbalance_J"]) < 1e-3 * b["muscle_work_J"], (kind, b)
        assert abs(b["segment_energy_change_J"]) < 1e-6 * b["muscle_work_J"]  # periodic
        assert b["worst_power_residual_W"] < 1e-6 * np.abs(b["crank_work_J"])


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


def test_a_pattern_that_overextends_the_leg_stops_the_forward_simulation():
    from problems.sprint import GUESS_PATTERN_DEG, ForwardSimulationError

    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    with pytest.raises(ForwardSimulationError, match="stopped at t = "):
        prob.forward_power(GUESS_PATTERN_DEG, cycles=2)


def test_failed_solve_is_never_an_optimum():
    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0, max_iter=3))
    free = prob.solve_free()
    assert not free.success
    with pytest.raises(Exception, match="failed"):
        free.mean_power


@pytest.mark.slow
def test_mesh_doubling(solved):
    prob, res = solved
    fine = IsokineticSprint(SprintSettings(cadence_rpm=120.0, intervals=120)).solve()
    assert fine["on_off"].success
    assert fine["on_off"].mean_power == pytest.approx(res["on_off"].mean_power, rel=5e-3)


def test_stored_on_off_reproduces_the_solution(solved):
    """What a sweep point hands its neighbours (JSON samples) is the optimum it stores."""
    import json

    from problems.sprint import StoredOnOff, _PhaseWindow

    _, res = solved
    on_off = res["on_off"]
    stored = StoredOnOff.from_dict(json.loads(json.dumps(StoredOnOff.of(on_off).to_dict())))
    assert stored.cadence_rpm == 120.0 and stored.solved_events() == [tuple(e) for e in on_off.solved_events()]
    t = np.linspace(0, on_off.period, 37)[:-1] + 1e-3
    exact = _PhaseWindow(on_off.solution, 0.0, on_off.period, on_off.period)
    for name in ("foot_angle", "lce_rel", "gamma_rel"):
        assert np.allclose(stored.solution.interpolate(name, t), exact.interpolate(name, t), atol=2e-3), name


def test_on_off_continues_to_a_neighbouring_cadence(solved):
    """One 5 rpm continuation step from the 120 rpm on/off optimum converges, keeps one interval
    per muscle at nearby crank angles, and stays below its own free-STIM bound."""
    from problems.sprint import StoredOnOff, continue_on_off

    prob, res = solved
    seed = StoredOnOff.of(res["on_off"])
    p125, sol, steps = continue_on_off(SprintSettings(cadence_rpm=125.0), seed)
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


def test_continuation_step_must_be_positive(solved):
    from problems.sprint import StoredOnOff, continue_on_off

    with pytest.raises(ValueError, match="step_rpm"):
        continue_on_off(SprintSettings(cadence_rpm=125.0), StoredOnOff.of(solved[1]["on_off"]), step_rpm=0)


def test_periodic_calcium_is_the_periodic_solution():
    """The calcium guess of a continuation step: one cycle of d(gamma)/dt = m (STIM - gamma) from
    it, integrated by scipy, ends where it started, and matches it along the way."""
    from scipy.integrate import solve_ivp

    from problems.sprint import periodic_calcium

    m, pats = 11.25, [[1, 0], [1, 1], [0, 1], [0, 0]]
    starts, durations = np.array([0.1, 0.2, 0.35, 0.5]), np.array([0.1, 0.15, 0.15, 0.1])
    gamma = periodic_calcium(m, pats, starts, durations)

    def stim(t):
        k = np.searchsorted(starts, 0.1 + np.mod(t - 0.1, 0.5), side="right") - 1
        return np.asarray(pats[k], float)

    t = np.linspace(0.1, 0.6, 11)
    sol = solve_ivp(lambda t, y: m * (stim(t) - y), (0.1, 0.6), gamma(np.array([0.1]))[:, 0], t_eval=t,
                    max_step=1e-3, rtol=1e-10, atol=1e-12)
    assert np.allclose(sol.y, gamma(t), atol=1e-7)
    assert np.allclose(sol.y[:, -1], sol.y[:, 0], atol=1e-7) and 0 < gamma(t).min() and gamma(t).max() < 1
