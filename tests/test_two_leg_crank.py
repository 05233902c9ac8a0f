"""The two-leg crank model of the Raasch start-up: equations of motion, load, rest posture."""
import math

import numpy as np
import pytest

from problems.two_leg_crank import MUSCLE_SETS, ErgometerLoad, ForwardModel, TwoLegCrank


@pytest.fixture(scope="module")
def model():
    return TwoLegCrank()


@pytest.fixture(scope="module")
def forward(model):
    return ForwardModel(model)


def _outputs(model, s, sd, lce, v, a):
    F = model.functions["outputs"]
    return dict(zip(F.name_out(), (np.array(o).ravel() for o in F(s, sd, lce, v, a))))


def test_power_identity_holds_at_any_state(model, forward):
    """Muscle + passive joint power - friction power = rate of change of flywheel + segment energy:
    a wrong mass matrix, bias term or pedal mapping breaks it."""
    rng = np.random.default_rng(1)
    reach, checked = model.functions["reach"], 0
    while checked < 5:
        s = np.array([rng.uniform(0, 2 * math.pi), *np.radians(rng.uniform(130, 180, 2))])
        if not np.max(np.array(reach(s))) < 0.98:  # a leg that cannot reach the pedal there
            continue
        checked += 1
        sd = rng.normal(0, 4, 3)
        lce, a = rng.uniform(0.85, 1.15, 18), rng.uniform(0, 1, 18)
        v = rng.normal(0, 0.2, 18)
        o = _outputs(model, s, sd, lce, v, a)
        supplied = o["mtc_power"].sum() + o["passive_power"][0] - o["friction_power"][0]
        assert abs(supplied - o["energy_rate"][0]) < 1e-9 * max(1.0, abs(o["energy_rate"][0]))
        assert abs(o["mtc_power"].sum()) > 1.0  # the identity is not trivially 0 = 0


def test_left_leg_mirrors_right_leg(model):
    """Half a crank turn with the feet swapped swaps the legs' muscle lengths."""
    L = model.functions["mtc_length"]
    s = np.array([0.4, math.radians(150), math.radians(160)])
    swapped = np.array([s[0] + math.pi, s[2], s[1]])
    a, b = np.array(L(s)).ravel(), np.array(L(swapped)).ravel()
    np.testing.assert_allclose(a[:9], b[9:], atol=1e-12)
    np.testing.assert_allclose(a[9:], b[:9], atol=1e-12)


def test_ergometer_load_values_and_bad_input():
    load = ErgometerLoad()
    assert load.friction_torque_Nm == pytest.approx(20.0 * 6.0 / (2 * math.pi))
    assert load.effective_inertia_kgm2 == pytest.approx(1.0 * (52 / 14) ** 2)
    with pytest.raises(ValueError, match="friction_force_N"):
        ErgometerLoad(friction_force_N=-1.0)


def test_fmax_scale_is_applied_and_checked():
    from muscles.opensim_model import read_hill_parameters
    from problems.two_leg_crank import raasch_muscles

    mus = raasch_muscles(1.25)
    assert mus.names == MUSCLE_SETS
    assert mus.max_isometric_force[MUSCLE_SETS.index("VAS")] == pytest.approx(
        1.25 * read_hill_parameters("vasti_r")["max_isometric_force"])
    with pytest.raises(ValueError, match="fmax_scale"):
        raasch_muscles(0.0)
    with pytest.raises(KeyError, match="vasti_x.*Millard2012EquilibriumMuscle"):
        read_hill_parameters("vasti_x")


def test_rest_posture_is_static(model, forward):
    x0 = forward.rest_state()
    n2 = model.n_muscles
    s, lce = x0[:3], x0[6:6 + n2]
    assert s[0] == pytest.approx(-math.pi / 2)
    sdd = np.array(model.functions["accelerations"](s, np.zeros(3), lce, np.zeros(n2), np.zeros(n2))).ravel()
    assert np.all(np.abs(sdd[1:]) < 1e-8)  # feet balanced; the crank only by static friction
    assert np.all(x0[6 + n2:] == 0) and np.all(x0[3:6] == 0)


def test_simulated_energy_balance_closes(model, forward):
    """A short simulation with the right gluteus maximus on: the work it and the passive elements do
    equals the energy gained by flywheel and legs plus the friction loss (0.1 s: at 0.16 s the
    right knee reaches full extension)."""
    x0 = forward.rest_state()
    u = np.zeros(18)
    u[MUSCLE_SETS.index("GMAX")] = 1.0
    r = forward.simulate(x0, lambda t, x: u, 0.1, rtol=1e-9, atol=1e-11)
    t = np.linspace(0, r.t[-1], 4001)
    X = r.sol(t)
    n2 = model.n_muscles
    supplied, energy = [], []
    for k in range(len(t)):
        x = X[:, k]
        v = forward.fibre_velocity(x[:3], x[3:6], x[6:6 + n2], x[6 + n2:])
        o = _outputs(model, x[:3], x[3:6], x[6:6 + n2], v, x[6 + n2:])
        supplied.append(o["mtc_power"].sum() + o["passive_power"][0] - o["friction_power"][0])
        energy.append(o["flywheel_energy"][0] + o["leg_energy"][0])
    work = np.trapezoid(supplied, t)
    gained = energy[-1] - energy[0]
    assert abs(gained) > 1.0  # the muscle moved the system
    assert abs(work - gained) < 2e-3 * abs(gained)


def test_four_group_strategy_alternates_within_and_across_legs():
    from problems.two_leg_crank import FOUR_GROUPS, four_group_excitation

    exc = four_group_excitation(10.0, 200.0)
    idx = {g: [MUSCLE_SETS.index(m) for m in ms] for g, ms in FOUR_GROUPS.items()}
    for th in np.radians(np.arange(0, 360, 7.0)):
        u = exc(0.0, np.array([th, 0, 0]))
        u_half = exc(0.0, np.array([th + math.pi, 0, 0]))
        for leg in (0, 9):
            for a, b in (("E", "F"), ("T", "B")):
                assert {u[leg + i] for i in idx[a]} | {u[leg + i] for i in idx[b]} == {0.0, 1.0}
                assert u[leg + idx[a][0]] + u[leg + idx[b][0]] == 1.0
        np.testing.assert_array_equal(u[:9], u_half[9:])  # the left leg half a turn behind
    on_E = [exc(0.0, np.array([math.radians(d), 0, 0]))[MUSCLE_SETS.index("VAS")] for d in (15, 185, 195)]
    assert on_E == [1.0, 1.0, 0.0]
