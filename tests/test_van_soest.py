"""Properties of the van Soest & Bobbert muscle and Hatze activation (SPEC 2.3)."""
import casadi as ca
import numpy as np
import pytest

from muscles.van_soest import VanSoestMuscles, read_constants

MUS = VanSoestMuscles(("VAS",), 5250.0, 0.093, 0.160)
C = read_constants()


def test_constants_come_from_the_data_file():
    assert MUS.constants.arel == C["arel"] == 0.41
    assert MUS.constants.brel == C["brel"] == 5.2
    assert MUS.activation_dynamics.eta == C["eta"]


def test_max_shortening_velocity_is_brel_over_arel():
    v_max = -C["brel"] / C["arel"]  # l_opt/s at q = 1, optimal length
    assert MUS.ce_force(1.0, 1.0, v_max) == pytest.approx(0.0, abs=1e-12)
    assert MUS.ce_force(1.0, 1.0, v_max * 0.99) > 0
    assert MUS.ce_velocity(1.0, 1.0, 0.0) == pytest.approx(v_max, rel=1e-12)


@pytest.mark.parametrize("q,lce", [(1.0, 1.0), (0.5, 0.9), (0.2, 1.1)])
def test_force_velocity_continuous_with_slope_ratio_two(q, lce):
    h = 1e-7
    f0 = MUS.ce_force(q, lce, 0.0)
    fisom = MUS.force_length(lce)
    assert f0 == pytest.approx(q * fisom, rel=1e-12)
    left = (f0 - MUS.ce_force(q, lce, -h)) / h
    right = (MUS.ce_force(q, lce, h) - f0) / h
    assert right / left == pytest.approx(C["slopfac"], rel=1e-5)


def test_eccentric_asymptote():
    for q, lce in [(1.0, 1.0), (0.4, 0.85)]:
        f = MUS.ce_force(q, lce, 1e6)
        assert f == pytest.approx(C["fasympt"] * q * MUS.force_length(lce), rel=1e-5)


def test_inverse_force_velocity_round_trip():
    v = np.linspace(-10, 3, 2001)
    for q, lce in [(1.0, 1.0), (0.6, 1.2), (0.35, 0.8)]:
        f = MUS.ce_force(q, lce, v)
        fisom, *_ = MUS._hill(q, lce)
        inside = f / q < fisom + 0.95 * (C["fasympt"] * fisom - fisom)
        assert np.allclose(MUS.ce_velocity(q, lce, f[inside]), v[inside], atol=1e-9)


def test_hatze_active_state_limits():
    act = MUS.activation_dynamics
    assert act.active_state(0.0, 1.0) == pytest.approx(C["q0"], rel=1e-12)
    q_max = act.active_state(act.steady_gamma(1.0), 1.0)
    assert 0.99 < q_max < 1.0
    gam = np.linspace(0, C["c"], 50)
    assert np.all(np.diff(act.active_state(gam, 1.0)) > 0)
    # length dependence: shorter CE needs more calcium for the same active state
    assert act.active_state(0.3 * C["c"], 0.8) < act.active_state(0.3 * C["c"], 1.2)
    assert act.derivative(1.0, C["c"]) == pytest.approx(0.0)


def test_the_drive_is_stim_in_other_coordinates():
    """Without activation dynamics (gamma = c STIM) the drive u is one-to-one with STIM on [0, 1]
    -> [0, u_max], gives the same active state at every fibre length, and q is linear in u at
    optimal length, where in STIM it is flat at both ends (the free-STIM bound's trouble)."""
    act = MUS.activation_dynamics
    stim = np.linspace(0.0, 1.0, 41)
    u = act.drive_of_stim(stim)
    assert u[0] == 0.0 and u[-1] == pytest.approx(act.max_drive(), rel=1e-15) and np.all(np.diff(u) > 0)
    assert act.stim_of_drive(u) == pytest.approx(stim, abs=1e-12)
    for lce in (0.55, 0.8, 1.0, 1.3, 1.6):
        q = act.active_state(act.steady_gamma(stim), lce)
        assert act.active_state_of_drive(u, lce) == pytest.approx(q, rel=1e-12)
        assert act.drive_of_active_state(q, lce) == pytest.approx(u, abs=1e-12)
    at_lopt = act.active_state_of_drive(u, 1.0)
    assert at_lopt == pytest.approx(C["q0"] + (1 - C["q0"]) * u, rel=1e-12)
    # in STIM: no slope at STIM = 0, and q within 4 % of its maximum from STIM 0.4 on
    h = 1e-4
    assert (act.active_state(act.steady_gamma(h), 1.0) - C["q0"]) / h < 1e-3
    assert act.active_state(act.steady_gamma(0.4), 1.0) > 0.96 * at_lopt[-1]
    # symbolic too (the NLP's form): smooth in u at u = 0
    x = ca.SX.sym("u")
    dq = ca.Function("dq", [x], [ca.jacobian(act.active_state_of_drive(x, 0.9), x)])
    assert np.isfinite(float(dq(0.0))) and float(dq(0.0)) > 0


def test_see_force_is_fmax_at_four_percent_strain():
    ls = MUS.tendon_slack_length
    assert MUS.see_force(ls * (1 + C["see_strain"]))[0] == pytest.approx(1.0, rel=1e-12)
    assert MUS.see_force(ls * 0.99)[0] == 0.0


def test_pee_half_fmax_at_one_plus_width():
    lopt = MUS.optimal_fiber_length
    assert MUS.pee_force(lopt * (1 + C["width"]))[0] == pytest.approx(0.5, rel=1e-12)
    assert MUS.pee_force(lopt * 1.39)[0] == 0.0


def test_smooth_form_close_and_symbolic():
    v = np.linspace(-8, 3, 4001)
    dev = np.abs(MUS.ce_force(1.0, 1.0, v, smooth=True) - MUS.ce_force(1.0, 1.0, v)).max()
    assert 0 < dev < 0.01
    q, l, vv = ca.SX.sym("q"), ca.SX.sym("l"), ca.SX.sym("v")
    f = ca.Function("f", [q, l, vv], [MUS.ce_force(q, l, vv, smooth=True)])
    assert float(f(0.7, 1.05, -1.0)) == pytest.approx(float(MUS.ce_force(0.7, 1.05, -1.0, smooth=True)))


def test_bad_parameters():
    with pytest.raises(ValueError, match="SOL.*F_max"):
        VanSoestMuscles(("SOL",), -3000.0, 0.055, 0.246)


def test_rigid_see_isometric_force():
    lmtc = MUS.tendon_slack_length + MUS.optimal_fiber_length
    assert MUS.rigid_tendon_force(1.0, lmtc, 0.0)[0] == pytest.approx(5250.0, rel=1e-12)


@pytest.mark.parametrize("q,lce", [(1.0, 1.0), (0.005, 1.2), (0.005, 0.8), (0.4, 1.3)])
def test_linear_tails_are_one_curve_with_their_inverse(q, lce):
    """With linear tails (the model without activation dynamics) forward and inverse force-velocity
    forms agree from fast shortening (negative force) to lengthening at 2000 l_opt/s, and both
    tails join the hyperbolas with equal value and slope."""
    v = np.unique(np.concatenate([np.linspace(-25, 3, 1401), np.geomspace(3, 2000, 200)]))
    f = MUS.ce_force(q, lce, v, linear_tails=True)
    assert np.all(np.diff(f) > 0)  # a handle on v everywhere: dF/dv > 0
    assert np.allclose(MUS.ce_velocity(q, lce, f, linear_tails=True), v, rtol=1e-9, atol=1e-9)
    fisom, a_r, b_r, f_asy, c_e = MUS._hill(q, lce)
    for v_join in (-b_r * fisom / a_r, 19.0 * c_e):
        h = 1e-6 * max(1.0, abs(v_join))
        below, at, above = (MUS.ce_force(q, lce, v_join + d, linear_tails=True) for d in (-h, 0.0, h))
        bare = MUS.ce_force(q, lce, v_join)
        assert at == pytest.approx(bare, rel=1e-9, abs=1e-12)
        assert (at - below) / h == pytest.approx((above - at) / h, rel=1e-3)
    # inside the joins the curve is the bare one
    inner = np.linspace(-b_r * fisom / a_r * 0.999, 19.0 * c_e * 0.999, 50)
    np.testing.assert_allclose(MUS.ce_force(q, lce, inner, linear_tails=True), MUS.ce_force(q, lce, inner), rtol=1e-12)


@pytest.mark.parametrize("q,lce", [(1.0, 1.0), (0.005, 1.2), (0.4, 1.3)])
def test_force_velocity_branch_marks_where_the_tails_differ_from_the_hyperbolas(q, lce):
    """force_velocity_branch is 0 exactly where ce_force with and without tails agree (the check
    that a solution of the sprint NLP, which uses the tails, is one of the original model)."""
    v = np.unique(np.concatenate([np.linspace(-20, 3, 700), np.geomspace(3, 500, 200)]))
    branch = MUS.force_velocity_branch(q, lce, v)
    with_tails, bare = MUS.ce_force(q, lce, v, linear_tails=True), MUS.ce_force(q, lce, v)
    same = np.isclose(with_tails, bare, rtol=1e-12, atol=1e-14)
    assert np.array_equal(branch == 0, same)
    assert {-1, 0, 1} <= set(branch.tolist())  # the grid reaches both tails
    assert np.all(v[branch == 1] > 0) and np.all(v[branch == -1] < 0)
