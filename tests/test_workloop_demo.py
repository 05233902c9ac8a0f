"""The foundation's end-to-end job (issue section 5): vas_lat_r, Thelen tau 10/40 ms, +-4 % at 2 Hz."""
import json

import numpy as np
import pytest

from muscles import gait2392
from problems.demo import run_demo
from problems.kinematics import sinusoid
from problems.workloop import WorkLoop, WorkLoopSettings


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    summary = run_demo(out, log=lambda *a: None)
    return out, summary


def test_demo_writes_summary_and_figure(demo):
    out, summary = demo
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["formulations"]["on_off"]["ipopt_status"] == "Solve_Succeeded"
    for key in ("work_J", "mean_power_W", "onset_deg", "offset_deg", "onset_ms", "offset_ms", "solve_time_s"):
        assert key in on_disk["formulations"]["on_off"]
    assert (out / "work_loop.png").stat().st_size > 10_000


def test_on_off_does_not_exceed_free_bound(demo):
    f = demo[1]["formulations"]
    # the bound is solved seeded by the on/off optimum; equality is allowed to IPOPT's tolerance
    assert f["on_off"]["work_J"] <= f["free"]["work_J"] * (1 + 1e-6)
    assert f["on_off"]["work_J"] > 0


def test_both_resimulate_within_half_a_percent(demo):
    for kind in ("free", "on_off"):
        e = demo[1]["formulations"][kind]
        assert abs(e["resimulation_relative_difference"]) < 0.005, kind


def test_timing_is_consistent(demo):
    e = demo[1]["formulations"]["on_off"]
    assert e["stimulation_duration_ms"] == pytest.approx(np.mod(e["offset_ms"] - e["onset_ms"], 500.0), abs=1e-6)
    assert e["onset_deg"] == pytest.approx(e["onset_ms"] / 500.0 * 360.0)
    # stimulation starts before shortening starts (activation needs time): lead > 0
    assert e["onset_lead_before_shortening_ms"] > 0


def test_mesh_doubling_changes_work_by_less_than_half_a_percent(demo):
    mus = gait2392("vas_lat_r")
    kin = sinusoid(float(mus.resting_mt_length[0]), 0.04, 2.0)
    fine = WorkLoop(mus, kin, WorkLoopSettings(intervals=120)).solve_on_off()
    assert fine.success
    coarse = demo[1]["formulations"]["on_off"]["work_J"]
    assert abs(fine.work - coarse) / coarse < 0.005


def test_seed_nlp_is_built_once_and_shared_without_leaking_between_muscles():
    """The fixed-time seed takes each muscle's numbers and l_MT(t) as NLP parameters."""
    settings = WorkLoopSettings(intervals=30)
    loops = []
    for name in ("vas_lat_r", "soleus_r", "vas_lat_r"):
        mus = gait2392(name)
        loops.append(WorkLoop(mus, sinusoid(float(mus.resting_mt_length[0]), 0.04, 2.0), settings))
    first, other, again = (wl.solve_free() for wl in loops)
    assert first.success and other.success and again.success
    assert first.ocp is other.ocp is again.ocp
    assert again.solution.stats["build_time_s"] == first.solution.stats["build_time_s"]  # not rebuilt
    assert again.work == pytest.approx(first.work, rel=1e-9)
    assert abs(other.work - first.work) > 0.1 * first.work  # soleus is not the vastus
    # each solution keeps the numbers its solve saw
    assert first.solution.constants["muscle_parameters"] == pytest.approx(loops[0].muscle.parameter_vector())
    assert other.solution.constants["muscle_parameters"] == pytest.approx(loops[1].muscle.parameter_vector())


def test_failed_solve_is_reported_not_returned(demo):
    mus = gait2392("vas_lat_r")
    kin = sinusoid(float(mus.resting_mt_length[0]), 0.04, 2.0)
    wl = WorkLoop(mus, kin, WorkLoopSettings(max_iter=2))
    res = wl.solve_on_off()
    assert not res.success and res.status == "Maximum_Iterations_Exceeded"
    summary = res.summary()
    assert "work_J" not in summary and summary["ipopt_status"] == "Maximum_Iterations_Exceeded"


def test_workloop_input_errors():
    mus = gait2392(["vas_lat_r", "soleus_r"])
    kin = sinusoid(0.24, 0.04, 2.0)
    with pytest.raises(ValueError, match="one muscle"):
        WorkLoop(mus, kin)
    with pytest.raises(ValueError, match="frequency must be > 0"):
        sinusoid(0.24, 0.04, 0.0)
    with pytest.raises(ValueError, match="tau_act"):
        WorkLoopSettings(tau_act=-0.01)
