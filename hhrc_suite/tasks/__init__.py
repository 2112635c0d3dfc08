"""The HHRC task family and the rules of the game (pure Python: no robosuite, no MuJoCo)."""

from hhrc_suite.tasks.distribution import SPLITS, TaskDistribution
from hhrc_suite.tasks.game import DROPPED, PLACED, REFUSED, Event, Game, IllegalActionError, is_generous
from hhrc_suite.tasks.policies import HeuristicPolicy, OraclePolicy, RandomPolicy, baseline_policies
from hhrc_suite.tasks.reward import step_reward, theoretical_max
from hhrc_suite.tasks.rng import GameRngs, make_rngs
from hhrc_suite.tasks.spec import (
    COLOR_NAMES,
    MAX_BLOCKS_PER_COLOR,
    MAX_COLORS,
    MAX_NEEDS_PER_SUBGOAL,
    MAX_SUBGOALS,
    H1Profile,
    Need,
    Subgoal,
    TaskSpec,
    TaskSpecError,
)

__all__ = [
    "COLOR_NAMES", "DROPPED", "MAX_BLOCKS_PER_COLOR", "MAX_COLORS", "MAX_NEEDS_PER_SUBGOAL", "MAX_SUBGOALS",
    "PLACED", "REFUSED", "SPLITS", "Event", "Game", "GameRngs", "H1Profile", "HeuristicPolicy",
    "IllegalActionError", "Need", "OraclePolicy", "RandomPolicy", "Subgoal", "TaskDistribution", "TaskSpec",
    "TaskSpecError", "baseline_policies", "is_generous", "make_rngs", "step_reward", "theoretical_max",
]
