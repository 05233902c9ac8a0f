"""The start-up problem's pieces that work: settings checks and a guess the legs can reach."""
import math

import numpy as np
import pytest

from problems.startup import StartupProblem, StartupSettings


def test_bad_settings_fail_clearly():
    with pytest.raises(ValueError, match="duration_s"):
        StartupSettings(duration_s=0.0)
    with pytest.raises(ValueError, match="intervals"):
        StartupSettings(intervals=2)


def test_ramp_guess_starts_at_rest_and_keeps_both_legs_on_the_pedals():
    p = StartupProblem(StartupSettings(duration_s=2.0))
    x0 = p.rest_state()
    g = p.ramp_guess(x0)
    reach = p.model.functions["reach"]
    assert g["crank_angle"](0.0) == pytest.approx(math.radians(-90.0))
    assert g["crank_angle"](2.0) - g["crank_angle"](0.0) == pytest.approx(4 * math.pi)
    np.testing.assert_allclose(g["foot_angles"](0.0), x0[1:3])
    for t in np.linspace(0, 2.0, 81):
        s = np.array([g["crank_angle"](t), *g["foot_angles"](t)])
        r = np.array(reach(s)).ravel()
        assert np.all(np.isfinite(r)) and np.all(r < 0.98), (t, r)


def test_consistent_guess_satisfies_the_first_stage_constraints():
    """The reserves take exactly the guess's dynamic mismatch, the muscles are simulated along its
    motion: the first stage starts feasible up to interpolation (the old guess started at 17)."""
    import casadi as ca
    from ocp.transcription import Transcription

    p = StartupProblem(StartupSettings(intervals=40))  # 50 ms intervals (at 100 ms: 0.19, the mesh's error)
    x0 = p.rest_state()
    g = p.consistent_guess(x0)
    tr = Transcription(p.build(g), "SX")
    w0 = tr.initial_guess(None)
    gv = np.array(ca.Function("g", [tr.w, tr.constants_mx], [tr.g])(w0, tr.constant_values())).ravel()
    violation = np.maximum(tr.lbg - gv, gv - tr.ubg)
    assert np.max(violation) < 0.1
    # the reserves are what the ramp needs: the flywheel's inertia times the ramp's acceleration, at least
    alpha = p.settings.guess_crank_acceleration
    assert g["reserve"](1.0)[0] > 0.5 * p.model.crank_inertia_kgm2 * alpha


def test_four_group_map_ties_partners_and_legs():
    from problems.startup import four_group_map
    from problems.two_leg_crank import FOUR_GROUPS, MUSCLE_SETS

    A, b = four_group_map()
    n = len(MUSCLE_SETS)
    rng = np.random.default_rng(0)
    for g in rng.uniform(0, 1, (5, 2)):
        u = A @ g + b
        assert np.all((u >= 0) & (u <= 1))
        idx = {grp: [MUSCLE_SETS.index(m) for m in ms] for grp, ms in FOUR_GROUPS.items()}
        for grp, partner in (("E", "F"), ("T", "B")):
            for i in idx[grp]:
                for j in idx[partner]:
                    assert u[i] + u[j] == pytest.approx(1.0)  # partner alternates
                assert u[i] + u[n + i] == pytest.approx(1.0)  # contralateral counterpart alternates
        assert u[idx["E"][0]] == pytest.approx(g[0]) and u[idx["T"][0]] == pytest.approx(g[1])


def test_muscle_power_split_adds_up():
    """Each muscle's power s'^T Q_i equals -F_i dl_MT/dt, and summed over the muscles the crank's
    share is what their forces alone do to the crank's kinetic energy."""
    from problems.two_leg_crank import ForwardModel, TwoLegCrank

    m = TwoLegCrank()
    fm = ForwardModel(m)
    x, n2 = fm.rest_state(), m.n_muscles
    s, sd = x[:3], np.array([4.0, 1.5, -2.5])
    lce, a = x[6:6 + n2] * 1.03, np.linspace(0.1, 0.9, n2)
    v = fm.fibre_velocity(s, sd, lce, a)
    o = {k: np.array(val).ravel() for k, val in m.functions["outputs"].call(
        dict(s=s, sd=sd, lce_rel=lce, v_rel=v, activation=a)).items()}
    np.testing.assert_allclose(o["muscle_power"], o["mtc_power"], atol=1e-9)
    assert np.any(np.abs(o["muscle_power"] - o["muscle_power_to_crank"]) > 1.0)  # the limb takes a share
    # muscles alone: the accelerations minus those of the same legs with (almost) no muscle force
    from problems.two_leg_crank import raasch_muscles
    weak = TwoLegCrank(muscles=raasch_muscles(fmax_scale=1e-12))
    with_muscles = np.array(m.functions["accelerations"](s, sd, lce, v, a)).ravel()
    none = np.array(weak.functions["accelerations"](s, sd, lce, v, a)).ravel()
    induced = m.crank_inertia_kgm2 * sd[0] * (with_muscles[0] - none[0])
    assert np.sum(o["muscle_power_to_crank"]) == pytest.approx(induced, rel=1e-6)


@pytest.fixture(scope="module")
def short_start():
    """A short start (0.4 s, 16 intervals): the optimum by the reserve continuation from the ramp
    guess, the four-group strategy continued from it (from the ramp guess its last stage did not
    converge in 1000 iterations on this mesh)."""
    p = StartupProblem(StartupSettings(duration_s=0.4, intervals=16))
    optimal = p.solve(strategy="optimal")
    assert optimal.success, optimal.status
    return p, {"optimal": optimal, "four_group": p.solve_four_group_from(optimal)}


def test_short_start_solves_and_its_bookkeeping_closes(short_start):
    p, res = short_start
    for k, r in res.items():
        assert r.success, (k, r.status)
        assert [h["stage"] for h in r.history][-1] in ("no_reserve", "tied_by_penalty")
        assert r.crank_progress_rad > 0
        eb = r.energy_balance()
        e = r.first_cycle_energy()
        assert e.net_muscle_energy_J.sum() == pytest.approx(eb["muscle_work_J"], rel=1e-3)
    # the bookkeeping closes to 1 % for the optimum; the four-group optimum, whose tied excitations
    # switch whole groups at once, is off by more on this 25 ms mesh (between-node error of the mesh)
    eb = res["optimal"].energy_balance()
    scale = abs(eb["muscle_work_J"]) + abs(eb["friction_work_J"]) + abs(eb["energy_change_J"])
    assert abs(eb["imbalance_J"]) < 0.01 * scale, eb
    # the four-group strategy is the optimal problem with tied excitations: it cannot do better
    assert res["four_group"].crank_progress_rad <= res["optimal"].crank_progress_rad * (1 + 1e-6)


def test_four_group_excitations_follow_the_map(short_start):
    """Every excitation is the map of the two group signals (E/F and T/B alternating, mirrored
    across the legs): exactly when the tied stage converged, else to 1e-4 (the last penalty
    stage); a stored four-group optimum re-solves in its own formulation."""
    from problems.startup import four_group_map

    p, res = short_start
    fg = res["four_group"]
    stages = [h["stage"] for h in fg.history]
    assert stages[:len(p.settings.tie_weights)] == ["tie_weight"] * len(p.settings.tie_weights)
    exact = stages[-1] == "no_reserve"
    assert exact or stages[-2:] == ["no_reserve", "tied_by_penalty"]
    grid = np.linspace(0.0, p.settings.duration_s, 41)[:-1] + 0.005
    u = np.atleast_2d(fg.solution.sample(fg.ocp.excitation_expr, grid=grid)[1])
    g = np.atleast_2d(fg.solution.phase(0).interpolate("group_excitation", grid))
    A, b = four_group_map()
    np.testing.assert_allclose(u, A @ g + b[:, None], atol=1e-9 if exact else 1e-4)
    again = p.resolve(fg.to_dict(), "four_group")
    assert again.success and again.history[-1]["iterations"] <= 5
    assert again.crank_progress_rad == pytest.approx(fg.crank_progress_rad, rel=1e-6)


def test_short_start_resimulates_and_resolves(short_start):
    p, res = short_start
    r = res["optimal"]
    rs = r.resimulate()
    assert rs["completed"] and rs["t_end_s"] == pytest.approx(p.settings.duration_s)
    assert rs["simulated_crank_progress_rad"] == pytest.approx(r.crank_progress_rad, rel=0.02)
    again = p.resolve(r.to_dict(), "optimal")
    assert again.success and again.history[-1]["iterations"] <= 5  # warm start from its multipliers
    assert again.crank_progress_rad == pytest.approx(r.crank_progress_rad, rel=1e-6)


def test_startup_strategy_must_be_known():
    p = StartupProblem(StartupSettings(duration_s=0.4, intervals=8))
    with pytest.raises(ValueError, match="strategy"):
        p.build(guess={}, strategy="three_group")


def test_stored_optimum_is_recognised_by_its_settings(tmp_path, monkeypatch):
    """A stored result of the same settings is reused (its tuples come back from JSON as lists)."""
    import json
    from dataclasses import asdict

    from problems import startup_study

    p = StartupProblem(StartupSettings(duration_s=0.4, intervals=8))
    path = tmp_path / "four_group.json"
    path.write_text(json.dumps({"settings": asdict(p.settings), "strategy": "four_group", "success": False,
                                "status": "Maximum_Iterations_Exceeded", "stages": []}))
    monkeypatch.setattr(p, "solve", lambda **kw: pytest.fail("solved again"))
    got = startup_study._solve_or_reuse(p, "four_group", path, force=False, skip_failed=True, log=lambda m: None)
    assert not got.success and "stored" in got.summary()["status"]
