"""The smooth (collocation) form of Thelen2003 against the exact form, and the implicit residual."""
import casadi as ca
import numpy as np

from muscles.activation import ThelenActivation
from muscles.thelen2003 import gait2392

MUSCLES = gait2392(["vas_lat_r", "soleus_r", "rect_fem_r"])


def test_smooth_curves_deviate_by_less_than_stated():
    strain = np.linspace(-0.02, 0.08, 20001)[:, None]
    dev_tendon = np.abs(MUSCLES.tendon_force_length(strain, True) - MUSCLES.tendon_force_length(strain)).max()
    lnorm = np.linspace(0.4, 1.8, 20001)[:, None]
    dev_passive = np.abs(MUSCLES.passive_force_length(lnorm, True) - MUSCLES.passive_force_length(lnorm)).max()
    v = np.linspace(-1.2, 1.2, 20001)[:, None]
    dev_fv = {a: np.abs(MUSCLES.force_velocity(v, a, True) - MUSCLES.force_velocity(v, a)).max()
              for a in (0.01, 0.1, 0.5, 1.0)}
    # stated tolerances (normalised force), see muscles.thelen2003.Smoothing
    assert dev_tendon < 5e-4
    assert dev_passive < 5e-4
    assert max(dev_fv.values()) < 1e-2  # of the multiplier f_V (largest at low activation)
    assert max(a * d for a, d in dev_fv.items()) < 2.5e-3  # of the active force a f_V (times f_L <= 1)
    # and the smoothing is not a no-op
    assert dev_tendon > 0 and dev_passive > 0 and min(dev_fv.values()) > 0


def test_forward_force_velocity_inverts_opensims_velocity_equation():
    v = np.linspace(-1.5, 1.5, 3001)[:, None]
    for a in (0.05, 0.4, 1.0):
        fv = MUSCLES.force_velocity(v, a)
        fl = 0.8
        v_back = MUSCLES.norm_fiber_velocity_from_force(a, fl, a * fl * fv)
        assert np.max(np.abs(v_back - v)) < 1e-10


def test_force_velocity_is_monotonic_and_continuous():
    v = np.linspace(-1.5, 1.5, 30001)[:, None]
    for smooth in (False, True):
        fv = MUSCLES.force_velocity(v, 1.0, smooth)
        assert np.all(np.diff(fv, axis=0) > 0)
        assert np.max(np.abs(np.diff(fv, axis=0))) < 1e-3


def test_equilibrium_residual_is_zero_at_opensim_states():
    m = gait2392("vas_lat_r")
    a, lm, lmt = 0.6, 0.09, 0.25
    out = m.compute(a, lm, lmt)
    r = m.equilibrium_residual(a, lm / m.optimal_fiber_length, out["norm_fiber_velocity"], lmt, smooth=False)
    assert abs(r) < 1e-12


def test_symbolic_and_numeric_evaluation_agree_vectorised():
    x = ca.SX.sym("lnorm", MUSCLES.n)
    v = ca.SX.sym("v", MUSCLES.n)
    a = ca.SX.sym("a", MUSCLES.n)
    lmt = ca.SX.sym("lmt", MUSCLES.n)
    f = ca.Function("r", [a, x, v, lmt], [MUSCLES.equilibrium_residual(a, x, v, lmt)])
    vals = (np.array([0.3, 0.7, 1.0]), np.array([0.9, 1.05, 1.2]), np.array([-0.2, 0.0, 0.3]),
            MUSCLES.resting_mt_length * np.array([1.0, 1.02, 0.98]))
    num = MUSCLES.equilibrium_residual(*vals)
    assert np.allclose(np.array(f(*vals)).ravel(), num, rtol=1e-13, atol=1e-13)


def test_smooth_activation_dynamics_close_to_exact():
    act = ThelenActivation(0.01, 0.04)
    a = np.linspace(0.01, 1, 500)[:, None]
    u = np.linspace(0, 1, 500)[None, :]
    dev = np.abs(act.derivative(u, a, smooth=True) - act.derivative(u, a)).max()
    scale = 1 / 0.01  # 1/tau_act
    assert dev < 0.02 * scale


def test_three_line_usage_from_the_readme():
    from muscles import thelen2003
    vl = thelen2003.gait2392("vas_lat_r")
    state = vl.compute(activation=0.5, fiber_length=0.09, mt_length=0.25)
    assert state["tendon_force"].shape == (1,) and state["tendon_force"][0] > 0
    assert np.isfinite(state["fiber_velocity"][0])


def test_rigid_tendon_isometric_force_at_optimal_length():
    m = gait2392(["soleus_r", "vas_lat_r"])
    phi0 = m.pennation_angle_at_optimal
    lmt = m.tendon_slack_length + m.optimal_fiber_length * np.cos(phi0)  # fibre at l_opt
    f = m.rigid_tendon_force(1.0, lmt, 0.0)
    assert np.allclose(f, m.max_isometric_force * np.cos(phi0), rtol=1e-12)
    # shortening lowers the force, lengthening raises it
    assert np.all(m.rigid_tendon_force(1.0, lmt, -0.1) < f) and np.all(m.rigid_tendon_force(1.0, lmt, 0.1) > f)


def test_symbolic_twin_evaluates_like_each_numeric_muscle():
    """One expression built on a symbolic twin gives every muscle's own numbers."""
    p = ca.SX.sym("p", len(MUSCLES[0].SYMBOLIC_FIELDS))
    twin = MUSCLES[0].with_symbolic_parameters(p)
    a, x, v, lmt = ca.SX.sym("a"), ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("lmt")
    f = ca.Function("f", [p, a, x, v, lmt], [twin.equilibrium_residual(a, x, v, lmt)[0],
                                             twin.norm_tendon_force(x, lmt)[0], twin.fiber_width])
    for i in range(MUSCLES.n):
        mus = MUSCLES[i]
        state = (0.6, 1.07, -0.25, float(mus.resting_mt_length[0]) * 1.01)
        got = [float(o) for o in f(mus.parameter_vector(), *state)]
        want = [float(mus.equilibrium_residual(*state)[0]), float(mus.norm_tendon_force(state[1], state[3])[0]),
                float(mus.fiber_width[0])]
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12), mus.names
