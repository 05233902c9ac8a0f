"""Muscle library: contraction models, activation dynamics and their parameters.  Knows nothing of optimisation.

- :mod:`muscles.thelen2003` — Thelen 2003 exactly as OpenSim 4.x, plus a smooth collocation form
- :mod:`muscles.generic_hill` — generic Hill model with fibre damping (De Groote 2016 curves), Raasch 1997
- :mod:`muscles.van_soest` — van Soest & Bobbert 1993 with Hatze activation
- :mod:`muscles.activation` — first-order, Thelen, Hatze and no activation dynamics
- :mod:`muscles.opensim_model` — muscle parameters read from .osim files (no OpenSim needed)
"""
from .activation import FirstOrderActivation, HatzeActivation, NoActivationDynamics, ThelenActivation
from .generic_hill import GenericHillMuscles
from .opensim_model import MuscleNotFoundError, muscle_names
from .thelen2003 import ThelenMuscles, gait2392
from .validation import MuscleParameterError
from .van_soest import VanSoestMuscles

__all__ = ["FirstOrderActivation", "HatzeActivation", "NoActivationDynamics", "ThelenActivation",
           "GenericHillMuscles", "MuscleNotFoundError", "muscle_names", "ThelenMuscles", "gait2392",
           "MuscleParameterError", "VanSoestMuscles"]
