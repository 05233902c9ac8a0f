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
