"""The batched symbolic body: many tasks' episodes stepped at once in numpy.

It executes exactly the rules of `hhrc_suite.tasks.game` (a test holds them
together step by step), vectorised over slots: slot b plays `tasks[b]` with the
generators `make_rngs(seeds[b])`, so slot b reproduces a `BuildSymbolicEnv`
reset with seed `seeds[b]`. It needs generous tasks (`is_generous`), for which
h2's feasibility check never refuses a fitting block; every task of
`TaskDistribution` is generous.

There is no auto-reset: a slot whose episode ended ignores further actions,
returns reward 0, keeps its done flags and has an all-True action mask until
the next `reset()` (so every row of the mask has a legal action).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import DROPPED, PLACED, REFUSED, IllegalActionError, is_generous
from hhrc_suite.tasks.observation import (
    CANDIDATE_FIT,
    COUNT_SCALE,
    ELAPSED,
    FITS_STARTED,
    OPEN_ACCEPTING,
    REFUSED as REFUSED_COLORS,
    LAST_COLOR,
    LAST_OUTCOME,
    OBS_DIM,
    POOL,
    SLOT_FEATURES,
    SLOTS,
    TIME,
    candidate_fit,
    color_summaries,
    need_color_matrix,
)
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import COLOR_INDEX, COLOR_NAMES, MAX_COLORS, MAX_NEEDS_PER_SUBGOAL, MAX_SUBGOALS, TaskSpec


class BatchedBuildEnv:
    def __init__(
        self,
        tasks: Sequence[TaskSpec],
        seed: int = 0,
        seeds: Sequence[int] | None = None,
        distribution: TaskDistribution | None = None,
    ):
        if len(tasks) == 0:
            raise ValueError("tasks: need at least one task")
        self.n = len(tasks)
        self.obs_dim = OBS_DIM
        self.n_actions = MAX_COLORS
        self.distribution = distribution or TaskDistribution.default()
        self._rows = np.arange(self.n)
        self._seed_slots(seed, seeds)
        self.set_tasks(tasks)

    def _seed_slots(self, seed: int, seeds: Sequence[int] | None) -> None:
        if seeds is None:
            seeds = np.random.SeedSequence(seed).generate_state(self.n)
        if len(seeds) != self.n:
            raise ValueError(f"seeds: need one per task ({self.n}), got {len(seeds)}")
        self._rngs = [make_rngs(int(s)) for s in seeds]

    def set_tasks(self, tasks: Sequence[TaskSpec]) -> None:
        """Switch every slot to a new task (same batch size); takes effect at reset."""
        if len(tasks) != self.n:
            raise ValueError(f"tasks: the batch has {self.n} slots, got {len(tasks)} tasks")
        n, S, K, C = self.n, MAX_SUBGOALS, MAX_NEEDS_PER_SUBGOAL, MAX_COLORS
        self.tasks = list(tasks)
        self.need_colors = np.zeros((n, S, K, C), dtype=np.float32)
        self.need_count = np.zeros((n, S, K), dtype=np.int64)
        self.need_width = np.full((n, S, K), 99, dtype=np.int64)
        self.start_pool = np.zeros((n, C), dtype=np.int64)
        self.present = np.zeros((n, S), dtype=bool)
        self.size = np.ones((n, S), dtype=np.float32)  # 1 in empty slots avoids 0/0
        self.order = np.zeros((n, S), dtype=np.int64)
        self.n_sub = np.zeros(n, dtype=np.int64)
        self.horizon = np.zeros(n, dtype=np.int64)
        self.profile = np.zeros((n, 2), dtype=np.float64)
        for b, spec in enumerate(self.tasks):
            if not is_generous(spec):
                raise ValueError(
                    f"tasks[{b}] ({spec.name}): the batched body needs generous tasks "
                    "(each color at least as many blocks as the needs accepting it ask for); "
                    "play this one in BuildSymbolicEnv"
                )
            self.need_colors[b] = need_color_matrix(spec)
            for s, sg in enumerate(spec.subgoals):
                self.present[b, s] = True
                self.size[b, s] = sg.size
                for k, nd in enumerate(sg.needs):
                    self.need_count[b, s, k] = nd.count
                    self.need_width[b, s, k] = len(nd.colors)
            for color, count in spec.blocks.items():
                self.start_pool[b, COLOR_INDEX[color]] = count
            order = spec.order_indices
            self.order[b, : len(order)] = order
            self.n_sub[b] = len(order)
            self.horizon[b] = spec.horizon
            profile = spec.h1 or self.distribution.sample_profile(self._rngs[b].task, spec.meta.get("split", "train"))
            self.profile[b] = (profile.drop_repeat, profile.drop_switch)
        self.max_horizon = int(self.horizon.max())
        self._need_colors_bool = self.need_colors > 0
        self._started = False

    # ---- episodes -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None):
        if seed is not None:
            self._seed_slots(seed, None)
        n = self.n
        self.pool = self.start_pool.copy()
        self.remaining = self.need_count.copy()
        self.done = np.zeros((n, MAX_SUBGOALS), dtype=bool)
        self.position = np.zeros(n, dtype=np.int64)
        self.k_start = np.zeros(n, dtype=np.int64)
        self.t = np.zeros(n, dtype=np.int64)
        self.last_color = np.full(n, humans.NO_COLOR, dtype=np.int64)
        self.last_outcome = np.zeros(n, dtype=np.int64)
        self.refused = np.zeros((n, MAX_COLORS), dtype=bool)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.uniforms = np.ones((n, self.max_horizon), dtype=np.float64)
        for b in range(n):
            h = int(self.horizon[b])
            self.uniforms[b, :h] = humans.draw_episode_uniforms(self._rngs[b].humans, h)
        self._started = True
        self._obs = self.observe()
        return self._obs.copy(), self.action_mask()

    def action_mask(self) -> np.ndarray:
        """Legal colors; a slot whose episode ended ignores actions, so all are allowed there."""
        return (self.pool > 0) | (self.terminated | self.truncated)[:, None]

    def step(self, actions: np.ndarray):
        if not self._started:
            raise RuntimeError("step: call reset() first")
        act = np.asarray(actions, dtype=np.int64).reshape(self.n)
        rows = self._rows
        active = ~(self.terminated | self.truncated)
        safe_act = np.clip(act, 0, MAX_COLORS - 1)
        illegal = active & ((act < 0) | (act >= MAX_COLORS) | (self.pool[rows, safe_act] <= 0))
        if illegal.any():
            b = int(np.flatnonzero(illegal)[0])
            legal = [COLOR_NAMES[c] for c in np.flatnonzero(self.pool[b] > 0)]
            raise IllegalActionError(f"actions[{b}]: color {int(act[b])} is not on the robot's side (legal: {legal})")
        act = safe_act
        self.t += active
        reward = np.where(active, -(self.t - self.k_start) / (self.position + 1.0), 0.0)
        u = self.uniforms[rows, np.maximum(self.t - 1, 0)]
        switched = (self.last_color >= 0) & (act != self.last_color)
        p_drop = np.where(switched, self.profile[:, 1], self.profile[:, 0])
        drop = active & (u < p_drop)
        cur = self.order[rows, np.minimum(self.position, MAX_SUBGOALS - 1)]
        rem_cur = self.remaining[rows, cur]  # (n, K)
        ok = (rem_cur > 0) & self._need_colors_bool[rows, cur, :, act]
        need = np.argmin(np.where(ok, self.need_width[rows, cur], 99), axis=1)  # most constrained, first
        place = active & ~drop & ok.any(axis=1)
        refuse = active & ~drop & ~place
        pr = rows[place]
        self.pool[pr, act[place]] -= 1
        self.remaining[pr, cur[place], need[place]] -= 1
        completed = place & (self.remaining[rows, cur].sum(axis=1) == 0)
        cr = rows[completed]
        self.done[cr, cur[completed]] = True
        self.position += completed
        self.k_start = np.where(completed, self.t, self.k_start)
        self.refused[rows[refuse], act[refuse]] = True
        self.refused[completed] = False
        self.last_color = np.where(active, act, self.last_color)
        outcome = np.select([place, refuse, drop], [PLACED, REFUSED, DROPPED], 0)
        self.last_outcome = np.where(active, outcome, self.last_outcome)
        self.terminated |= active & (self.position >= self.n_sub)
        self.truncated |= active & ~self.terminated & (self.t >= self.horizon)
        self._update_observation(active, act, outcome, rows[place], act[place], cur[place], completed[place], refuse)
        return self._obs.copy(), reward.astype(np.float32), self.terminated.copy(), self.truncated.copy(), self.action_mask()

    def _update_observation(self, active, act, outcome, pr, pa, pslot, pcompleted, refuse) -> None:
        """Bring `self._obs` up to date by touching only what this step changed (== `observe()`)."""
        obs, rows = self._obs, self._rows
        ar = rows[active]
        obs[ar, LAST_COLOR.start : LAST_OUTCOME.stop] = 0.0
        obs[ar, LAST_COLOR.start + act[active]] = 1.0
        obs[ar, LAST_OUTCOME.start + outcome[active] - 1] = 1.0
        h = self.horizon.astype(np.float32)
        obs[:, TIME] = self.t.astype(np.float32) / h
        obs[:, ELAPSED] = (self.t - self.k_start).astype(np.float32) / h
        obs[rows[refuse], REFUSED_COLORS.start + act[refuse]] = 1.0
        if len(pr):
            self._update_placed(pr, pa, pslot, pcompleted)
        changed = refuse.copy()  # rows whose refusal flags or sub-goal table changed
        changed[pr] = True
        if changed.any():
            obs[changed, CANDIDATE_FIT] = candidate_fit(obs[changed])

    def _update_placed(self, pr, pa, pslot, pcompleted) -> None:
        """The entries a placement changes: pool, the slot's table row, the color summaries."""
        obs = self._obs
        scale = np.float32(COUNT_SCALE)
        obs[pr, POOL.start + pa] = self.pool[pr, pa] / scale
        base = SLOTS.start + pslot * SLOT_FEATURES
        open_total = self.remaining[pr, pslot].sum(axis=1)
        size = self.size[pr, pslot]
        obs[pr, base + 1] = self.done[pr, pslot]
        obs[pr, base + 2] = (size - open_total.astype(np.float32)) / size
        obs[pr, base + 3] = open_total / scale
        cols = base[:, None] + 4 + np.arange(MAX_COLORS)
        old_accepts = obs[pr[:, None], cols] > 0
        accept = np.einsum("pk,pkc->pc", self.remaining[pr, pslot].astype(np.float32), self.need_colors[pr, pslot])
        obs[pr[:, None], cols] = accept / scale
        closed = old_accepts & ~(accept > 0)  # colors this slot stopped accepting
        obs[pr, OPEN_ACCEPTING.start:OPEN_ACCEPTING.stop] -= closed / np.float32(MAX_SUBGOALS)
        obs[pr, FITS_STARTED.start:FITS_STARTED.stop] = (accept > 0) & ~pcompleted[:, None]
        done_rows = pr[pcompleted]
        obs[done_rows, REFUSED_COLORS.start:REFUSED_COLORS.stop] = 0.0

    def observe(self) -> np.ndarray:
        n = self.n
        obs = np.zeros((n, OBS_DIM), dtype=np.float32)
        obs[:, POOL] = self.pool / np.float32(COUNT_SCALE)
        slots = obs[:, SLOTS].reshape(n, MAX_SUBGOALS, SLOT_FEATURES)
        open_total = self.remaining.sum(axis=2)
        slots[:, :, 0] = self.present
        slots[:, :, 1] = self.done
        slots[:, :, 2] = np.where(self.present, (self.size - open_total.astype(np.float32)) / self.size, 0.0)
        slots[:, :, 3] = open_total / np.float32(COUNT_SCALE)
        accept = np.einsum("nsk,nskc->nsc", self.remaining.astype(np.float32), self.need_colors)
        slots[:, :, 4:] = accept / np.float32(COUNT_SCALE)
        obs[:, SLOTS] = slots.reshape(n, -1)
        seen = self.last_color >= 0
        rows = self._rows[seen]
        obs[rows, LAST_COLOR.start + self.last_color[seen]] = 1.0
        obs[rows, LAST_OUTCOME.start + self.last_outcome[seen] - 1] = 1.0
        h = self.horizon.astype(np.float32)
        obs[:, TIME] = self.t.astype(np.float32) / h
        obs[:, ELAPSED] = (self.t - self.k_start).astype(np.float32) / h
        color_summaries(obs)
        obs[:, REFUSED_COLORS] = self.refused
        obs[:, CANDIDATE_FIT] = candidate_fit(obs)
        return obs
