"""Parameter checks shared by the muscle models: errors name the muscle and the field."""
from __future__ import annotations

import math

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
