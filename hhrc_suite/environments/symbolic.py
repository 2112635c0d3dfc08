"""`hhrc/BuildSymbolic-v0`: the rules alone, as a gymnasium environment.

Action: a color index (`hhrc_suite.tasks.COLOR_NAMES`), "hand over a block of
this color", or `WAIT` (id 8, after the colors): hand nothing over for a step, so h1
rests (see `tasks/humans.py`). `info["action_mask"]` marks the colors with a block on
the robot's side, and WAIT (always legal). An action outside the mask is refused: with `strict=True` it raises
`IllegalActionError` (a ValueError) naming the color and the legal ones; by
default (`strict=False`, what gymnasium's checker and random exploration
expect) no block moves, the step still costs time under Eq. (1), and
`info["illegal_action"]` is True. The action is never silently replaced.
Observation: `hhrc_suite.tasks.observation` (fixed size, hidden part left out),
padded to `max_subgoals` sub-goal slots (default 4; up to 8 for larger tasks).
Reward: the paper's Eq. (1). `terminated` when h2 finished every sub-goal,
`truncated` at the task's horizon.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import N_ACTIONS, OUTCOME_NAMES, WAIT, Game
from hhrc_suite.tasks.observation import ObservationTracker, ObsLayout, layout_for
from hhrc_suite.tasks.reward import theoretical_max
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import COLOR_NAMES, MAX_COLORS, TaskSpec
from hhrc_suite.tasks.truncation import game_truncation_charge

OBS_HIGH = 2.0  # open counts of a sub-goal can reach 2 x MAX_BLOCKS_PER_COLOR / 8


def as_spec(task: TaskSpec | str | Path) -> TaskSpec:
    """A `TaskSpec` from a spec, a JSON file path, or a name in the built-in library."""
    if isinstance(task, TaskSpec):
        return task
    if isinstance(task, (str, Path)):
        path = Path(task)
        if not path.exists():
            library = Path(__file__).resolve().parent.parent / "tasks" / "library" / f"{task}.json"
            if library.exists():
                path = library
        return TaskSpec.from_file(path)
    raise TypeError(f"task: expected a TaskSpec or a path, got {type(task).__name__}")


class BuildSymbolicEnv(gym.Env):
    metadata = {"render_modes": ["ansi"], "render_fps": 1}

    def __init__(
        self,
        task: TaskSpec | str | Path | None = None,
        distribution: TaskDistribution | None = None,
        split: str = "train",
        render_mode: str | None = None,
        strict: bool = False,
        max_subgoals: int | None = None,
    ):
        self.strict = strict
        spec = as_spec(task) if task is not None else None
        n_sub = max_subgoals or max(4, len(spec.subgoals) if spec is not None else 0)
        self.layout = ObsLayout(n_sub)
        self.distribution = distribution or TaskDistribution.default()
        self.split = split
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0.0, OBS_HIGH, shape=(self.layout.OBS_DIM,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self._rngs = make_rngs(None)
        self._numbers: humans.EpisodeNumbers | None = None  # the humans' numbers of the coming episodes
        self._fixed_task = task is not None
        self._spec: TaskSpec | None = spec
        self._profile = None
        self.game: Game | None = None
        self._max_of: TaskSpec | None = None  # the spec self._theoretical_max belongs to

    # ---- tasks (Meta-World style) ---------------------------------------------------------
    def set_task(self, task: TaskSpec | str | Path) -> None:
        """Play `task` from the next reset on; nothing else changes."""
        spec = as_spec(task)
        layout_for(spec, self.layout)  # raises if the spaces cannot hold its sub-goals
        self._spec = spec
        self._fixed_task = True
        self._profile = None

    @property
    def task(self) -> TaskSpec | None:
        return self._spec

    def _ensure_task(self) -> None:
        if not self._fixed_task:
            self._spec = self.distribution.sample(self._rngs.task, self.split)
            self._profile = None
        if self._profile is None:
            # A spec without h1 gets one profile, kept until the task changes.
            self._profile = self._spec.h1 or self.distribution.sample_profile(self._rngs.task, self.split)

    # ---- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._rngs = make_rngs(seed)
            self._profile = None  # a spec without h1 draws its profile anew from the reseeded generator
        if options and "task" in options:
            self.set_task(options["task"])
        self._ensure_task()
        spec = self._spec
        numbers = getattr(self, "_numbers", None)  # absent in an env pickled before it existed
        if numbers is None or numbers.rng is not self._rngs.humans:  # a new (or reseeded) humans' generator
            numbers = self._numbers = humans.EpisodeNumbers(self._rngs.humans)
        uniforms, extra = numbers.take(spec.horizon)  # draw_episode_uniforms's numbers, in blocks
        self.game = Game(spec, self._profile, uniforms, extra=extra)
        self._tracker = ObservationTracker(self.game, self.layout)
        self._return = 0.0
        if self._max_of is not spec:  # a fixed task keeps its value over resets
            self._theoretical_max, self._max_of = theoretical_max(spec), spec
        return self._tracker.obs.copy(), self._info(None)

    def step(self, action):
        """A template step: `_play` carries the action out, the rules score it; a body extends the hooks."""
        game = self.game
        if game is None:
            raise RuntimeError("step: call reset() first")
        action = int(action)
        illegal = not (action == WAIT or (0 <= action < MAX_COLORS and game.pool[action] > 0))
        reward, event = self._play(action, illegal)
        cut_short = self._cut_short()
        terminated = game.finished
        truncated = not terminated and (game.t >= self._spec.horizon or cut_short)
        charge = 0.0
        if truncated:  # failures never pay (tasks/truncation.py): 0 at the horizon, the rule shared by every body
            charge = game_truncation_charge(game)
            reward += charge
        self._return += reward
        info = self._info(event)
        info["illegal_action"] = illegal
        self._add_step_info(info, charge)
        return self._tracker.update(event), reward, terminated, truncated, info

    def _play(self, action: int, illegal: bool):
        """Carry the action out and return the game's (reward, event); a non-strict illegal action only costs time."""
        if illegal and not self.strict:
            return self.game.idle(action)
        return self.game.step(action)

    def _cut_short(self) -> bool:
        """Whether the body ended the episode before the rules did (never, in the symbolic body)."""
        return False

    def _add_step_info(self, info: dict, truncation_charge: float) -> None:
        """What a body reports about a step beyond the rules' info (nothing, in the symbolic body)."""

    def _info(self, event) -> dict:
        game = self.game
        info = {"action_mask": game.legal_mask(), "task": self._spec.name, "t": game.t,
                "subgoals_done": int(game.position), "episode_return": self._return,
                "theoretical_max": self._theoretical_max}
        if event is not None:
            info["outcome"], info["event"] = OUTCOME_NAMES[event.outcome], event
        return info

    def action_masks(self) -> np.ndarray:
        """The legal actions (the name sb3-contrib's MaskablePPO looks for)."""
        return self.game.legal_mask()

    def render(self):
        if self.render_mode != "ansi" or self.game is None:
            return None
        g = self.game
        pool = ", ".join(f"{COLOR_NAMES[c]}:{n}" for c, n in enumerate(g.pool) if n)
        status = " ".join(
            f"{sg.name}[{'done' if g.done[s] else sum(g.remaining[s])}]" for s, sg in enumerate(self._spec.subgoals)
        )
        return f"t={g.t} robot side: {pool} | {status}"
