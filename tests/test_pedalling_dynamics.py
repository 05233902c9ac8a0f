"""Rider-bike multibody model and the van Soest & Casius muscle geometry."""
import math

import numpy as np
import pandas as pd
import pytest

from problems.pedalling_dynamics import BikeGeometryError, LegSegments, PlanarLeg, SprintBike
from problems.van_soest_casius import MUSCLE_ORDER, build_model, load_muscle_table, reference_foot_angle


@pytest.fixture(scope="module")
def model():
    return build_model()


def _states(leg, n=7, seed=0):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, 2 * np.pi, n)
    q = np.vstack([leg.bike.pedal(th), reference_foot_angle(th)])
    qd = rng.normal(0, 2, (3, n))
    qdd = rng.normal(0, 20, (3, n))
    return q, qd, qdd


def test_lagrangian_power_identity(model):
    """qd . (M qdd + h) = dE/dt for any motion: the generated equations conserve energy."""
    leg = model.leg
    q, qd, qdd = _states(leg)
    for i in range(q.shape[1]):
        Q = np.array(leg.inverse_dynamics(q[:, i], qd[:, i], qdd[:, i])).ravel()
        dE = float(leg.energy_rate(q[:, i], qd[:, i], qdd[:, i]))
        assert qd[:, i] @ Q == pytest.approx(dE, rel=1e-10, abs=1e-9)


def test_energy_rate_matches_finite_difference(model):
    leg = model.leg
    q, qd, qdd = _states(leg, 3, seed=1)
    h = 1e-6
    for i in range(3):
        e = lambda s: float(leg.energy(q[:, i] + s * qd[:, i] + 0.5 * s * s * qdd[:, i], qd[:, i] + s * qdd[:, i])[0])  # noqa: E731
        assert (e(h) - e(-h)) / (2 * h) == pytest.approx(float(leg.energy_rate(q[:, i], qd[:, i], qdd[:, i])), rel=1e-6)


def test_mass_matrix_symmetric_positive_definite(model):
    q, _, _ = _states(model.leg)
    for i in range(q.shape[1]):
        M = np.array(model.leg.mass_matrix(q[:, i]))
        assert np.allclose(M, M.T)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_static_gravity_moment(model):
    """At rest, the generalised force on the foot angle is the gravity moment of the chain: check by
    differentiating the potential energy numerically."""
    leg = model.leg
    q, _, _ = _states(leg, 3, seed=2)
    z = np.zeros(3)
    h = 1e-6
    for i in range(3):
        Q = np.array(leg.inverse_dynamics(q[:, i], z, z)).ravel()
        dq = np.array([0, 0, h])
        dV = (float(leg.energy(q[:, i] + dq, z)[2]) - float(leg.energy(q[:, i] - dq, z)[2])) / (2 * h)
        assert Q[2] == pytest.approx(dV, rel=1e-6)


def test_closed_chain_lengths(model):
    """The linkage closes: thigh, shank and foot keep their lengths at every crank angle."""
    leg, seg = model.leg, model.leg.segments
    th = np.linspace(0, 2 * np.pi, 37)
    q = np.vstack([leg.bike.pedal(th), reference_foot_angle(th)])
    P = np.array(leg.joint_positions(q[:, 0]))
    for i in range(len(th)):
        P = np.array(leg.joint_positions(q[:, i]))  # columns pedal, ankle, knee, hip
        lengths = np.linalg.norm(np.diff(P, axis=1), axis=0)
        assert lengths == pytest.approx([seg.foot.length_m, seg.lower_leg.length_m, seg.upper_leg.length_m], abs=1e-12)
        assert P[0, 2] > P[0, 3]  # knee in front of the hip


def test_muscle_lengths_follow_anatomy(model):
    """Extensors lengthen with flexion: VAS with knee flexion, GLU with hip flexion, SOL with dorsiflexion."""
    paths = dict(zip(model.names, model.paths))
    j = np.array([-1.6, 1.0, -1.2])
    ma = {n: paths[n].moment_arms(j) for n in MUSCLE_ORDER}
    assert ma["VAS"][1] < 0  # -dl/dknee < 0: lengthens as the knee flexes
    assert ma["GLU"][2] > 0  # hip angle falls in flexion: lengthens as the hip flexes
    assert ma["SOL"][0] > 0  # ankle angle falls in dorsiflexion: lengthens
    assert ma["TA"][0] < 0 and ma["ILI"][2] < 0 and ma["RF"][2] < 0  # flexors the reverse


def test_ta_ili_offsets_follow_the_stated_rule(model):
    """TA and ILI: l_MTC = l_slack + l_opt at the middle of the reference posture's joint range."""
    from problems.van_soest_casius import reference_joint_range

    lo, hi = reference_joint_range(model.leg)
    mid = 0.5 * (lo + hi)
    table = load_muscle_table()
    for name in ("TA", "ILI"):
        p = dict(zip(model.names, model.paths))[name]
        assert p.length(mid) == pytest.approx(table.loc[name, "lslack_m"] + table.loc[name, "lce_opt_m"], abs=1e-12)


def test_unreachable_pedal_is_a_clear_error():
    seg = LegSegments.from_csv()
    with pytest.raises(BikeGeometryError, match="cannot reach the pedal.*by"):
        PlanarLeg(seg, SprintBike(hip_x_m=-0.3, hip_y_m=1.2))


def test_seat_rule_reaches():
    seg = LegSegments.from_csv()
    bike = SprintBike.from_seat_height(seg)
    far = math.hypot(bike.hip_x_m, bike.hip_y_m) + bike.crank_length_m
    assert far == pytest.approx(0.96 * (0.49 + 0.46 + 0.17))
    PlanarLeg(seg, bike)  # no error


def test_segment_table_missing_field(tmp_path):
    from problems.pedalling_dynamics import SEGMENTS_FILE

    t = pd.read_csv(SEGMENTS_FILE, comment="#")
    t.drop(columns="m_kg").to_csv(tmp_path / "seg.csv", index=False)
    with pytest.raises(ValueError, match="m_kg"):
        LegSegments.from_csv(tmp_path / "seg.csv")
    t2 = t.copy()
    t2.loc[t2.segment == "foot", "J_kgm2"] = np.nan
    t2.to_csv(tmp_path / "seg2.csv", index=False)
    with pytest.raises(ValueError, match="foot"):
        LegSegments.from_csv(tmp_path / "seg2.csv")


def test_muscle_table_missing_field(tmp_path):
    from problems.van_soest_casius import MUSCLES_FILE

    t = pd.read_csv(MUSCLES_FILE, comment="#")
    t.loc[t.muscle == "VAS", "Fmax_N"] = np.nan
    t.to_csv(tmp_path / "m.csv", index=False)
    with pytest.raises(ValueError, match=r"\['VAS'\].*Fmax_N"):
        load_muscle_table(tmp_path / "m.csv")
    t.drop(columns="lslack_m").to_csv(tmp_path / "m2.csv", index=False)
    with pytest.raises(ValueError, match="lslack_m"):
        load_muscle_table(tmp_path / "m2.csv")


def test_passive_moments_resist_extremes():
    seg = LegSegments.from_csv()
    leg = PlanarLeg(seg, SprintBike.from_seat_height(seg), passive_joint_moments=True)
    th = np.linspace(0, 2 * np.pi, 7)
    q = np.vstack([leg.bike.pedal(th), reference_foot_angle(th)])
    pm = np.array(leg.passive_moments(q[:, 0], np.zeros(3))).ravel()
    assert np.all(np.isfinite(pm))
    # damping opposes joint motion: the power of the damping part is negative
    qd = np.array([0.3, -0.2, 1.5])
    p_moving = np.array(leg.passive_moments(q[:, 0], qd)).ravel() @ np.array(leg.joint_velocities(q[:, 0], qd)).ravel()
    p_static = pm @ np.array(leg.joint_velocities(q[:, 0], qd)).ravel()
    assert p_moving < p_static
