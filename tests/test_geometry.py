"""Polynomial fits of gait2392 muscle paths against OpenSim points held out of the fit."""
import casadi as ca
import pandas as pd
import pytest

from muscles.geometry import fit_report, gait2392_path, geometry_table
from muscles.opensim_model import MuscleNotFoundError

TABLE1 = pd.read_csv("muscles/data/martin_nichols2018_table1.csv", comment="#")
REPORT = fit_report().set_index("muscle")


def test_all_38_muscles_are_exported():
    assert set(TABLE1.opensim_name) == set(geometry_table().muscle)
    assert len(REPORT) == 38


@pytest.mark.parametrize("muscle", sorted(TABLE1.opensim_name))
def test_fit_error_on_held_out_points(muscle):
    r = REPORT.loc[muscle]
    assert r.length_rms_mm < 0.5, f"{muscle}: length RMS {r.length_rms_mm:.3f} mm"
    assert r.moment_arm_rms_mm < 2.0, f"{muscle}: moment-arm RMS {r.moment_arm_rms_mm:.3f} mm"


@pytest.mark.parametrize("muscle", ["rect_fem_r", "med_gas_r", "vas_lat_r"])
def test_moment_arms_are_minus_the_length_derivative(muscle):
    p = gait2392_path(muscle)
    q = {"hip": 0.9, "knee": -1.2, "ankle": 0.1}
    ma = p.moment_arms(q)
    h = 1e-6
    for j in p.joints:
        up, dn = dict(q), dict(q)
        up[j] += h
        dn[j] -= h
        assert ma[j] == pytest.approx(-(p.length(up) - p.length(dn)) / (2 * h), rel=1e-6, abs=1e-9)


def test_path_evaluates_on_casadi_symbols():
    p = gait2392_path("rect_fem_r")
    q = {j: ca.SX.sym(j) for j in ("hip", "knee", "ankle")}
    f = ca.Function("l", [q["hip"], q["knee"]], [p.length(q)])
    assert float(f(0.9, -1.2)) == pytest.approx(p.length({"hip": 0.9, "knee": -1.2}))


def test_uniarticular_muscles_do_not_depend_on_other_joints():
    t = geometry_table()
    hold = t[(t.set == "holdout") & (t.muscle == "soleus_r")]
    assert hold.moment_arm_hip_m.abs().max() < 1e-12 and hold.moment_arm_knee_m.abs().max() < 1e-12
    assert gait2392_path("soleus_r").joints == ("ankle",)


def test_unknown_muscle():
    with pytest.raises(MuscleNotFoundError, match="no geometry for muscle 'quadriceps'"):
        gait2392_path("quadriceps")


RAASCH_SETS = {"hamstrings_r": "HAM", "bifemsh_r": "BFsh", "glut_max_r": "GMAX", "iliopsoas_r": "IL",
               "rect_fem_r": "RF", "vasti_r": "VAS", "gastroc_r": "GAS", "soleus_r": "SOL", "tib_ant_r": "TA"}


def test_gait10dof18musc_paths_for_raaschs_nine_sets_fit_held_out_points():
    from muscles.geometry import GAIT10DOF18MUSC_GEOMETRY_FILE, gait10dof18musc_path

    report = fit_report(GAIT10DOF18MUSC_GEOMETRY_FILE).set_index("muscle")
    assert set(report.index) == set(RAASCH_SETS)
    for muscle, r in report.iterrows():
        assert r.length_rms_mm < 0.5 and r.moment_arm_rms_mm < 2.0, (muscle, r.length_rms_mm, r.moment_arm_rms_mm)
    # anatomy: the vasti extend the knee only, the hamstrings cross hip and knee
    assert gait10dof18musc_path("vasti_r").joints == ("knee",)
    assert gait10dof18musc_path("hamstrings_r").joints == ("hip", "knee")
