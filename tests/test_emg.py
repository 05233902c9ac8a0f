"""Stimulation-vs-EMG timing comparison on synthetic data with known answers."""
import numpy as np
import pandas as pd
import pytest

from problems.emg import circular_stats, compare, compare_emg, r_squared, read_emg, wrap

OPTIMAL = pd.DataFrame({"muscle": ["VL", "RF", "BFLH", "Sol", "TA", "Gmax2"],
                        "onset_deg": [321.0, 236.0, 344.0, 36.0, 224.0, 355.0],
                        "offset_deg": [107.0, 87.0, 187.0, 198.0, 22.0, 131.0]})


def emg_shifted(shift_on, shift_off, names=None):
    return pd.DataFrame({"muscle": names or ["vastus lateralis", "rect_fem_r", "BFLH", "soleus", "TA", "gluteus maximus"],
                         "onset_deg": (OPTIMAL.onset_deg - shift_on) % 360,
                         "offset_deg": (OPTIMAL.offset_deg - shift_off) % 360, "source": "synthetic"})


def test_known_constant_lead():
    table, s = compare(emg_shifted(10.0, -25.0), OPTIMAL)
    assert s["matched"] == 6 and s["unknown_names"] == []
    assert np.allclose(table.onset_difference_deg, 10.0) and np.allclose(table.offset_difference_deg, -25.0)
    assert s["onset"]["circular_mean_difference_deg"] == pytest.approx(10.0)
    assert s["onset"]["circular_sd_difference_deg"] == pytest.approx(0.0, abs=1e-6)
    assert s["onset"]["r2"] == pytest.approx(1.0)
    assert s["offset"]["circular_mean_difference_deg"] == pytest.approx(-25.0)


def test_wrap_around_zero():
    # Gmax2 optimal onset 355 deg, EMG 5 deg: optimal leads by 10 deg, not lags by 350
    assert wrap(355.0 - 5.0) == pytest.approx(-10.0)
    mean, sd = circular_stats([350.0, 10.0])
    assert mean == pytest.approx(0.0, abs=1e-9)


def test_unknown_names_are_reported_not_dropped():
    emg = emg_shifted(0, 0, names=["VL", "RF", "BFLH", "Sol", "quadriceps", "XYZ"])
    table, s = compare(emg, OPTIMAL)
    assert s["unknown_names"] == ["XYZ", "quadriceps"]
    assert s["matched"] == 4


def test_r2_of_noisy_data():
    rng = np.random.default_rng(0)
    model = np.linspace(0, 300, 20)
    emg = model + rng.normal(0, 20, 20)
    r2 = r_squared(model, emg)
    expected = np.corrcoef(model, emg)[0, 1] ** 2
    assert r2 == pytest.approx(expected)
    assert 0.8 < r2 < 1.0


def test_files_and_errors(tmp_path):
    study = tmp_path / "muscles.csv"
    OPTIMAL.assign(success=True).to_csv(study, index=False)
    emg = tmp_path / "emg.csv"
    emg_shifted(5.0, 5.0).to_csv(emg, index=False)
    table, s = compare_emg(emg, study, tmp_path, log=lambda *a: None)
    assert (tmp_path / "emg_timing.png").exists() and (tmp_path / "emg_summary.json").exists()
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"muscle": ["VL"], "onset": [1.0]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match="missing column"):
        read_emg(bad)
