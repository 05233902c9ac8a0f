"""Parameter checks shared by the muscle models: errors name the muscle and the field."""
from __future__ import annotations

import math
from dataclasses import fields

import numpy as np


class MuscleParameterError(ValueError):
    pass


def check_positive(names, field, values, unit=""):
    for name, v in zip(names, np.atleast_1d(values)):
        if not (np.isfinite(v) and v > 0):
            raise MuscleParameterError(
                f"muscle '{name}': {field} must be a positive number{(' [' + unit + ']') if unit else ''}, got {v}."
            )


def check_pennation(names, values):
    for name, v in zip(names, np.atleast_1d(values)):
        if not (np.isfinite(v) and 0 <= v < math.pi / 2):
            raise MuscleParameterError(
                f"muscle '{name}': pennation angle at optimal fibre length must lie in [0, pi/2) rad, got {v}."
            )


def broadcast_parameters(obj):
    """Turn every `np.ndarray` field of a frozen muscle dataclass into a float array, one per muscle."""
    n = len(obj.names)
    for f in fields(obj):
        if f.type == "np.ndarray":
            object.__setattr__(obj, f.name, np.broadcast_to(np.asarray(getattr(obj, f.name), float), (n,)).copy())


def check_hill_parameters(obj, lopt_label="l_opt", slack_label="l_slack"):
    """F_max, optimal fibre length and tendon slack length positive, named per muscle."""
    check_positive(obj.names, "max_isometric_force (F_max)", obj.max_isometric_force, "N")
    check_positive(obj.names, f"optimal_fiber_length ({lopt_label})", obj.optimal_fiber_length, "m")
    check_positive(obj.names, f"tendon_slack_length ({slack_label})", obj.tendon_slack_length, "m")
