"""robosuite's ``GymWrapper`` with the env's own ``reward_range``.

``robosuite.wrappers.GymWrapper`` works on ``HHRCHandover`` and ``HHRCBuild`` as is, but it sets
its ``reward_range`` to ``(0, reward_scale)`` whatever the env pays; ``HHRCBuild``'s rewards (the
paper's Eq. (1)) are never positive. This subclass reports the env's range instead.
"""

from __future__ import annotations

from robosuite.wrappers import GymWrapper


class HHRCGymWrapper(GymWrapper):
    def __init__(self, env, keys=None, flatten_obs=True):
        super().__init__(env, keys=keys, flatten_obs=flatten_obs)
        self.reward_range = tuple(env.reward_range)
