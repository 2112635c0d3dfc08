"""What a primitive returns: a named reason and a :class:`PrimitiveResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

OK = "ok"
TIMEOUT = "timeout"
GRASP_FAILED = "grasp_failed"  # the gripper closed on nothing (or cannot hold the object: see info["why"])
GRASP_SLIPPED = "grasp_slipped"  # the object left the gripper while carried, still near it
BLOCKED = "blocked"  # a contact (or a joint limit) cancels the arm's motion: no progress toward the target
BLOCK_DROPPED = "block_dropped"  # the object fell (while carried, or off the target after release)
NOT_UPRIGHT = "not_upright"  # released object is tilted
UNSTABLE = "unstable"  # the simulation blew up (non-finite state)
REASONS = (OK, TIMEOUT, GRASP_FAILED, GRASP_SLIPPED, BLOCKED, BLOCK_DROPPED, NOT_UPRIGHT, UNSTABLE)

OnStep = Optional[Callable[[dict], None]]


@dataclass
class PrimitiveResult:
    """Outcome of one primitive.

    success: the primitive reached its goal; steps: control steps it used (env.step calls);
    reason: one of ``REASONS``; pos_error: final end-effector (or object) position error in m;
    obs: the last observation; info: extra per-primitive data (``phase_steps``; for ``blocked``
    the ``contacts`` that stopped it; for a refused grasp ``why``).
    """

    success: bool
    steps: int
    reason: str
    pos_error: float = float("nan")
    obs: Optional[dict] = field(default=None, repr=False)
    info: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.success
