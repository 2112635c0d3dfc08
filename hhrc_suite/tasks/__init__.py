"""The HHRC task family and the rules of the game (pure Python: no robosuite, no MuJoCo)."""

from hhrc_suite.tasks.distribution import SPLITS, TaskDistribution
from hhrc_suite.tasks.game import (
    DROPPED,
    MISPASSED,
    N_ACTIONS,
    PLACED,
    REFUSED,
    WAIT,
    Event,
    Game,
    IllegalActionError,
    is_generous,
)
from hhrc_suite.tasks.planner import ExactOraclePolicy, expected_optimal_return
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
    H2Traits,
    Need,
    Subgoal,
    TaskSpec,
    TaskSpecError,
)

__all__ = [
    "COLOR_NAMES", "DROPPED", "MISPASSED", "N_ACTIONS", "WAIT", "ExactOraclePolicy", "H2Traits",
    "expected_optimal_return", "MAX_BLOCKS_PER_COLOR", "MAX_COLORS", "MAX_NEEDS_PER_SUBGOAL", "MAX_SUBGOALS",
    "PLACED", "REFUSED", "SPLITS", "Event", "Game", "GameRngs", "H1Profile", "HeuristicPolicy",
    "IllegalActionError", "Need", "OraclePolicy", "RandomPolicy", "Subgoal", "TaskDistribution", "TaskSpec",
    "TaskSpecError", "baseline_policies", "is_generous", "make_rngs", "step_reward", "theoretical_max",
]
