"""Thelen2003 (exact form) against OpenSim 4.6 itself.

The fixture was written by tools/opensim_thelen_reference.py running OpenSim in its own
environment; this test needs no OpenSim.
"""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from muscles.thelen2003 import gait2392

FIXTURE = Path(__file__).parent / "fixtures" / "thelen2003_opensim_reference.csv"
REF = pd.read_csv(FIXTURE, comment="#")
REQUIRED = {"soleus_r", "vas_lat_r", "rect_fem_r", "bifemlh_r", "med_gas_r", "glut_max2_r"}
TOL = 1e-9


def test_fixture_covers_the_regions_the_issue_asks_for():
    assert REQUIRED <= set(REF.muscle)
    fv = REF.force_velocity_multiplier
    flen = 1.8
    assert (fv < 0).any(), "concentric linear extrapolation"
    assert ((fv > 0) & (fv < 1)).any(), "concentric"
    assert ((fv > 1) & (fv < 0.95 * flen)).any(), "eccentric"
    assert (fv > 0.95 * flen).any(), "eccentric linear extrapolation"
    assert (REF.passive_fiber_force_N > 0).any()
    assert REF.pennation_angle_rad.max() > 0.5  # strong pennation
    regions = set()
    for name, g in REF.groupby("muscle"):
        m = gait2392(name)
        strain = g.tendon_length_m / m.tendon_slack_length[0] - 1
        regions |= {"toe"} if ((strain > 0) & (strain < m.toe_strain[0])).any() else set()
        regions |= {"linear"} if (strain > m.toe_strain[0]).any() else set()
    assert regions == {"toe", "linear"}


@pytest.mark.parametrize("name", sorted(REF.muscle.unique()))
def test_exact_form_matches_opensim(name):
    g = REF[REF.muscle == name]
    m = gait2392(name)
    out = m.compute(g.activation.values, g.fiber_length_m.values, g.mt_length_m.values)
    fmax = m.max_isometric_force[0]
    vscale = m.max_contraction_velocity[0] * m.optimal_fiber_length[0]
    checks = [("fiber_velocity", "fiber_velocity_m_s", vscale), ("tendon_force", "tendon_force_N", fmax),
              ("active_fiber_force", "active_fiber_force_N", fmax),
              ("passive_fiber_force", "passive_fiber_force_N", fmax),
              ("pennation_angle", "pennation_angle_rad", 1.0), ("tendon_length", "tendon_length_m", 1.0),
              ("norm_fiber_velocity", "norm_fiber_velocity", 1.0)]
    for key, col, scale in checks:
        ref = g[col].values
        # relative error, measured against the quantity's natural scale where the value is ~0
        err = np.abs(out[key] - ref) / np.maximum(np.abs(ref), scale)
        assert err.max() <= TOL, (key, err.max())
    dadt = m.activation_dynamics.derivative(g.excitation.values, g.activation.values)
    ref = g.activation_derivative_1_s.values
    assert (np.abs(dadt - ref) / np.maximum(np.abs(ref), 1.0)).max() <= TOL


def test_parameters_are_read_from_the_osim_file():
    m = gait2392("vas_lat_r")
    assert m.max_isometric_force[0] == 1871.0
    assert m.optimal_fiber_length[0] == pytest.approx(0.084)
    assert m.tendon_slack_length[0] == pytest.approx(0.157)
    assert m.KshapeActive[0] == 0.5 and m.Flen[0] == 1.8 and m.Af[0] == pytest.approx(0.3)
    assert m.activation_time_constant[0] == pytest.approx(0.01)
    assert m.deactivation_time_constant[0] == pytest.approx(0.04)
