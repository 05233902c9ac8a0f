"""The Martin & Nichols study end to end (issue 3, section 5): all 38 muscles, both formulations."""
import numpy as np
import pandas as pd
import pytest

from problems.martin_nichols import table1
from problems.workloop_study import WorkLoopStudySettings, resolve_muscles, run_study

BIARTICULAR = table1()[table1().joints.str.contains(r"\+")].muscle.tolist() + ["TFL"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("mn")
    summary = run_study(WorkLoopStudySettings(workers=2), out, log=lambda *a: None)
    return out, summary, pd.read_csv(out / "muscles.csv"), pd.read_csv(out / "power_by_crank_angle.csv")


@pytest.fixture(scope="module")
def fine(tmp_path_factory):
    out = tmp_path_factory.mktemp("mn_fine")
    return run_study(WorkLoopStudySettings(workers=2, intervals=60, resimulate=False), out, log=lambda *a: None)


def test_every_muscle_solved_and_outputs_written(study):
    out, summary, muscles, power = study
    assert summary["muscles_solved"] == 38 and summary["muscles_failed"] == []
    assert set(muscles.ipopt_status_on_off) == {"Solve_Succeeded"}
    for f in ("summary.json", "kinematics_check.csv", "work_loops_VL_BFLH.png", "power_VL_BFLH.png",
              "joint_power_by_muscle.png", "joint_and_leg_power.png"):
        assert (out / f).exists(), f
    assert len(power) == 360


def test_joint_powers_of_biarticular_muscles_sum_to_their_power(study):
    power = study[3]
    for m in BIARTICULAR:
        joints = [c for c in power.columns if c.startswith(f"{m}_") and c.endswith("_power_W") and
                  c.split("_")[1] in ("hip", "knee", "ankle")]
        assert len(joints) == 2, m
        total = power[joints].sum(axis=1).to_numpy()
        muscle = power[f"{m}_power_W"].to_numpy()
        assert np.max(np.abs(total - muscle)) <= 1e-6 * np.max(np.abs(muscle)), m


def test_net_joint_powers_add_up_to_leg_power(study):
    power = study[3]
    net = power[["net_hip_power_W", "net_knee_power_W", "net_ankle_power_W"]].sum(axis=1)
    assert np.allclose(net, power.leg_power_W, rtol=1e-6, atol=1e-6)


def test_on_off_never_exceeds_free_excitation(study):
    m = study[2]
    assert (m.net_work_J <= m.free_excitation_work_J * (1 + 1e-6) + 1e-9).all(), \
        m.loc[m.net_work_J > m.free_excitation_work_J, ["muscle", "net_work_J", "free_excitation_work_J"]]


def test_every_optimum_resimulates_within_half_a_percent(study):
    m = study[2]
    worst = m.resimulation_relative_difference.abs()
    assert (worst < 0.005).all(), m.loc[worst >= 0.005, ["muscle", "net_work_J", "resimulated_work_J"]]


def test_leg_power_is_mesh_converged(study, fine):
    assert study[1]["settings"]["intervals"] * 2 == fine["settings"]["intervals"]
    coarse = study[1]["leg_power_mean_W"]
    assert abs(fine["leg_power_mean_W"] - coarse) / coarse < 0.005


def test_bad_inputs_fail_clearly(tmp_path):
    with pytest.raises(ValueError, match="unknown muscle.*quadriceps"):
        resolve_muscles(["VL", "quadriceps"])
    with pytest.raises(ValueError, match="cadence must be > 0"):
        WorkLoopStudySettings(cadence_rpm=0)
    with pytest.raises(ValueError, match="unknown muscle model variant"):
        WorkLoopStudySettings(model="hill")


def test_model_variant_changes_the_muscle(study, tmp_path):
    s = run_study(WorkLoopStudySettings(muscles=("VL",), workers=1, resimulate=False, model="thelen2003-defaults"),
                  tmp_path, log=lambda *a: None)
    assert s["muscles_solved"] == 1
    w = pd.read_csv(tmp_path / "muscles.csv").net_work_J.iloc[0]
    w_gait2392 = study[2].set_index("muscle").net_work_J["VL"]
    assert w > 0 and abs(w - w_gait2392) > 0.01 * w_gait2392
    assert resolve_muscles(["vl", "rect_fem_r", "soleus"]) == [("VL", "vas_lat_r"), ("RF", "rect_fem_r"),
                                                              ("Sol", "soleus_r")]
