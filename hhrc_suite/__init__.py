"""hhrc_suite: human-human-robot collaboration environments and agents.

Importing the package imports no robosuite, mujoco, gymnasium or torch. It arranges that

- the gymnasium environments ``hhrc/BuildSymbolic-v0`` and ``hhrc/Build-v0``, and
- the robosuite environments ``HHRCHandover`` and ``HHRCBuild``

are registered as soon as gymnasium or robosuite is imported, before or after this package
(see :mod:`hhrc_suite.registration`).
"""

__version__ = "0.1.0"

from hhrc_suite.registration import register_all

register_all()
