"""Bad muscle parameters and names fail with errors that name the muscle and the field."""
import numpy as np
import pytest

from muscles.opensim_model import MuscleNotFoundError, muscle_names
from muscles.thelen2003 import ThelenMuscles, gait2392
from muscles.validation import MuscleParameterError


def test_unknown_muscle_name():
    with pytest.raises(MuscleNotFoundError, match="vas_lateralis.*not a Thelen2003Muscle"):
        gait2392("vas_lateralis")


def test_file_without_that_muscle(tmp_path):
    f = tmp_path / "tiny.osim"
    f.write_text("<OpenSimDocument><Model><ForceSet><objects><Thelen2003Muscle name='only_one'>"
                 "<max_isometric_force>100</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>"
                 "<tendon_slack_length>0.2</tendon_slack_length></Thelen2003Muscle></objects></ForceSet>"
                 "</Model></OpenSimDocument>")
    assert ThelenMuscles.from_osim("only_one", f).max_isometric_force[0] == 100
    with pytest.raises(MuscleNotFoundError, match="'soleus_r'.*tiny.osim"):
        ThelenMuscles.from_osim("soleus_r", f)


@pytest.mark.parametrize("field,value,match", [
    ("max_isometric_force", -10.0, "F_max"),
    ("optimal_fiber_length", 0.0, "l_opt"),
    ("tendon_slack_length", -0.1, "l_slack"),
    ("pennation_angle_at_optimal", np.pi / 2, "pennation"),
    ("pennation_angle_at_optimal", -0.1, "pennation"),
])
def test_invalid_parameters_name_muscle_and_field(field, value, match):
    kw = dict(name="my_muscle", max_isometric_force=1000.0, optimal_fiber_length=0.1, tendon_slack_length=0.2)
    kw[field] = value
    with pytest.raises(MuscleParameterError, match=f"my_muscle.*{match}"):
        ThelenMuscles.from_values(**kw)


def test_gait2392_has_its_92_muscles():
    names = muscle_names()
    assert len(names) == 92 and "vas_lat_r" in names and "soleus_l" in names
