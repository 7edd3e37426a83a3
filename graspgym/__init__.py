"""graspgym: grasp-quality measures of the paper *Graphical Representation of
Robot Grasping Quality Measures*, and a Gymnasium environment built on them.

Importing the package registers the environments (:data:`ENV_IDS`) with
Gymnasium; the statics modules themselves never import it.
"""

from . import forces, presets
from .envs import ENV_IDS, register_envs
from .forces import *  # noqa: F403 - the solver's API: forces.__all__
from .grasp import Contact, Grasp, grasp_matrix
from .objectives import OBJECTIVES, criterion_value

__version__ = "0.1.0"

__all__ = [
    "Contact",
    "Grasp",
    "grasp_matrix",
    "OBJECTIVES",
    "criterion_value",
    *forces.__all__,
    "presets",
    "ENV_IDS",
]

register_envs()
