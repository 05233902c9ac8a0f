"""Sweeps: resume, failed points, seeding from neighbours, executors; the sprint sweep's input checks."""
import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from problems.sprint import SprintSettings, mesh_split, pattern_of_phases, sort_events
from problems.sprint_study import parse_sweep
from problems.sweep import run_sweep


def _points(n=5):
    return [(f"p{i}", {"x": float(i)}) for i in range(n)]


def _square(args, seed):
    if args["x"] == 3:
        return {"success": False, "status": "Infeasible_Problem_Detected"}
    return {"success": True, "status": "Solve_Succeeded", "y": args["x"] ** 2,
            "seed": None if seed is None else seed["key"]}


def test_failed_point_is_reported_and_the_rest_continue(tmp_path):
    with ThreadPoolExecutor(2) as ex:
        res = run_sweep(_points(), _square, tmp_path, executor=ex, workers=2, log=lambda *a: None)
    assert [res[f"p{i}"]["success"] for i in range(5)] == [True, True, True, False, True]
    assert res["p3"]["status"] == "Infeasible_Problem_Detected"
    assert json.loads((tmp_path / "p3.json").read_text())["success"] is False
    assert res["p4"]["y"] == 16


def _counting(calls):
    def counting(args, seed):
        calls.append(args["x"])
        return _square(args, seed)
    return counting


def test_resume_skips_solved_points_and_retries_failed(tmp_path):
    calls = []
    counting = _counting(calls)
    with ThreadPoolExecutor(1) as ex:
        run_sweep(_points(), counting, tmp_path, executor=ex, workers=1, log=lambda *a: None)
        assert sorted(calls) == [0, 1, 2, 3, 4]
        calls.clear()
        run_sweep(_points(), counting, tmp_path, executor=ex, workers=1, log=lambda *a: None)
    assert calls == [3.0]  # only the failed point is solved again


def test_stored_failures_can_be_kept(tmp_path):
    """retry_failed=False regenerates from disk: nothing is solved again, the failure stays reported."""
    calls = []
    counting = _counting(calls)
    with ThreadPoolExecutor(1) as ex:
        run_sweep(_points(), counting, tmp_path, executor=ex, workers=1, log=lambda *a: None)
        calls.clear()
        res = run_sweep(_points(), counting, tmp_path, executor=ex, workers=1, log=lambda *a: None,
                        retry_failed=False, distance=lambda a, b: abs(a["x"] - b["x"]))
    assert calls == []
    assert res["p3"]["success"] is False and res["p3"]["status"] == "Infeasible_Problem_Detected"


def test_a_failed_point_never_seeds_a_neighbour(tmp_path):
    (tmp_path / "p3.json").write_text(json.dumps({"success": False, "status": "Infeasible", "key": "p3"}))
    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(_points(5), _square, tmp_path, executor=ex, workers=1, log=lambda *a: None,
                        retry_failed=False, distance=lambda a, b: abs(a["x"] - b["x"]))
    assert res["p4"]["seed"] != "p3" and res["p2"]["seed"] != "p3"


def test_a_point_of_another_formulation_is_solved_again_from_itself(tmp_path):
    """current(args, result) False: the stored point is solved again, seeded by its own old result;
    if that fails, the old result stays in the failure's file and seeds the next attempt."""
    def versioned(version, fail=()):
        def solve(args, seed):
            calls.append((args["x"], None if seed is None else (seed["key"], seed.get("version"))))
            if args["x"] in fail:
                return {"success": False, "status": "Maximum_Iterations_Exceeded"}
            return {"success": True, "status": "ok", "version": version}
        return solve

    current = lambda args, r: r.get("version") == 2  # noqa: E731
    dist = lambda a, b: abs(a["x"] - b["x"])  # noqa: E731
    calls = []
    with ThreadPoolExecutor(1) as ex:
        run_sweep(_points(3), versioned(1), tmp_path, executor=ex, workers=1, log=lambda *a: None, distance=dist)
        calls.clear()
        res = run_sweep(_points(3), versioned(2, fail=(1.0,)), tmp_path, executor=ex, workers=1,
                        log=lambda *a: None, distance=dist, current=current)
        assert sorted(calls) == [(0.0, ("p0", 1)), (1.0, ("p1", 1)), (2.0, ("p2", 1))]
        assert not res["p1"]["success"] and res["p1"]["stale_point"]["version"] == 1
        assert res["p0"]["version"] == res["p2"]["version"] == 2
        calls.clear()
        res = run_sweep(_points(3), versioned(2), tmp_path, executor=ex, workers=1, log=lambda *a: None,
                        distance=dist, current=current)
    assert calls == [(1.0, ("p1", 1))] and res["p1"]["version"] == 2


def test_given_seeds_replace_the_nearest_neighbour(tmp_path):
    """seeds={key: result}: those points start from the given result, not from the nearest solved
    point; a solved point is still skipped, and a failure keeps no stale_point."""
    calls = []
    with ThreadPoolExecutor(1) as ex:
        run_sweep(_points(3), _counting(calls), tmp_path, executor=ex, workers=1, log=lambda *a: None)
        far = {"success": True, "status": "ok", "key": "far", "x": 100.0}
        seen = []

        def solve(args, seed):
            seen.append((args["x"], seed["key"]))
            return {"success": True, "status": "ok"}

        res = run_sweep(_points(5), solve, tmp_path, executor=ex, workers=1, log=lambda *a: None,
                        distance=lambda a, b: abs(a["x"] - b["x"]), seeds={"p3": far, "p4": far, "p0": far})
    assert sorted(seen) == [(3.0, "far"), (4.0, "far")]  # p0 was solved; p3 (failed before) and p4 new
    assert "stale_point" not in res["p3"]


def test_exception_in_a_point_is_a_failure_not_a_crash(tmp_path):
    def boom(args, seed):
        if args["x"] == 1:
            raise RuntimeError("kaput")
        return {"success": True, "status": "ok"}

    with ThreadPoolExecutor(2) as ex:
        res = run_sweep(_points(3), boom, tmp_path, executor=ex, workers=2, log=lambda *a: None)
    assert not res["p1"]["success"] and "kaput" in res["p1"]["status"]
    assert res["p0"]["success"] and res["p2"]["success"]


def test_neighbours_seed_each_other(tmp_path):
    (tmp_path / "p2.json").write_text(json.dumps({"success": True, "status": "ok", "key": "p2"}))
    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(_points(5), _square, tmp_path, executor=ex, workers=1, log=lambda *a: None,
                        distance=lambda a, b: abs(a["x"] - b["x"]))
    assert res["p1"]["seed"] in ("p2", "p0") and res["p4"]["seed"] in ("p3", "p2")
    assert res["p1"]["seed"] == "p2"  # nearest first from the solved anchor


def test_warm_ups_run_beside_the_anchor_only(tmp_path):
    """Warm-up tasks fill the worker the anchor leaves idle, in order, and stop once the anchor
    is solved; one that fails is logged, the sweep goes on; a resumed sweep (no anchor) runs none."""
    import threading
    import time

    anchor_done, ran, lines = threading.Event(), [], []

    def solve(args, seed):
        if args["x"] == 0.0:
            time.sleep(0.3)
            anchor_done.set()
        return _square(args, seed)

    def task(name, fail=False):
        def run():
            ran.append((name, anchor_done.is_set()))
            if fail:
                raise RuntimeError("no compiler")
            return name
        return run

    tasks = [task("a"), task("b", fail=True), task("c")]
    slow = [lambda: time.sleep(0.5) or ran.append(("slow", anchor_done.is_set()))]
    dist = lambda a, b: abs(a["x"] - b["x"])  # noqa: E731
    with ThreadPoolExecutor(2) as ex:
        res = run_sweep(_points(3), solve, tmp_path, executor=ex, workers=2, log=lines.append, distance=dist,
                        warm_up=tasks + slow + [task("late")])
    assert [r["success"] for r in res.values()] == [True, True, True]
    assert ran[:3] == [("a", False), ("b", False), ("c", False)]
    assert ("late", True) not in ran and ("late", False) not in ran  # the anchor was solved by then
    assert any("failed: RuntimeError('no compiler')" in m for m in lines)
    ran.clear()
    with ThreadPoolExecutor(2) as ex:  # all stored: nothing to anchor, no warm-up
        run_sweep(_points(3), solve, tmp_path, executor=ex, workers=2, log=lines.append, distance=dist,
                  warm_up=[task("again")])
    assert ran == []


def test_empty_sweep_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="no points"):
        run_sweep([], _square, tmp_path)


@pytest.mark.parametrize("spec", ["", "  ", "240:60:10", "60:240:0", "a:b:c", "60,-5"])
def test_bad_sweep_specification(spec):
    with pytest.raises(ValueError, match="sweep|cadence"):
        parse_sweep(spec)


def test_sweep_specification():
    assert parse_sweep("60:240:10") == list(np.arange(60, 241, 10.0))
    assert parse_sweep("90,120") == [90.0, 120.0]


@pytest.mark.parametrize("cadence", [0.0, -60.0, float("nan")])
def test_sprint_cadence_must_be_positive(cadence):
    with pytest.raises(ValueError, match="cadence"):
        SprintSettings(cadence_rpm=cadence)


def test_on_off_phase_patterns():
    # muscle 0 on 0.1 -> 0.3, muscle 1 on 0.25 -> 0.05 (wraps)
    ev = sort_events([(0.1, 0, 1), (0.3, 0, -1), (0.25, 1, 1), (0.05 + 1.0, 1, -1)], 1.0)
    assert [e[0] for e in ev] == pytest.approx([0.05, 0.1, 0.25, 0.3])
    pats = pattern_of_phases(ev, 2)
    assert [list(p) for p in pats] == [[0, 0], [1, 0], [1, 1], [0, 1]]


def test_mesh_split():
    cnt = mesh_split([0.5, 0.01, 0.2, 0.29], 60)
    assert cnt.sum() == 60 and cnt.min() >= 1 and cnt[0] > cnt[2] > cnt[1]


def test_sprint_outputs_from_a_stored_point(tmp_path):
    """The study's tables and figures from the committed 120 rpm point (no solve)."""
    from pathlib import Path

    from problems.sprint_study import SprintStudySettings, write_outputs

    point = Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json"
    r = json.loads(point.read_text())
    settings = SprintStudySettings(cadences_rpm=(120.0,), models=("standard",))
    summary = write_outputs({"standard_120rpm": r}, settings, tmp_path, 0.0)
    assert summary["models"]["standard"]["max_power_W"] == r["on_off_power_W"]
    assert r["on_off_power_W"] <= r["free_power_W"]
    for f in ("power_cadence.csv", "power_cadence.png", "stim_120rpm.csv", "vasti_on_off_vs_cadence.png",
              "vasti_ce_velocity.png", "pedal_forces_120rpm.png", "summary.json"):
        assert (tmp_path / f).stat().st_size > 0, f
    assert summary["vasti_ce_velocity_of_max_power_lopt_s"] < 0


def test_stored_smooth_points_are_solved_again_with_hard_switches(tmp_path, monkeypatch):
    """A stored smooth point is re-solved seeded by itself; the phases result replaces it and keeps
    the smooth numbers and the earlier steps.  A conversion that fails, or that comes back smooth,
    leaves the point as it was; phase points are not touched."""
    from problems import sprint_study
    from problems.sweep import load_point, write_point

    def smooth_point(power):
        return {"success": True, "status": "Solve_Succeeded", "on_off_power_W": power,
                "on_off_seed": {"formulation": "smooth"}, "continuation": [{"hatze_m": "11.25 1/s"}]}

    write_point(tmp_path, "a", smooth_point(1488.9))
    write_point(tmp_path, "b", smooth_point(1500.0))
    write_point(tmp_path, "c", {"success": True, "on_off_power_W": 1297.5, "on_off_seed": {}})
    seeds = []

    def solve(args, seed=None, study=None):
        seeds.append(seed["key"])
        if args["ok"]:
            return {"success": True, "status": "Solve_Succeeded", "on_off_power_W": 1490.3, "on_off_seed": {},
                    "continuation": [{"cadence_rpm": 120.0}], "progress": ""}
        return {"success": False, "status": "Maximum_Iterations_Exceeded"}

    monkeypatch.setattr(sprint_study, "solve_point", solve)
    points = [("a", {"ok": True}), ("b", {"ok": False}), ("c", {"ok": True})]
    sprint_study.harden_smooth_points(points, tmp_path, sprint_study.SprintStudySettings(), log=lambda *a: None)
    assert seeds == ["a", "b"]
    a = load_point(tmp_path, "a")
    assert a["on_off_power_W"] == 1490.3 and a["smooth_switches"]["on_off_power_W"] == 1488.9
    assert a["continuation"] == [{"hatze_m": "11.25 1/s"}, {"cadence_rpm": 120.0}]
    assert load_point(tmp_path, "b") == smooth_point(1500.0)
    assert load_point(tmp_path, "c")["on_off_power_W"] == 1297.5


def test_no_activation_points_can_always_start_from_the_standard_model():
    """With no_activation_from="standard" a point of the model without activation dynamics takes
    the standard point at its own cadence over its own model's neighbour; "neighbour" the reverse."""
    from problems.sprint_study import SprintStudySettings, distance

    a = {"model": "no_activation_dynamics", "cadence_rpm": 130.0}
    same_cadence_standard = {"model": "standard", "cadence_rpm": 130.0}
    neighbour = {"model": "no_activation_dynamics", "cadence_rpm": 120.0}
    assert distance(a, same_cadence_standard, "standard") < distance(a, neighbour, "standard")
    assert distance(a, neighbour, "neighbour") < distance(a, same_cadence_standard, "neighbour")
    with pytest.raises(ValueError, match="no_activation_from"):
        SprintStudySettings(no_activation_from="own")


def test_a_point_whose_resimulation_misses_the_tolerance_is_not_the_optimum(tmp_path):
    """The committed 120 rpm point, and a copy at 130 rpm with a higher power that its
    re-simulation misses by 1 % (and that replaced another local optimum): 130 rpm is listed as
    failing the re-simulation check, drawn but not the optimum, which stays at 120 rpm."""
    from pathlib import Path

    from problems.sprint_study import SprintStudySettings, write_outputs

    point = Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json"
    r = json.loads(point.read_text())
    off = dict(r, cadence_rpm=130.0, on_off_power_W=1.1 * r["on_off_power_W"],
               resimulated_on_off_power_W=0.99 * 1.1 * r["on_off_power_W"],
               other_branch={"on_off_power_W": 0.9 * r["on_off_power_W"]})
    settings = SprintStudySettings(cadences_rpm=(120.0, 130.0), models=("standard",))
    summary = write_outputs({"standard_120rpm": r, "standard_130rpm": off}, settings, tmp_path, 0.0)
    assert summary["models"]["standard"]["optimal_cadence_rpm"] == 120.0
    assert summary["models"]["standard"]["cadences_solved"] == 2
    assert summary["models"]["standard"]["cadences_trusted"] == 1
    assert summary["points_failing_resimulation"] == {"standard_130rpm": pytest.approx(-0.01)}
    import pandas as pd
    table = pd.read_csv(tmp_path / "power_cadence.csv")
    assert list(table.resimulation_ok) == [True, False]
    assert (tmp_path / "power_cadence.png").stat().st_size > 0


def test_a_point_whose_one_cycle_misses_counts_by_its_periodic_orbit_only_where_that_was_found(tmp_path):
    """A point one cycle misses by 1 % is trusted where the exact model's periodic orbit under its
    STIM was found within the tolerance (the table says by which), and not where the orbit's
    Newton iterations did not converge; one whose one cycle passes in power but does not return
    to its start is judged by its orbit (here 0.8 % off: not trusted)."""
    from pathlib import Path

    import pandas as pd

    from problems import sprint_study
    from problems.sprint_study import SprintStudySettings, write_outputs

    point = Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json"
    r = json.loads(point.read_text())
    p = 1.1 * r["on_off_power_W"]
    orbit = {"power_W": 0.999 * p, "converged": True}
    found = dict(r, cadence_rpm=130.0, on_off_power_W=p, resimulated_on_off_power_W=1.01 * p, periodic_orbit=orbit)
    lost = dict(found, cadence_rpm=140.0, periodic_orbit=dict(orbit, converged=False))
    # one cycle within the power's tolerance but not back at its start: its orbit decides
    elsewhere = dict(found, cadence_rpm=110.0, resimulated_on_off_power_W=1.001 * p, resimulated_cycle_gap=0.05,
                     periodic_orbit=dict(orbit, power_W=1.008 * p))
    settings = SprintStudySettings(cadences_rpm=(110.0, 120.0, 130.0, 140.0), models=("standard",))
    assert not sprint_study.one_cycle_within(elsewhere, settings)
    assert sprint_study.one_cycle_within(dict(elsewhere, resimulated_cycle_gap=0.005), settings)
    summary = write_outputs({"standard_110rpm": elsewhere, "standard_120rpm": r, "standard_130rpm": found,
                             "standard_140rpm": lost}, settings, tmp_path, 0.0)
    table = pd.read_csv(tmp_path / "power_cadence.csv")
    assert list(table.resimulation_ok) == [False, True, True, False]
    assert list(table.resimulation_method) == ["periodic orbit", "one cycle", "periodic orbit",
                                               "one cycle; its periodic orbit not found"]
    assert table.resimulation_error[2] == pytest.approx(-0.001) and table.resimulation_error[0] == pytest.approx(0.008)
    s = summary["models"]["standard"]
    assert s["optimal_cadence_rpm"] == 130.0 and s["cadences_trusted"] == 2
    assert s["best_resimulated_cadence_rpm"] == 140.0 and s["best_resimulated_power_W"] == pytest.approx(1.01 * p)
    assert summary["points_failing_resimulation"] == {"standard_110rpm": pytest.approx(0.008),
                                                      "standard_140rpm": pytest.approx(0.01)}


def test_a_branch_walk_replaces_points_only_where_it_gives_more_power(tmp_path, monkeypatch):
    """From 130 rpm: 120 (stored, weaker) is replaced and keeps its old power as the other branch,
    110 (not stored) is added, seeded by the new 120; upwards 140 gives more than stored in the NLP
    but less re-simulated, so the side ends there and 150 is not tried.  A second run resumes
    from the points the first one wrote."""
    from problems import sprint_study
    from problems.sweep import load_point, write_point

    def point(c, power):
        return {"success": True, "status": "Solve_Succeeded", "model": "standard", "cadence_rpm": c,
                "on_off_power_W": power, "on_off_seed": {}}

    (tmp_path / "points").mkdir()
    write_point(tmp_path / "points", "standard_120rpm", point(120.0, 100.0))
    write_point(tmp_path / "points", "standard_130rpm", point(130.0, 200.0))
    write_point(tmp_path / "points", "standard_140rpm", point(140.0, 150.0))
    walked = []

    def solve(args, seed=None, study=None):
        walked.append((args["cadence_rpm"], seed["cadence_rpm"]))
        # at 140 rpm more power in the NLP but less re-simulated: the exact model decides
        return dict(point(args["cadence_rpm"], {110.0: 90.0, 120.0: 150.0, 140.0: 160.0}[args["cadence_rpm"]]),
                    resimulated_on_off_power_W={110.0: 90.0, 120.0: 150.0, 140.0: 140.0}[args["cadence_rpm"]])

    monkeypatch.setattr(sprint_study, "solve_point", solve)
    settings = sprint_study.SprintStudySettings(cadences_rpm=(110.0, 120.0, 130.0, 140.0, 150.0), models=("standard",))
    replaced = sprint_study.follow_branch(settings, "standard_130rpm", tmp_path, log=lambda *a: None)
    assert replaced == ["standard_120rpm", "standard_110rpm"]
    assert walked == [(120.0, 130.0), (110.0, 120.0), (140.0, 130.0)]
    new = load_point(tmp_path / "points", "standard_120rpm")
    assert new["on_off_power_W"] == 150.0 and new["other_branch"]["on_off_power_W"] == 100.0
    assert load_point(tmp_path / "points", "standard_140rpm")["on_off_power_W"] == 150.0
    walked.clear()
    sprint_study.follow_branch(settings, "standard_130rpm", tmp_path, log=lambda *a: None)
    assert walked == [(140.0, 130.0)]
    with pytest.raises(ValueError, match="standard_160rpm"):
        sprint_study.follow_branch(settings, "standard_160rpm", tmp_path)
    # more power, but its re-simulation stopped (the exact model leaves its cycle): not a replacement
    monkeypatch.setattr(sprint_study, "solve_point", lambda args, seed=None, study=None: dict(
        point(args["cadence_rpm"], 500.0), resimulated_on_off_power_W=None, resimulation_failed="stopped at t = 0.3 s"))
    assert sprint_study.follow_branch(settings, "standard_130rpm", tmp_path, log=lambda *a: None) == []
    assert load_point(tmp_path / "points", "standard_140rpm")["on_off_power_W"] == 150.0
    # the start replaced by another solution (a reroute): the old start's branch is not resumed
    write_point(tmp_path / "points", "standard_130rpm", point(130.0, 210.0))
    monkeypatch.setattr(sprint_study, "solve_point", solve)
    walked.clear()
    sprint_study.follow_branch(settings, "standard_130rpm", tmp_path, log=lambda *a: None)
    assert walked[0] == (120.0, 130.0)



def test_a_rerouted_point_replaces_the_stored_one_only_with_more_power_and_starts_a_branch(tmp_path, monkeypatch):
    """reroute_point: the point is solved again from itself by the free-STIM route; with more
    re-simulated power it replaces the stored one (kept in short as the other branch), loses the
    branch it was on and is followed through the other cadences; with less it is left as it was;
    an unknown or smooth point is refused by name."""
    from problems import sprint_study
    from problems.sweep import load_point, write_point

    def point(c, power, **extra):
        return {"success": True, "status": "Solve_Succeeded", "model": "standard", "cadence_rpm": c,
                "on_off_power_W": power, "on_off_seed": {}, "key": f"standard_{c:g}rpm", **extra}

    (tmp_path / "points").mkdir()
    write_point(tmp_path / "points", "standard_80rpm", point(80.0, 100.0, branch_of="standard_120rpm"))
    solved, followed = [], []

    def solve(args, seed=None, study=None, reroute=False):
        solved.append((args["cadence_rpm"], seed["key"], reroute))
        return point(args["cadence_rpm"], power, branch_of=seed.get("branch_of"), resimulated_on_off_power_W=power)

    monkeypatch.setattr(sprint_study, "solve_point", solve)
    monkeypatch.setattr(sprint_study, "follow_branch", lambda settings, key, out, log: followed.append(key) or [])
    settings = sprint_study.SprintStudySettings(cadences_rpm=(70.0, 80.0, 90.0), models=("standard",))
    power = 99.0
    assert sprint_study.reroute_point(settings, "standard_80rpm", tmp_path, log=lambda *a: None) == []
    assert load_point(tmp_path / "points", "standard_80rpm")["on_off_power_W"] == 100.0 and followed == []
    power = 110.0
    assert sprint_study.reroute_point(settings, "standard_80rpm", tmp_path, log=lambda *a: None) == ["standard_80rpm"]
    assert solved == [(80.0, "standard_80rpm", True)] * 2 and followed == ["standard_80rpm"]
    new = load_point(tmp_path / "points", "standard_80rpm")
    assert new["on_off_power_W"] == 110.0 and new["other_branch"]["on_off_power_W"] == 100.0
    assert "branch_of" not in new
    with pytest.raises(ValueError, match="standard_90rpm"):
        sprint_study.reroute_point(settings, "standard_90rpm", tmp_path)
    write_point(tmp_path / "points", "standard_70rpm", point(70.0, 90.0, on_off_seed={"formulation": "smooth"}))
    with pytest.raises(ValueError, match="smooth switches"):
        sprint_study.reroute_point(settings, "standard_70rpm", tmp_path)
    write_point(tmp_path / "points", "standard_90rpm", {k: v for k, v in point(90.0, 90.0).items() if k != "on_off_seed"})
    with pytest.raises(ValueError, match="on_off_seed"):
        sprint_study.reroute_point(settings, "standard_90rpm", tmp_path)


def test_a_reroute_solves_a_point_again_only_from_itself():
    from problems.sprint_study import point_args, solve_point, SprintStudySettings

    study = SprintStudySettings()
    with pytest.raises(ValueError, match="standard_90rpm"):
        solve_point(point_args(study, "standard", 80.0), seed={"key": "standard_90rpm", "success": True},
                    study=study, reroute=True)

def test_the_study_solves_a_point_of_another_formulation_again_from_itself(tmp_path, monkeypatch):
    """A stored standard point without a recorded formulation was solved on the bare hyperbolas
    (before 2026-12-16): today's standard model has the force-velocity tails, so run_study solves
    it again, seeded by itself; a point with today's formulation is kept."""
    from pathlib import Path

    from problems import sprint_study
    from problems.sweep import write_point

    r = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json").read_text())
    settings = sprint_study.SprintStudySettings(cadences_rpm=(120.0, 130.0), models=("standard",), workers=1)
    args = sprint_study.point_args(settings, "standard", 130.0)
    assert sprint_study.formulation(args) == {"intervals": 60, "force_velocity_tails": True, "balanced_mesh": True,
                                              "free_bound": sprint_study.FREE_BOUND}
    legacy = {k: v for k, v in r.items() if k != "formulation"}
    assert sprint_study.stored_formulation(legacy)["force_velocity_tails"] is False
    assert not sprint_study.is_current(args, dict(legacy, cadence_rpm=130.0))
    assert not sprint_study.is_current(dict(args, intervals=120), dict(r, formulation=sprint_study.formulation(args)))
    # a point solved before the meshes were rebalanced is of another formulation, and current for
    # a study that does not rebalance
    unbalanced = dict(r, formulation={"intervals": 60, "force_velocity_tails": True, "free_bound": sprint_study.FREE_BOUND})
    assert not sprint_study.is_current(args, unbalanced)
    assert sprint_study.is_current(dict(args, balanced_mesh=False), unbalanced)
    # a point whose bound was not held to its on/off power (before 2026-12-17) is solved again
    unbounded = dict(r, formulation={"intervals": 60, "force_velocity_tails": True, "balanced_mesh": True})
    assert not sprint_study.is_current(args, unbounded)
    # a failed mesh rebalance is tried again once the rebalance's guess has changed (2026-12-17)
    current = dict(r, formulation=sprint_study.formulation(args))
    failed = dict(current, mesh_rebalance={"status": "Maximum_Iterations_Exceeded", "before": {}})
    assert sprint_study.is_current(args, current)
    assert not sprint_study.is_current(args, failed)
    assert sprint_study.is_current(args, dict(failed, mesh_rebalance={**failed["mesh_rebalance"],
                                                                      "guess": sprint_study.REBALANCE_GUESS}))
    (tmp_path / "points").mkdir()
    write_point(tmp_path / "points", "standard_120rpm", dict(r, formulation=sprint_study.formulation(args)))
    write_point(tmp_path / "points", "standard_130rpm", dict(legacy, cadence_rpm=130.0, key="standard_130rpm"))
    seeds = []

    def solve(args, seed=None, study=None, checks_apart=False):
        seeds.append((args["cadence_rpm"], seed["key"]))
        return dict(r, cadence_rpm=args["cadence_rpm"], formulation=sprint_study.formulation(args))

    monkeypatch.setattr(sprint_study, "solve_point", solve)
    sprint_study.run_study(settings, tmp_path, executor=ThreadPoolExecutor(1), log=lambda *a: None)
    assert seeds == [(130.0, "standard_130rpm")]


def test_an_optimum_next_to_an_untrusted_point_is_at_the_edge(tmp_path):
    """Trusted 110, 130, 140 rpm around an untrusted 120 rpm: the best trusted point, 130 rpm, has
    an untrusted neighbour, so it is flagged as at the edge; with 120 trusted it is inside."""
    from pathlib import Path

    from problems.sprint_study import SprintStudySettings, write_outputs

    r = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json").read_text())

    def at(c, power, error=0.0):
        return dict(r, cadence_rpm=c, on_off_power_W=power, resimulated_on_off_power_W=power * (1 + error))

    settings = SprintStudySettings(cadences_rpm=(110.0, 120.0, 130.0, 140.0), models=("standard",))
    for error, edge in ((0.01, True), (0.0, False)):
        points = {"standard_110rpm": at(110.0, 1000.0), "standard_120rpm": at(120.0, 1100.0, error),
                  "standard_130rpm": at(130.0, 1200.0), "standard_140rpm": at(140.0, 1150.0)}
        opt = write_outputs(points, settings, tmp_path, 0.0)["models"]["standard"]
        assert opt["optimal_cadence_rpm"] == 130.0 and opt["optimum_at_sweep_edge"] is edge


def test_stored_points_outside_the_sweep_seed_it(tmp_path):
    """neighbours={key: (args, result)}: a stored point outside the sweep seeds its nearest point
    (no anchor solved cold); a failed neighbour seeds nothing."""
    seen = []

    def solve(args, seed):
        seen.append((args["x"], None if seed is None else seed["key"]))
        return {"success": True, "status": "ok"}

    outside = {"q10": ({"x": 10.0}, {"success": True, "status": "ok", "key": "q10"}),
               "q3": ({"x": 3.0}, {"success": False, "status": "Infeasible", "key": "q3"})}
    with ThreadPoolExecutor(1) as ex:
        run_sweep([("p9", {"x": 9.0}), ("p8", {"x": 8.0}), ("p2", {"x": 2.0})], solve, tmp_path, executor=ex,
                  workers=1, log=lambda *a: None, distance=lambda a, b: abs(a["x"] - b["x"]), neighbours=outside)
    assert seen == [(9.0, "q10"), (8.0, "p9"), (2.0, "p8")]


def test_a_one_cadence_run_keeps_the_stored_sweep_in_the_tables(tmp_path, monkeypatch):
    """run_study on one new cadence: it is seeded by its nearest stored point, and power_cadence.csv
    lists it with every stored point of the same formulation (one of another mesh is left out)."""
    from pathlib import Path

    import pandas as pd

    from problems import sprint_study
    from problems.sweep import write_point

    r = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json").read_text())
    settings = sprint_study.SprintStudySettings(cadences_rpm=(125.0,), models=("standard",), workers=1)
    f60 = sprint_study.formulation(sprint_study.point_args(settings, "standard", 120.0))
    (tmp_path / "points").mkdir()
    for c, form in ((110.0, f60), (120.0, f60), (140.0, dict(f60, intervals=120))):
        write_point(tmp_path / "points", f"standard_{c:g}rpm", dict(r, cadence_rpm=c, formulation=form,
                                                                 key=f"standard_{c:g}rpm"))
    seeds = []

    def solve(args, seed=None, study=None, checks_apart=False):
        seeds.append((args["cadence_rpm"], seed["key"]))
        return dict(r, cadence_rpm=args["cadence_rpm"], formulation=sprint_study.formulation(args), on_off_power_W=1.0)

    monkeypatch.setattr(sprint_study, "solve_point", solve)
    summary = sprint_study.run_study(settings, tmp_path, executor=ThreadPoolExecutor(1), log=lambda *a: None)
    assert seeds == [(125.0, "standard_120rpm")]
    table = pd.read_csv(tmp_path / "power_cadence.csv")
    assert table.cadence_rpm.tolist() == [110.0, 120.0, 125.0]
    assert summary["models"]["standard"]["cadences_solved"] == 3


def test_the_best_resimulated_power_counts_untrusted_points(tmp_path):
    """best_resimulated_*: the highest re-simulated power over every solved point (a lower bound of
    the exact model's optimum there), untrusted ones included; at the grid's end it is at the edge."""
    from pathlib import Path

    from problems.sprint_study import SprintStudySettings, write_outputs

    r = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points" / "standard_120rpm.json").read_text())

    def at(c, power, resim):
        return dict(r, cadence_rpm=c, on_off_power_W=power, resimulated_on_off_power_W=resim)

    settings = SprintStudySettings(cadences_rpm=(110.0, 120.0, 130.0), models=("standard",))
    points = {"standard_110rpm": at(110.0, 1000.0, 1000.0), "standard_120rpm": at(120.0, 1100.0, 1099.0),
              "standard_130rpm": at(130.0, 1300.0, 1200.0)}  # 130: 7.7 % off, untrusted
    opt = write_outputs(points, settings, tmp_path, 0.0)["models"]["standard"]
    assert opt["optimal_cadence_rpm"] == 120.0 and opt["optimum_at_sweep_edge"] is True
    assert opt["best_resimulated_cadence_rpm"] == 130.0 and opt["best_resimulated_power_W"] == 1200.0
    assert opt["best_resimulated_at_sweep_edge"] is True
    points["standard_130rpm"] = at(130.0, 1050.0, 1050.0)
    opt = write_outputs(points, settings, tmp_path, 0.0)["models"]["standard"]
    assert opt["best_resimulated_cadence_rpm"] == 120.0 and opt["best_resimulated_at_sweep_edge"] is False


def test_a_cold_start_away_from_its_cadences_is_flagged(monkeypatch):
    """solve_point without a seed at a cadence the cold chain is not made for says so in the point
    (and still solves: here a stub that fails at once)."""
    from problems import sprint_study

    class Failed:
        success, status, mean_power_legs, solve_time = False, "Infeasible_Problem_Detected", None, 0.0

    class Stub:
        def __init__(self, settings, model=None):
            self.settings = settings

        def solve_cold(self):
            return Failed(), Failed()

    monkeypatch.setattr(sprint_study, "IsokineticSprint", Stub)
    settings = sprint_study.SprintStudySettings(cadences_rpm=(200.0,), models=("standard",), workers=1)
    far = sprint_study.solve_point(sprint_study.point_args(settings, "standard", 200.0), study=settings)
    near = sprint_study.solve_point(sprint_study.point_args(settings, "standard", 120.0), study=settings)
    assert not far["success"] and "free STIM: Infeasible_Problem_Detected" in far["status"]
    assert "200 rpm" in far["cold_start_warning"] and "cold_start_warning" not in near


def test_a_point_waits_for_a_much_closer_seed_that_is_still_running(tmp_path):
    """Two groups (as the two sprint models), the second seeded across groups only at its first
    point: while B2 runs from A2 (slow, like the Hatze-rate homotopy), B1 and B3 wait for it
    instead of each starting from A1 and A3."""
    import time

    pts = [(f"{g}{x}", {"g": g, "x": float(x)}) for g in "AB" for x in sorted(range(5), key=lambda x: abs(x - 2))]
    seeds = {}

    def solve(args, seed):
        time.sleep(0.3 if args["g"] == "B" and seed and seed["key"][0] == "A" else 0.05)
        seeds[f"{args['g']}{args['x']:g}"] = None if seed is None else seed["key"]
        return {"success": True, "status": "ok"}

    def dist(a, b):
        return abs(a["x"] - b["x"]) + (0 if a["g"] == b["g"] else 1e4)

    with ThreadPoolExecutor(2) as ex:
        run_sweep(pts, solve, tmp_path, executor=ex, workers=2, distance=dist, log=lambda *a: None)
    assert [k for k, s in seeds.items() if k[0] == "B" and s[0] == "A"] == ["B2"]
    assert seeds["B1"] == seeds["B3"] == "B2"


def test_a_point_starts_only_after_the_points_it_waits_for(tmp_path):
    """``after``: B4 (the sprint's active-state anchor) starts only once A4 is done, and is then
    seeded by it; without ``after`` it would start from an earlier point as soon as a worker is
    free.  A failed A4 releases it too (and it is then seeded by what is nearest)."""
    import time

    pts = [(f"{g}{x}", {"g": g, "x": float(x)}) for g in "AB" for x in range(5)]
    for fail in (False, True):
        seeds, folder = {}, tmp_path / str(fail)

        def solve(args, seed):
            key = f"{args['g']}{args['x']:g}"
            time.sleep(0.05)
            seeds[key] = None if seed is None else seed["key"]
            return {"success": not (fail and key == "A4"), "status": "ok"}

        def dist(a, b):
            own = 0.0 if a["g"] == b["g"] else 1e4
            return 0.0 if (a["g"], b["g"], a["x"], b["x"]) == ("B", "A", 4.0, 4.0) else abs(a["x"] - b["x"]) + own

        with ThreadPoolExecutor(2) as ex:
            res = run_sweep(pts, solve, folder, executor=ex, workers=2, distance=dist, log=lambda *a: None,
                            first=["B4"], after={"B4": ["A4"]})
        assert list(seeds).index("B4") > list(seeds).index("A4")
        assert (seeds["B4"] == "A4") is not fail and res["B4"]["success"]


def test_the_longer_chain_goes_first(tmp_path):
    """After the anchor, the neighbour that more pending points would be seeded by starts first:
    from x = 3 on 0..9, the walk up (6 points) before the walk down (3 points); on one worker the
    order of starts is then 3, 4, 5, before 2."""
    pts = [(f"p{x}", {"x": float(x)}) for x in sorted(range(10), key=lambda x: (abs(x - 3), x))]
    started = []

    def solve(args, seed):
        started.append(int(args["x"]))
        return {"success": True, "status": "ok"}

    with ThreadPoolExecutor(1) as ex:
        run_sweep(pts, solve, tmp_path, executor=ex, workers=1, distance=lambda a, b: abs(a["x"] - b["x"]),
                  log=lambda *a: None)
    assert started[:3] == [3, 4, 5] and sorted(started) == list(range(10))
    assert started.index(2) > started.index(5)


def test_the_first_point_of_the_second_group_starts_before_the_first_groups_walk(tmp_path):
    """``first``: B2 (seeded across groups, the long one) starts as soon as A2 is solved, beside
    A1/A3, not after all of group A; the sprint study names each model's point nearest 120 rpm."""
    from problems.sprint_study import SprintStudySettings, first_points, point_args, point_key

    pts = [(f"{g}{x}", {"g": g, "x": float(x)}) for g in "AB" for x in sorted(range(5), key=lambda x: abs(x - 2))]
    started = []

    def solve(args, seed):
        started.append(f"{args['g']}{args['x']:g}")
        return {"success": True, "status": "ok"}

    def dist(a, b):
        return abs(a["x"] - b["x"]) + (0 if a["g"] == b["g"] else 1e4)

    with ThreadPoolExecutor(1) as ex:
        run_sweep(pts, solve, tmp_path, executor=ex, workers=1, distance=dist, log=lambda *a: None, first=["B2"])
    assert started[:2] == ["A2", "B2"]
    settings = SprintStudySettings(cadences_rpm=(60.0, 110.0, 140.0))
    points = [(point_key(m, c), point_args(settings, m, c)) for m in settings.models for c in settings.cadences_rpm]
    assert sorted(first_points(points)) == ["no_activation_dynamics_110rpm", "standard_110rpm"]


def test_a_point_in_two_stages_seeds_its_neighbours_before_its_checks(tmp_path):
    """With ``finish``: a point whose first stage says finished=False is written and seeds the next
    point at once, its second stage runs as a task of its own and replaces it; a failing second
    stage fails that point only; a re-run finishes a stored unfinished point without solving it."""
    events = []

    def solve(args, seed):
        events.append(("solve", args["x"], None if seed is None else seed["key"]))
        return {"success": True, "status": "ok", "finished": False, "y": args["x"]}

    def finish(args, result):
        events.append(("finish", args["x"]))
        if args["x"] == 2.0:
            raise RuntimeError("re-simulation diverged")
        return dict(result, checked=True)

    dist = lambda a, b: abs(a["x"] - b["x"])  # noqa: E731
    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(_points(4), solve, tmp_path, executor=ex, workers=1, distance=dist, log=lambda *a: None,
                        finish=finish)
    # one worker: every point is solved (each seeded by its solved neighbour) before any check
    assert events[:4] == [("solve", 0.0, None), ("solve", 1.0, "p0"), ("solve", 2.0, "p1"), ("solve", 3.0, "p2")]
    assert sorted(e[1] for e in events[4:]) == [0.0, 1.0, 2.0, 3.0] and all(e[0] == "finish" for e in events[4:])
    assert all(res[k]["checked"] and "finished" not in res[k] for k in ("p0", "p1", "p3"))
    assert not res["p2"]["success"] and "re-simulation diverged" in res["p2"]["status"] and res["p2"]["y"] == 2.0
    assert json.loads((tmp_path / "p1.json").read_text())["checked"] is True
    # interrupted after the first stage: the re-run finishes it and solves only the failed point
    (tmp_path / "p3.json").write_text(json.dumps({"success": True, "status": "ok", "finished": False, "y": 3.0}))
    events.clear()
    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(_points(4), solve, tmp_path, executor=ex, workers=1, distance=dist, log=lambda *a: None,
                        finish=finish)
    assert sorted(events, key=str) == sorted([("solve", 2.0, "p1"), ("finish", 2.0), ("finish", 3.0)], key=str)
    assert res["p3"]["checked"]


def test_a_point_on_another_branch_is_followed_back_where_it_gives_more(tmp_path):
    """follow_up/accept: p3 jumps to branch B (its walk from p2 on branch A fails), p4 follows it;
    then p2, p1 are solved again from B and replaced (more power), p0's anchor value is better on A
    and kept.  Every stored point ends finished, with its second stage of the kept solution."""
    def power(x, branch):
        return {"A": 10.0 - x, "B": 20.0 - 3.0 * x}[branch] if not (branch == "B" and x == 0.0) else 0.0

    def solve(args, seed):
        x = args["x"]
        branch = "A" if seed is None else seed["branch"]
        jump = x == 3.0 and branch == "A"
        branch = "B" if jump else branch
        return {"success": True, "status": "ok", "finished": False, "branch": branch, "jump": jump,
                "power": power(x, branch), "x": x}

    finished = []

    def finish(args, result):
        finished.append((args["x"], result["branch"]))
        return dict(result, checked=True)

    def follow_up(key, r, results):
        if not (r.get("jump") or r.get("followed")):
            return []
        below = f"p{int(r['x']) - 1}"
        return [(below, r)] if below in results and results[below]["branch"] != r["branch"] else []

    def accept(new, old, seed):
        return dict(new, followed=True) if new["power"] > old["power"] else None

    dist = lambda a, b: abs(a["x"] - b["x"])  # noqa: E731
    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(_points(5), solve, tmp_path, executor=ex, workers=1, distance=dist, log=lambda *a: None,
                        finish=finish, follow_up=follow_up, accept=accept)
    assert [res[f"p{i}"]["branch"] for i in range(5)] == ["A", "B", "B", "B", "B"]
    assert [res[f"p{i}"]["power"] for i in range(5)] == [10.0, 17.0, 14.0, 11.0, 8.0]
    assert all(res[f"p{i}"]["checked"] and "finished" not in res[f"p{i}"] for i in range(5))
    assert sorted(finished) == [(0.0, "A"), (1.0, "B"), (2.0, "B"), (3.0, "B"), (4.0, "B")]
    assert json.loads((tmp_path / "p1.json").read_text())["branch"] == "B"
    with pytest.raises(ValueError, match="accept"):
        run_sweep(_points(2), solve, tmp_path, follow_up=follow_up)


def test_no_revisit_from_the_seed_a_point_was_solved_from(tmp_path):
    """A follow-up asking to solve a point again from the seed it was just solved from (the same
    seed, not replaced since) is skipped: the solve would repeat itself.  From another seed it runs."""
    calls = []

    def solve(args, seed):
        calls.append((args["x"], seed and seed["key"]))
        ok = not (args["x"] == 2.0 and seed and seed["key"] == "p1")
        return {"success": ok, "status": "ok" if ok else "failed", "x": args["x"]}

    def follow_up(key, r, results):
        p2 = results.get("p2")
        if p2 is None or p2.get("success"):
            return []
        return [("p2", results[j]) for j in ("p1", "p3") if j in results and results[j].get("success")]

    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(_points(4), solve, tmp_path, executor=ex, workers=1, log=lambda *a: None,
                        distance=lambda a, b: abs(a["x"] - b["x"]), follow_up=follow_up,
                        accept=lambda new, old, seed: new if new.get("success") else None)
    assert calls == [(0.0, None), (1.0, "p0"), (2.0, "p1"), (3.0, "p1"), (2.0, "p3")]
    assert res["p2"]["success"]


def test_a_revisit_that_may_only_replace_a_solved_point_gives_up_sooner(monkeypatch):
    """A walk from another branch to a point already solved halves its steps down to
    SprintStudySettings.revisit_min_step_rpm only; one to a failed point, or an ordinary walk, down
    to the walk's default (cadence_step_rpm / 8)."""
    from pathlib import Path

    from problems import sprint_study
    from problems.sprint_study import SprintStudySettings, _on_off_from_seed, _point_settings, point_args

    seen = []
    monkeypatch.setattr(sprint_study, "continue_on_off", lambda *a, **kw: seen.append(kw.get("min_step_rpm")))
    stored = json.loads((Path(__file__).parent.parent / "results" / "van_soest" / "points"
                         / "standard_150rpm.json").read_text())
    study = SprintStudySettings()
    args = point_args(study, "standard", 160.0)
    for seed in (dict(stored, follows_branch=True, solved_already=True), dict(stored, follows_branch=True),
                 dict(stored, follows_branch=True, solved_already=False), stored):
        _on_off_from_seed(args, _point_settings(args, study), seed, study)
    assert seen == [study.revisit_min_step_rpm, None, None, None] and study.revisit_min_step_rpm == 1.25
    with pytest.raises(ValueError, match="revisit_min_step_rpm"):
        SprintStudySettings(revisit_min_step_rpm=0.0)


def test_the_sprint_follows_a_point_of_the_free_stim_route_back():
    """follow_new_branch on a sweep 180-240 rpm: 220 came by the free-STIM route after its walk from
    210 failed; 230 continued from 220 (on its branch), 240 failed.  From 220: 210 (another branch) and 240 (failed)
    are solved again from it, not 230 (on its branch already).  From 210 once replaced: 200, away from
    220, not 220.  A point solved beside the branch, 200 seen from 210's new branch, asks for itself."""
    from problems.sprint_study import FREE_ROUTE, accept_branch, follow_new_branch

    def pt(c, route="continued", seeded_by=None, power=900.0, success=True, **kw):
        return {"key": f"standard_{c}rpm", "model": "standard", "cadence_rpm": float(c), "route": route,
                "seeded_by": seeded_by, "success": success, "on_off_power_W": power, **kw}

    grid = (180.0, 190.0, 200.0, 210.0, 220.0, 230.0, 240.0)
    results = {p["key"]: p for p in (
        pt(180, seeded_by="standard_170rpm"), pt(190, seeded_by="standard_180rpm"),
        pt(200, seeded_by="standard_190rpm"), pt(210, seeded_by="standard_200rpm", power=868.0),
        pt(220, route=FREE_ROUTE, seeded_by="standard_210rpm", power=1099.7),
        pt(230, seeded_by="standard_220rpm", power=1066.0, on_branch="standard_220rpm"), pt(240, success=False, seeded_by="standard_210rpm"))}
    asked = follow_new_branch("standard_220rpm", results["standard_220rpm"], results, grid)
    assert sorted(k for k, _ in asked) == ["standard_210rpm"]  # 240 is not a grid neighbour of 220
    assert all(seed["branch_of"] == "standard_220rpm" for _, seed in asked)
    assert all(seed["solved_already"] for _, seed in asked)  # 210 is solved: the revisit may only replace it
    assert follow_new_branch("standard_230rpm", results["standard_230rpm"], results, grid) == \
        [("standard_240rpm", dict(results["standard_230rpm"], branch_of="standard_220rpm", follows_branch=True,
                                  solved_already=False))]
    # 210 solved again from 220: more power, replaces it, and its follow-up goes on to 200 only
    new = accept_branch(dict(results["standard_210rpm"], on_off_power_W=1129.0, seeded_by="standard_220rpm"),
                        results["standard_210rpm"], asked[0][1])
    assert new["branch_of"] == "standard_220rpm" and new["other_branch"]["on_off_power_W"] == 868.0
    results["standard_210rpm"] = new
    assert [k for k, _ in follow_new_branch("standard_210rpm", new, results, grid)] == ["standard_200rpm"]
    # 200 (solved on the old branch) asks to be solved again from its neighbour on the new one
    assert [(k, s["key"]) for k, s in follow_new_branch("standard_200rpm", results["standard_200rpm"], results,
                                                          grid)] == [("standard_200rpm", "standard_210rpm")]
    # less power, or a failed solve, keeps the stored point
    assert accept_branch(dict(results["standard_200rpm"], on_off_power_W=899.0), results["standard_200rpm"],
                         asked[0][1]) is None
    assert accept_branch({"success": False}, results["standard_200rpm"], asked[0][1]) is None
    # more power, but the exact model leaves its cycle (re-simulation failed) where the stored one's
    # did not: kept; against a stored point that failed it too, or a failed point, it replaces
    unstable = dict(results["standard_200rpm"], on_off_power_W=1200.0, resimulation_failed="stopped at t = 0.3 s")
    assert accept_branch(unstable, results["standard_200rpm"], asked[0][1]) is None
    assert accept_branch(unstable, dict(results["standard_200rpm"], resimulation_failed="x"), asked[0][1]) is not None
    assert accept_branch(unstable, {"success": False}, asked[0][1]) is not None
    # a point of the old branch that no new branch touches asks for nothing; a failed point on a
    # branch's edge asks to be solved again from it (a failed route point too), and leads nowhere
    assert follow_new_branch("standard_180rpm", results["standard_180rpm"], results, grid) == []
    assert [(k, s["key"]) for k, s in follow_new_branch("standard_240rpm", results["standard_240rpm"], results,
                                                          grid)] == [("standard_240rpm", "standard_230rpm")]
    # a failed point of the first branch asks for itself from each solved neighbour (run_sweep
    # skips the one it was solved from)
    failed = pt(190, success=False, seeded_by="standard_180rpm")
    asked = follow_new_branch("standard_190rpm", failed, dict(results, standard_190rpm=failed), grid)
    assert [(k, s["key"], s["branch_of"]) for k, s in asked] == [
        ("standard_190rpm", "standard_180rpm", "standard_180rpm"), ("standard_190rpm", "standard_200rpm", "standard_200rpm")]
    # a solved point of the first branch asks for a failed neighbour from itself, on its branch
    # (branch_of None: the retried point, once accepted, is of the first branch and leads nowhere)
    results190 = dict(results, standard_190rpm=failed)
    asked = follow_new_branch("standard_200rpm", results["standard_200rpm"], results190, grid)
    assert ("standard_190rpm", dict(results["standard_200rpm"], branch_of=None, follows_branch=True)) in asked
    retried = accept_branch(dict(failed, success=True, on_off_power_W=1000.0, seeded_by="standard_200rpm"), failed,
                            dict(asked[0][1]))
    assert retried["branch_of"] is None
    assert follow_new_branch("standard_190rpm", retried, dict(results190, standard_190rpm=retried), grid) == []
    # a walk that jumped to another branch (more power than its seed by far) is followed back too
    from problems.sprint_study import branch_jump
    seed = pt(210, power=868.0)
    assert branch_jump(seed, 220.0, 868.0 * 1.1, 0.02) is None  # +1 %/rpm: a branch's slope
    assert branch_jump(seed, 220.0, 868.0 * 0.7, 0.02) is None  # less power: nothing to follow
    jump = branch_jump(seed, 220.0, 868.0 * 1.3, 0.02)
    assert jump["from"] == "standard_210rpm" and jump["power_change"] == pytest.approx(0.3)
    assert branch_jump(seed, 220.0, 868.0 * 1.3, None) is None
    # a walk of 20 rpm whose step onto another branch took the longer budget (continue_on_off's
    # branch_change) is a jump, however little it gained per rpm of the whole walk
    def step(a, b, power=None, **kw):
        return {"from_rpm": a, "cadence_rpm": b, "success": power is not None, "mean_power_W": power, **kw}
    changed = [step(210.0, 215.0), step(210.0, 215.0, 868.0 * 1.01, branch_change=True),
               step(215.0, 220.0, 868.0 * 1.1), step(220.0, 230.0, 868.0 * 1.2)]
    assert branch_jump(seed, 230.0, 868.0 * 1.2, 0.02, steps=changed[:1]) is None
    assert branch_jump(seed, 230.0, 868.0 * 1.2, 0.02, steps=changed)["jump_at_rpm"] == 215.0
    assert branch_jump(seed, 230.0, 868.0 * 1.2, None, steps=changed) is None
    # or one step that gained more than the threshold per rpm of that step (+10 % over 2.5 rpm)
    walk = [step(210.0, 210.0, 868.0 * 1.005), step(210.0, 215.0, 868.0 * 1.01), step(215.0, 217.5, 868.0 * 1.12),
            step(217.5, 230.0, 868.0 * 1.2)]
    assert branch_jump(seed, 230.0, 868.0 * 1.2, 0.02, steps=walk)["jump_at_rpm"] == 217.5
    assert branch_jump(seed, 230.0, 868.0 * 1.2, 0.02, steps=walk[:2] + [step(215.0, 230.0, 868.0 * 1.2)]) is None
    jumped = pt(220, seeded_by="standard_210rpm", power=1128.4, branch_jump=jump)
    around = {p["key"]: p for p in (seed, jumped, pt(230, seeded_by="standard_220rpm", power=700.0))}
    asked = follow_new_branch("standard_220rpm", jumped, around, grid)
    assert sorted(k for k, _ in asked) == ["standard_210rpm", "standard_230rpm"]
    assert all(s["branch_of"] == "standard_220rpm" for _, s in asked)
    failed_route = pt(230, route=FREE_ROUTE, success=False)
    assert [(k, s["key"]) for k, s in follow_new_branch("standard_230rpm", failed_route, dict(
        results, standard_230rpm=failed_route), grid)] == [("standard_230rpm", "standard_220rpm")]


def test_an_active_state_anchor_starts_from_the_standard_point_of_its_cadence():
    """At a cadence of active_state_anchors_rpm the point without activation dynamics is seeded by
    the standard point of its cadence before any neighbour of its model, starts early (first
    points) and is a branch of its own (followed back); its free STIM is compiled ahead.  With
    one model, or with the anchors off, none of this."""
    from problems import sprint_study as ss

    s = ss.SprintStudySettings(cadences_rpm=tuple(range(60, 250, 10)), models=("standard", "no_activation_dynamics"),
                               active_state_anchors_rpm=(160.0, 165.0))
    assert ss._anchors(s) == (160.0,)  # (165 rpm is not a cadence of the study)
    a = ss.point_args(s, "no_activation_dynamics", 160.0)
    near = ss.point_args(s, "no_activation_dynamics", 150.0)
    std = ss.point_args(s, "standard", 160.0)
    assert ss.distance(a, std, anchors_rpm=(160.0,)) < ss.distance(a, near, anchors_rpm=(160.0,))
    assert ss.distance(a, near) < ss.distance(a, std)  # elsewhere, or without anchors: its own model first
    other = ss.point_args(s, "no_activation_dynamics", 170.0)
    assert ss.distance(other, ss.point_args(s, "standard", 170.0), anchors_rpm=(160.0,)) > ss.distance(other, a)
    points = [(ss.point_key(m, c), ss.point_args(s, m, c)) for m in s.models for c in s.cadences_rpm]
    assert ss.first_points(points, ss._anchors(s))[-1] == "no_activation_dynamics_160rpm"
    assert ("no_activation_dynamics", "free") in [t.args for t in ss.warm_up_tasks(s)]
    assert ss._branch_start({"key": "no_activation_dynamics_160rpm", "route": ss.ACTIVE_STATE_ROUTE}) == \
        "no_activation_dynamics_160rpm"
    assert ss._anchors(ss.SprintStudySettings(cadences_rpm=s.cadences_rpm, models=("no_activation_dynamics",),
                                              active_state_anchors_rpm=(160.0,))) == ()
    assert ss._anchors(ss.SprintStudySettings(cadences_rpm=s.cadences_rpm)) == (200.0,)  # the default
    assert ss._anchors(ss.SprintStudySettings(cadences_rpm=s.cadences_rpm, active_state_anchors_rpm=())) == ()
    # an anchor waits for the standard point of its cadence (run_sweep's after=)
    assert ss.anchor_waits(s) == {"no_activation_dynamics_160rpm": ["standard_160rpm"]}
    assert ss.anchor_waits(ss.SprintStudySettings(cadences_rpm=s.cadences_rpm, active_state_anchors_rpm=())) == {}
    with pytest.raises(ValueError, match="active_state_anchors_rpm"):
        ss.SprintStudySettings(active_state_anchors_rpm=(-10.0,))


def test_the_stored_point_tools_can_run_over_some_points_and_replace_only_their_rows(tmp_path, monkeypatch):
    """tools/stored_point_runs: ``keys`` selects points by name (an unknown one is refused by name),
    and a run over some points replaces only their rows of the table already written."""
    from pathlib import Path

    import pandas as pd

    monkeypatch.syspath_prepend(str(Path(__file__).parents[1] / "tools"))
    from stored_point_runs import point_keys, run_over_points, save_table, with_rows_replaced

    (tmp_path / "points").mkdir()
    for c in (60, 70):
        (tmp_path / "points" / f"standard_{c}rpm.json").write_text("{}")
    with pytest.raises(ValueError, match="standard_80rpm"):
        run_over_points(tmp_path, None, None, 1, keys=["standard_80rpm"])
    assert point_keys("standard_60rpm,standard_70rpm") == ["standard_60rpm", "standard_70rpm"]
    assert point_keys(None) is None
    old = pd.DataFrame({"model": ["standard"] * 3 + ["no_activation_dynamics"], "cadence_rpm": [60, 70, 80, 60],
                        "power_W": [1.0, 2.0, 3.0, 4.0]})
    old.to_csv(tmp_path / "t.csv", index=False)
    new = pd.DataFrame({"model": ["standard"], "cadence_rpm": [70.0], "power_W": [20.0], "extra": ["x"]})
    merged = with_rows_replaced(new, tmp_path / "t.csv")
    assert list(zip(merged.model, merged.cadence_rpm, merged.power_W)) == [
        ("no_activation_dynamics", 60, 4.0), ("standard", 60, 1.0), ("standard", 70, 20.0), ("standard", 80, 3.0)]
    assert with_rows_replaced(new, tmp_path / "none.csv") is new
    written = save_table(new, tmp_path / "t.csv", keys=["standard_70rpm"])
    assert len(written) == 4 and len(pd.read_csv(tmp_path / "t.csv")) == 4
    save_table(new, tmp_path / "t.csv")  # a run over every point: the table as it is
    assert len(pd.read_csv(tmp_path / "t.csv")) == 1


def test_the_second_stage_again_leaves_alone_a_point_whose_optimum_rebuilds_elsewhere(tmp_path, monkeypatch):
    """tools/second_stage_again: a point whose stored optimum, rebuilt for its second stage, gives
    another power is not written over (its bound and checks would be another optimum's); one that
    rebuilds to its own power is rewritten with the new second stage."""
    from pathlib import Path

    import problems.sprint_study as study_module

    monkeypatch.syspath_prepend(str(Path(__file__).parents[1] / "tools"))
    import second_stage_again

    stored = {"model": "standard", "cadence_rpm": 100.0, "success": True, "on_off_power_W": 1200.0,
              "on_off_seed": {"stub": True}, "free_power_W": 1.0}
    path = tmp_path / "points" / "standard_100rpm.json"
    path.parent.mkdir()
    rebuilt_power = {"W": 1190.0}

    def finish(args, point, study):
        return dict(point, success=True, status="Solve_Succeeded", free_power_W=1210.0, mesh={"intervals": 60},
                    rebuilt={"status": "Solve_Succeeded", "iterations": 3, "on_off_power_W": rebuilt_power["W"]})

    monkeypatch.setattr(study_module, "finish_point", finish)
    path.write_text(json.dumps(stored))
    row = second_stage_again.again(path)
    assert row["status"].startswith("left alone") and "1190" in row["status"]
    assert json.loads(path.read_text())["free_power_W"] == 1.0  # not written
    rebuilt_power["W"] = 1200.0 * (1 + 1e-9)
    row = second_stage_again.again(path)
    assert row["status"] == "Solve_Succeeded" and json.loads(path.read_text())["free_power_W"] == 1210.0


def test_a_failed_points_waypoint_seeds_the_points_beyond_it(tmp_path):
    """A failed point whose result carries a ``waypoint`` (an off-grid solution its walk reached)
    leaves it as a seed: on 0, 10, 20, 30 from 0, 20 fails having reached 14; 30 (waiting for 20,
    nearer than 10) is then seeded by the waypoint, not by 10.  A re-run keeps a stored failure's
    waypoint as a seed too."""
    pts = [(f"p{x}", {"x": float(x)}) for x in (0, 10, 20, 30)]
    seeds = {}

    def solve(args, seed):
        key = f"p{args['x']:g}"
        seeds[key] = None if seed is None else seed["key"]
        if key == "p20":
            return {"success": False, "status": "Maximum_Iterations_Exceeded",
                    "waypoint": {"args": {"x": 14.0}, "result": {"key": "p20@14", "success": True, "status": "ok"}}}
        return {"success": True, "status": "ok"}

    with ThreadPoolExecutor(1) as ex:
        res = run_sweep(pts, solve, tmp_path, executor=ex, workers=1, distance=lambda a, b: abs(a["x"] - b["x"]),
                        log=lambda *a: None)
    assert seeds == {"p0": None, "p10": "p0", "p20": "p10", "p30": "p20@14"}
    assert not res["p20"]["success"] and res["p30"]["success"]
    seeds.clear()
    (tmp_path / "p30.json").unlink()
    with ThreadPoolExecutor(1) as ex:
        run_sweep(pts, solve, tmp_path, executor=ex, workers=1, distance=lambda a, b: abs(a["x"] - b["x"]),
                  log=lambda *a: None, retry_failed=False)
    assert seeds == {"p30": "p20@14"}


def test_a_walk_that_changed_branch_and_failed_leaves_a_waypoint_and_takes_no_free_stim_route(monkeypatch):
    """solve_point: the standard walk 220 -> 230 rpm fails after converging onto a branch with 25 %
    more power at 226.25 rpm (stand-ins): the failed point keeps that step's optimum as a waypoint,
    a solved off-grid point whose branch starts at the failed point, and the free-STIM route is not
    tried.  Without the branch change (or with waypoints off) the route is tried as before."""
    from types import SimpleNamespace

    from problems import sprint_study

    class Reached:
        success, status, cadence_rpm, kind = True, "Solve_Succeeded", 226.25, "on_off"

    def walk(changed):  # (without the branch change the step gains 0.7 %: along its branch)
        power = 1050.0 if changed else 840.0
        steps = [{"from_rpm": 220.0, "cadence_rpm": 226.25, "success": True, "mean_power_W": power,
                  "branch_change": changed}, {"from_rpm": 226.25, "cadence_rpm": 230.0, "success": False}]
        reached = Reached()
        reached.mean_power_legs = power
        failed = SimpleNamespace(success=False, status="Maximum_Iterations_Exceeded", reached=reached)
        return None, failed, steps

    routes = []

    def route(settings, seed, study):
        routes.append(seed["key"])
        return None, SimpleNamespace(success=False, status="Maximum_Iterations_Exceeded"), []

    monkeypatch.setattr(sprint_study.StoredOnOff, "of", staticmethod(lambda sol: SimpleNamespace(to_dict=lambda: {})))
    monkeypatch.setattr(sprint_study, "_on_off_by_free_stim", route)
    seed = {"key": "standard_220rpm", "model": "standard", "cadence_rpm": 220.0, "success": True,
            "on_off_power_W": 834.0, "on_off_seed": {}}
    for changed, waypoints in ((True, True), (False, True), (True, False)):
        monkeypatch.setattr(sprint_study, "_on_off_from_seed", lambda *a, changed=changed: walk(changed))
        study = sprint_study.SprintStudySettings(waypoints=waypoints)
        routes.clear()
        out = sprint_study.solve_point(sprint_study.point_args(study, "standard", 230.0), seed, study)
        assert not out["success"]
        if changed and waypoints:
            w = out["waypoint"]
            assert w["args"]["cadence_rpm"] == 226.25 and w["result"]["success"] and routes == []
            assert w["result"]["key"] == "standard_230rpm@226.25rpm" and w["result"]["branch_of"] == "standard_230rpm"
            assert w["result"]["on_off_power_W"] == 1050.0 and w["result"]["branch_jump"]["from"] == "standard_220rpm"
        else:
            assert "waypoint" not in out and routes == ["standard_220rpm"]


def test_a_failed_points_waypoint_is_followed_back_on_both_sides():
    """follow_new_branch: 230 failed with a waypoint at 226.25 rpm; from the waypoint, 220 (solved
    on the old branch) and 240 (past 230) are solved again, 230 itself not (its walk failed from
    there); 220 once replaced goes on down, away from 230."""
    from problems.sprint_study import accept_branch, follow_new_branch

    def pt(c, power=900.0, success=True, **kw):
        return {"key": f"standard_{c}rpm", "model": "standard", "cadence_rpm": float(c), "route": "continued",
                "success": success, "on_off_power_W": power, **kw}

    grid = (200.0, 210.0, 220.0, 230.0, 240.0)
    wp = {"key": "standard_230rpm@226.25rpm", "model": "standard", "cadence_rpm": 226.25, "success": True,
          "on_off_power_W": 1085.0, "branch_of": "standard_230rpm", "on_off_seed": {}}
    failed = pt(230, success=False, waypoint={"args": {}, "result": wp})
    results = {p["key"]: p for p in (pt(200), pt(210, 880.0), pt(220, 834.0), failed, pt(240, 700.0))}
    asked = follow_new_branch("standard_230rpm", failed, results, grid)
    from_wp = [k for k, s in asked if s["key"] == wp["key"]]
    assert from_wp == ["standard_220rpm", "standard_240rpm"]
    assert all(s["follows_branch"] and s["branch_of"] == "standard_230rpm" for k, s in asked if k in from_wp)
    seed = dict(wp, follows_branch=True)
    new = accept_branch(dict(results["standard_220rpm"], on_off_power_W=1097.0, seeded_by=wp["key"]),
                        results["standard_220rpm"], seed)
    results["standard_220rpm"] = new
    assert "standard_210rpm" in [k for k, _ in follow_new_branch("standard_220rpm", new, results, grid)]


def test_a_point_whose_exact_power_misses_is_refined_and_replaced_only_if_the_refined_one_passes(monkeypatch):
    """_refined_where_untrusted (a point's second stage): one cycle off by +0.8 % -> the optimum on
    twice the intervals (stand-ins); it replaces the point, with the coarse one on record, if its
    own exact power is within 0.5 %; if it misses too, or its solve fails, or the point passed,
    or it misses by more than refine_untrusted_max_error (1 %), or refinement is off, the point
    stays as it is."""
    from types import SimpleNamespace

    from problems import sprint_study

    class Sol:
        kind, solve_time, status = "on_off", 1.0, "Solve_Succeeded"

        def __init__(self, power_legs, exact_legs, intervals, success=True):
            self.mean_power_legs, self.exact, self.n, self.success = power_legs, exact_legs, intervals, success
            if not success:
                self.status = "Maximum_Iterations_Exceeded"

        def resimulate_cycle(self):  # (one leg, gap)
            return self.exact / 2.0, 1e-3

        def periodic_orbit(self):  # (where one cycle misses: here not found)
            raise sprint_study.ForwardSimulationError(0.1, "stand-in")

        def mesh_report(self):
            return {"intervals": self.n}

    refined = {}

    class Prob:
        def __init__(self, settings, model=None):
            pass

        def refine_on_off(self, on_off, factor):
            return refined["fine"]

    monkeypatch.setattr(sprint_study, "IsokineticSprint", Prob)
    monkeypatch.setattr(sprint_study.StoredOnOff, "of", staticmethod(lambda sol: SimpleNamespace(to_dict=lambda: {"n": sol.n})))
    settings = SprintSettings(cadence_rpm=60.0)

    def run(fine, coarse_exact=950.0, **study_kw):
        refined["fine"] = fine
        coarse = Sol(943.0, coarse_exact, 60)
        out = {"model": "standard", "cadence_rpm": 60.0, "on_off_power_W": 943.0, "mesh": {"intervals": 60}}
        study = sprint_study.SprintStudySettings(**study_kw)
        sprint_study._resimulated(out, coarse, settings)
        kept = sprint_study._refined_where_untrusted(out, SimpleNamespace(model=None), coarse, settings, study)
        return kept, out

    kept, out = run(Sol(942.9, 941.0, 120))
    assert kept.n == 120 and out["on_off_power_W"] == 942.9 and out["mesh"] == {"intervals": 120}
    assert out["resimulated_on_off_power_W"] == pytest.approx(941.0) and out["on_off_seed"] == {"n": 120}
    rec = out["mesh_refined"]
    assert rec["kept"] == "the refined mesh" and rec["coarse"]["on_off_power_W"] == 943.0
    assert rec["coarse"]["exact_power_error"] == pytest.approx(950.0 / 943.0 - 1)
    for fine in (Sol(942.9, 950.0, 120), Sol(0.0, 0.0, 120, success=False)):
        kept, out = run(fine)
        assert kept.n == 60 and out["on_off_power_W"] == 943.0 and "the study's mesh" in out["mesh_refined"]["kept"]
        assert out["resimulated_on_off_power_W"] == pytest.approx(950.0)
    for kept, out in (run(Sol(942.9, 941.0, 120), coarse_exact=944.0),
                      run(Sol(942.9, 941.0, 120), coarse_exact=965.0),  # +2.3 %: not the mesh's
                      run(Sol(942.9, 941.0, 120), refine_untrusted_mesh_factor=None)):
        assert kept.n == 60 and "mesh_refined" not in out
    with pytest.raises(ValueError, match="refine_untrusted_mesh_factor"):
        sprint_study.SprintStudySettings(refine_untrusted_mesh_factor=1)
