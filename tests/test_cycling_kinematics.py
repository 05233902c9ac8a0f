"""Bike-leg closure, joint-angle files and their input errors."""
import numpy as np
import pandas as pd
import pytest

from muscles.geometry import gait2392_path
from problems.bike import Bike, GeometryError, LegGeometry, close_leg, pedalling_kinematics
from problems.joint_angles import KinematicsFileError, load_joint_angles


def test_closure_puts_the_pedal_point_on_the_pedal():
    bike, leg = Bike(), LegGeometry.gait2392()
    theta = np.radians(np.arange(0, 360, 15.0))
    qh, qk, qa = close_leg(bike, leg, theta)
    tilt = np.radians(bike.pelvis_tilt_deg)
    for i, th in enumerate(theta):
        R = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])  # noqa: E731
        knee = np.array([bike.hip_x, bike.hip_y]) + R(tilt + qh[i]) @ np.array(leg.knee_in_femur(qk[i]))
        ankle = knee + R(tilt + qh[i] + qk[i]) @ np.array(leg.ankle_in_tibia)
        pedal = ankle + R(tilt + qh[i] + qk[i] + qa[i]) @ leg.foot_vector
        assert np.allclose(pedal, bike.pedal_position(th), atol=1e-10)


def test_default_kinematics_are_physiological_and_periodic():
    traj = pedalling_kinematics()
    t = np.linspace(0, traj.period, 361)
    q = {j: np.degrees(v) for j, v in traj.angles(t).items()}
    assert 20 < q["hip"].min() and q["hip"].max() < 115
    assert -125 < q["knee"].min() and q["knee"].max() < -20
    assert -40 < q["ankle"].min() and q["ankle"].max() < 30
    for v in q.values():
        assert v[0] == pytest.approx(v[-1], abs=1e-9)
    assert max(traj.fit_error.values()) < 1e-4  # rad


def test_biarticular_joint_powers_sum_to_muscle_power():
    traj = pedalling_kinematics()
    t = np.linspace(0, traj.period, 360, endpoint=False)
    q, qd = traj.angles(t), traj.velocities(t)
    for name in ("rect_fem_r", "bifemlh_r", "med_gas_r", "semimem_r"):
        p = gait2392_path(name)
        force = 1000.0
        muscle_power = -force * p.lengthening_velocity(q, qd)
        joint_power = sum(p.moment_arms(q)[j] * force * qd[j] for j in p.joints)
        assert np.allclose(joint_power, muscle_power, rtol=1e-9, atol=1e-9)


def test_leg_that_cannot_reach_the_pedal():
    with pytest.raises(GeometryError, match=r"cannot reach the pedal.*\d+ mm"):
        close_leg(Bike(hip_y=1.2), LegGeometry.gait2392(), np.radians([180.0]))
    with pytest.raises(GeometryError, match="cadence must be > 0"):
        Bike(cadence_rpm=0)


def _write_cycle(path, **changes):
    theta = np.arange(0, 360, 5.0)
    traj = pedalling_kinematics()
    q = traj.angles(theta / 360 * traj.period)
    df = pd.DataFrame({"crank_angle_deg": theta, "hip": np.degrees(q["hip"]), "knee": np.degrees(q["knee"]),
                       "ankle": np.degrees(q["ankle"])})
    for k, v in changes.items():
        v(df) if callable(v) else None
    df.to_csv(path, index=False)
    return traj, q


def test_csv_joint_angles_round_trip(tmp_path):
    f = tmp_path / "angles.csv"
    traj, _ = _write_cycle(f)
    loaded = load_joint_angles(f, 120.0)
    t = np.linspace(0, 0.5, 50)
    for j in ("hip", "knee", "ankle"):
        assert np.allclose(loaded.angles(t)[j], traj.angles(t)[j], atol=2e-3)


def test_mot_file(tmp_path):
    traj = pedalling_kinematics()
    t = np.linspace(0, traj.period, 100, endpoint=False)
    q = traj.angles(t)
    f = tmp_path / "angles.mot"
    lines = ["Coordinates", "version=1", f"nRows={len(t)}", "nColumns=4", "inDegrees=yes", "endheader",
             "time\thip_flexion_r\tknee_angle_r\tankle_angle_r"]
    lines += [f"{ti}\t{np.degrees(a)}\t{np.degrees(b)}\t{np.degrees(c)}" for ti, a, b, c in
              zip(t, q["hip"], q["knee"], q["ankle"])]
    f.write_text("\n".join(lines) + "\n")
    loaded = load_joint_angles(f, 120.0)
    assert np.allclose(loaded.angles(t)["knee"], q["knee"], atol=1e-3)


@pytest.mark.parametrize("mutate,match", [
    (lambda df: df.__setitem__("knee", df.knee.where(df.index != 3)), "NaN"),
    (lambda df: df.pop("ankle"), "no ankle column"),
    (lambda df: df.__setitem__("crank_angle_deg", df.crank_angle_deg.where(df.index != 5, 2.0)), "not increasing"),
    (lambda df: df.__setitem__("hip", df.hip + np.linspace(0, 20, len(df))), "does not return to its start"),
])
def test_bad_kinematics_files(tmp_path, mutate, match):
    theta = np.arange(0, 360, 5.0)
    traj = pedalling_kinematics()
    q = traj.angles(theta / 360 * traj.period)
    df = pd.DataFrame({"crank_angle_deg": theta, "hip": np.degrees(q["hip"]), "knee": np.degrees(q["knee"]),
                       "ankle": np.degrees(q["ankle"])})
    mutate(df)
    f = tmp_path / "bad.csv"
    df.to_csv(f, index=False)
    with pytest.raises(KinematicsFileError, match=match):
        load_joint_angles(f, 120.0)


def test_cadence_must_be_positive(tmp_path):
    f = tmp_path / "angles.csv"
    _write_cycle(f)
    with pytest.raises(KinematicsFileError, match="cadence must be > 0"):
        load_joint_angles(f, -60)
