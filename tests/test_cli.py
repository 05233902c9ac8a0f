"""The command line: help, the workloop study on a user's kinematics file, and input errors."""
import json

import numpy as np
import pandas as pd
import pytest

from problems.bike import pedalling_kinematics
from problems.cli import main


def test_help_lists_the_studies(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert "workloop" in out and "demo" in out and "emg" in out and "sprint" in out


def test_workloop_on_a_kinematics_file(tmp_path):
    traj = pedalling_kinematics()
    theta = np.arange(0, 360, 2.0)
    q = traj.angles(theta / 360 * traj.period)
    f = tmp_path / "angles.csv"
    pd.DataFrame({"crank_angle_deg": theta, **{j: np.degrees(v) for j, v in q.items()}}).to_csv(f, index=False)
    out = tmp_path / "run"
    assert main(["workloop", "--muscles", "VL,Sol", "--kinematics", str(f), "--workers", "1",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["muscles_solved"] == 2 and summary["settings"]["kinematics_file"] == str(f)
    assert set(pd.read_csv(out / "muscles.csv").muscle) == {"VL", "Sol"}


@pytest.mark.parametrize("args,message", [
    (["workloop", "--cadence", "0"], "cadence must be > 0"),
    (["workloop", "--muscles", "VL,quadriceps"], "unknown muscle"),
    (["workloop", "--tau-act", "-5"], "must be > 0 ms"),
    (["sprint", "--cadence", "0"], "cadence must be > 0"),
    (["sprint", "--sweep", ""], "empty sweep"),
    (["sprint", "--sweep", "240:60:10"], "cannot read sweep"),
    (["sprint", "--reroute", "standard_80rpm", "--follow-branch", "standard_80rpm"], "give one"),
    (["sprint", "--reroute", "standard_80rpm"], "no solved point 'standard_80rpm'"),
])
def test_bad_arguments_exit_with_a_message(args, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(args + ["--out", str(tmp_path)])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_sprint_stored_only_writes_outputs_from_the_stored_points_and_solves_nothing(tmp_path, capsys):
    """`--stored-only` (what `make run` uses): the committed 120 rpm point becomes the table, the
    figures and the summary in seconds; 130 rpm, not stored, is listed as not solved, not solved."""
    import shutil
    import time
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "results" / "van_soest" / "points" / "standard_120rpm.json"
    (tmp_path / "points").mkdir()
    shutil.copy(src, tmp_path / "points" / src.name)
    t0 = time.perf_counter()
    assert main(["sprint", "--sweep", "120,130", "--model", "standard", "--stored-only", "--out", str(tmp_path)]) == 0
    assert time.perf_counter() - t0 < 60
    table = pd.read_csv(tmp_path / "power_cadence.csv")
    assert list(table.cadence_rpm) == [120.0]
    stored = json.loads(src.read_text())
    assert table.on_off_power_W.iloc[0] == pytest.approx(stored["on_off_power_W"], rel=1e-5)
    assert list(table.formulation) == ["phases"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["not_solved"] == ["standard_130rpm"] and summary["failed_points"] == []
    assert not (tmp_path / "points" / "standard_130rpm.json").exists()
    assert "not solved" in capsys.readouterr().out
