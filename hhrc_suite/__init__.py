"""hhrc_suite: human-human-robot collaboration environments and agents.

Importing the package registers:
- the gymnasium environments ``hhrc/BuildSymbolic-v0`` (and ``hhrc/Build-v0``
  once the physics body is available), and
- the robosuite environments ``HHRCHandover`` and ``HHRCBuild`` (robosuite has
  no entry points: its registry is filled by class creation, so the classes
  must be imported before ``robosuite.make``).
"""

__version__ = "0.1.0"

from hhrc_suite import registration as _registration  # noqa: E402

_registration.register_all()
