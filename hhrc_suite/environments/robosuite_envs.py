"""The robosuite environments of hhrc_suite.

Importing this module defines, and so registers with robosuite (its ``EnvMeta`` registers every
``MujocoEnv`` subclass by class name), ``HHRCHandover`` and ``HHRCBuild``. ``import hhrc_suite``
arranges that it is imported as soon as robosuite is (:mod:`hhrc_suite.registration`).

Where things live: the shared base class in :mod:`~hhrc_suite.environments.base`, the scene in
:mod:`hhrc_suite.models.scene`, the tasks in :mod:`~hhrc_suite.environments.handover_env` and
:mod:`~hhrc_suite.environments.build_physics`. The names below are kept importable from here.
"""

from hhrc_suite.environments.base import HHRCEnv, override_simulation_timestep
from hhrc_suite.environments.build_physics import HHRCBuild
from hhrc_suite.environments.handover_env import HHRCHandover
from hhrc_suite.models.blocks import UPRIGHT_TOL, block_is_upright
from hhrc_suite.models.scene import HHRCScene

__all__ = ["HHRCEnv", "HHRCBuild", "HHRCHandover", "HHRCScene", "UPRIGHT_TOL", "block_is_upright",
           "override_simulation_timestep"]
