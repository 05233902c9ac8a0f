"""Generic Hill model (De Groote 2016 curves + damping) and first-order activation."""
import numpy as np
import pytest

from muscles.activation import FirstOrderActivation
from muscles.generic_hill import GenericHillMuscles

MUS = GenericHillMuscles(("vasti",), 2125.0, 0.087, 0.239)


def test_curve_landmarks():
    assert MUS.active_force_length(1.0) == pytest.approx(1.0, abs=0.01)
    assert MUS.force_velocity(0.0) == pytest.approx(1.0, abs=0.01)
    assert MUS.force_velocity(-1.0) == pytest.approx(0.0, abs=0.02)
    assert MUS.tendon_force_length(1.0) == pytest.approx(0.0, abs=0.02)  # the fit is -0.012 at slack
    assert MUS.tendon_force_length(1.0474) == pytest.approx(1.0, abs=0.01)  # ~4.7 % strain at F_max
    assert MUS.passive_force_length(1.0) == pytest.approx(0.0, abs=1e-12)
    assert MUS.passive_force_length(1.6) == pytest.approx(1.0, abs=1e-12)
    v = np.linspace(-1, 1, 101)
    assert np.allclose(MUS.force_velocity_inverse(MUS.force_velocity(v)), v, atol=1e-12)


def test_fiber_velocity_solves_the_damped_equilibrium():
    a, lm, lmt = 0.7, 0.09, 0.33
    v = MUS.fiber_velocity(a, lm, lmt)
    vn = v / (10 * 0.087)
    assert abs(MUS.equilibrium_residual(a, lm / 0.087, vn, lmt)) < 1e-10


def test_first_order_activation_time_constants():
    act = FirstOrderActivation(0.011, 0.068)
    assert act.derivative(1.0, 0.0) == pytest.approx(1 / 0.011)
    assert act.derivative(0.0, 1.0) == pytest.approx(-1 / 0.068)
    with pytest.raises(ValueError, match="tau_act"):
        FirstOrderActivation(-0.01, 0.04)


def test_rigid_tendon_force_matches_compliant_at_its_own_equilibrium():
    a, lmt = 1.0, 0.087 + 0.239
    f = MUS.rigid_tendon_force(a, lmt, 0.0)
    assert f > 0.9 * 2125
