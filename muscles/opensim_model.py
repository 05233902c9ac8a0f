"""Read muscle parameters from an OpenSim model file (.osim) without OpenSim.

The .osim file is XML; only the property elements are read, so this works in
the same process as CasADi (the `opensim` package cannot, see PROVENANCE).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

DATA_DIR = Path(__file__).parent / "data"
GAIT2392 = DATA_DIR / "gait2392_thelen2003muscle.osim"
GAIT10DOF18MUSC = DATA_DIR / "gait10dof18musc.osim"

# Thelen2003Muscle properties and the class defaults OpenSim 4.x uses when the file omits one.
THELEN_PROPERTIES = {
    "max_isometric_force": None,
    "optimal_fiber_length": None,
    "tendon_slack_length": None,
    "pennation_angle_at_optimal": 0.0,
    "max_contraction_velocity": 10.0,
    "activation_time_constant": 0.015,
    "deactivation_time_constant": 0.050,
    "FmaxTendonStrain": 0.033,
    "FmaxMuscleStrain": 0.6,
    "KshapeActive": 0.45,
    "KshapePassive": 5.0,
    "Af": 0.25,
    "Flen": 1.8,
    "fv_linear_extrap_threshold": 0.95,
    "minimum_activation": 0.01,
}


class MuscleNotFoundError(KeyError):
    def __str__(self):  # KeyError would quote the message
        return str(self.args[0])


@lru_cache(maxsize=8)
def _muscle_elements(path: str, muscle_class: str) -> dict:
    root = ET.parse(path).getroot()
    return {el.get("name"): el for el in root.iter(muscle_class)}


def muscle_names(path=GAIT2392, muscle_class: str = "Thelen2003Muscle") -> list[str]:
    """Names of all muscles of one class in an .osim file, in file order."""
    return list(_muscle_elements(str(Path(path).resolve()), muscle_class))


def read_thelen_properties(name: str, path=GAIT2392) -> dict:
    """The Thelen2003Muscle properties of muscle `name` as a dict of floats (SI units)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"OpenSim model file not found: {path}")
    elements = _muscle_elements(str(path.resolve()), "Thelen2003Muscle")
    if name not in elements:
        close = [n for n in elements if n.split("_")[0] == name.split("_")[0]][:5]
        hint = f" Similar names: {', '.join(close)}." if close else ""
        raise MuscleNotFoundError(
            f"muscle '{name}' is not a Thelen2003Muscle in {path.name} "
            f"({len(elements)} muscles there).{hint} Use muscles.opensim_model.muscle_names() to list them."
        )
    el = elements[name]
    props = {}
    for key, default in THELEN_PROPERTIES.items():
        child = el.find(key)
        if child is not None and child.text is not None:
            props[key] = float(child.text.split()[0])
        elif default is None:
            raise ValueError(f"muscle '{name}' in {path.name} has no <{key}> element; the file is incomplete.")
        else:
            props[key] = default
    return props


def read_hill_parameters(name, path=GAIT10DOF18MUSC, muscle_class="Millard2012EquilibriumMuscle"):
    """F_max [N], l_opt [m], l_slack [m], pennation [rad] of one muscle of an .osim file."""
    path = Path(path)
    elements = _muscle_elements(str(path.resolve()), muscle_class)
    if name not in elements:
        raise MuscleNotFoundError(f"muscle '{name}' is not a {muscle_class} in {path.name}; it has {sorted(elements)}.")
    out = {}
    for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle_at_optimal"):
        child = elements[name].find(key)
        if child is None or child.text is None:
            raise ValueError(f"muscle '{name}' in {path.name} has no <{key}>.")
        out[key] = float(child.text.split()[0])
    return out
