"""The batched symbolic body: many tasks' episodes stepped at once in numpy.

It executes exactly the rules of `hhrc_suite.tasks.game` (a test holds them
together step by step), vectorised over slots: slot b plays `tasks[b]` with the
generators `make_rngs(seeds[b])`, so slot b reproduces a `BuildSymbolicEnv`
reset with seed `seeds[b]`. It needs generous tasks (`is_generous`), for which
h2's feasibility check never refuses a fitting block; every task of
`TaskDistribution` is generous.

It plays every human of `tasks/humans.py` (drops, mis-passes, hesitations with fatigue and
the WAIT action, h2's order coin and dislikes), drawing exactly the numbers the Game draws.

There is no auto-reset: a slot whose episode ended ignores further actions,
returns reward 0, keeps its done flags and has an all-True action mask until
the next `reset()` (so every row of the mask has a legal action).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import DROPPED, MISPASSED, N_ACTIONS, PLACED, REFUSED, WAIT, IllegalActionError, is_generous
from hhrc_suite.tasks.observation import (
    COUNT_SCALE, SLOT_FEATURES, ObsLayout, candidate_fit, color_summaries, need_color_matrix,
)
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import COLOR_INDEX, COLOR_NAMES, MAX_COLORS, MAX_NEEDS_PER_SUBGOAL, TaskSpec
from hhrc_suite.tasks.truncation import truncation_charge



def _logits(p: np.ndarray) -> np.ndarray:
    """logit(p), with -inf where p == 0 (so sigmoid(-inf + x) = 0: the mistake is off)."""
    with np.errstate(divide="ignore"):
        return np.log(p) - np.log1p(-p)


NUMBERS_AHEAD = 16  # episodes of the humans' numbers drawn per slot at once


def _sigmoid(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-x))


def pick(a: np.ndarray, col: np.ndarray) -> np.ndarray:
    """a[arange(n), col] for a (n, m, ...) C-contiguous, col in [0, m): one flat take, a few times faster than
    numpy's two-index gather over thousands of slots."""
    n, m = a.shape[:2]
    return a.reshape(n * m, *a.shape[2:]).take(np.arange(0, n * m, m) + col, axis=0)


class BatchedBuildEnv:
    def __init__(
        self,
        tasks: Sequence[TaskSpec],
        seed: int = 0,
        seeds: Sequence[int] | None = None,
        distribution: TaskDistribution | None = None,
        max_subgoals: int | None = None,
    ):
        if len(tasks) == 0:
            raise ValueError("tasks: need at least one task")
        self.n = len(tasks)
        self.layout = ObsLayout(max_subgoals or max(4, max(len(t.subgoals) for t in tasks)))
        self.obs_dim = self.layout.OBS_DIM
        self.n_actions = N_ACTIONS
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
        self._numbers = None  # per slot, the humans' numbers drawn ahead (see _episode_uniforms)
        self._numbers_at = np.zeros(self.n, dtype=np.int64)

    def set_tasks(self, tasks: Sequence[TaskSpec]) -> None:
        """Switch every slot to a new task (same batch size); takes effect at reset."""
        if len(tasks) != self.n:
            raise ValueError(f"tasks: the batch has {self.n} slots, got {len(tasks)} tasks")
        n, S, K, C = self.n, self.layout.MAX_SUBGOALS, MAX_NEEDS_PER_SUBGOAL, MAX_COLORS
        for b, spec in enumerate(tasks):
            if len(spec.subgoals) > S:
                raise ValueError(f"tasks[{b}] ({spec.name}): {len(spec.subgoals)} sub-goals; the batch holds {S}")
        self.tasks = list(tasks)
        self.need_colors = np.zeros((n, S, K, C), dtype=np.float32)
        self.need_count = np.zeros((n, S, K), dtype=np.int64)
        self.need_width = np.full((n, S, K), 99, dtype=np.int64)
        self.start_pool = np.zeros((n, C), dtype=np.int64)
        self.present = np.zeros((n, S), dtype=bool)
        self.size = np.ones((n, S), dtype=np.float32)  # 1 in empty slots avoids 0/0
        self.orders = np.zeros((n, 2, S), dtype=np.int64)  # h2's order and alternative order
        self.loyalty = np.ones(n)
        self.dislike = np.zeros((n, C))
        self.legacy = np.ones(n, dtype=bool)
        self.n_sub = np.zeros(n, dtype=np.int64)
        self.horizon = np.zeros(n, dtype=np.int64)
        self.profile = np.zeros((n, 2), dtype=np.float64)  # drop_repeat, drop_switch
        self.mis_logit, self.hes_logit = np.zeros(n), np.zeros(n)
        self.confusion, self.fatigue_rate = np.zeros(n), np.zeros(n)
        for b, spec in enumerate(self.tasks):
            if not is_generous(spec):
                raise ValueError(
                    f"tasks[{b}] ({spec.name}): the batched body needs generous tasks "
                    "(each color at least as many blocks as the needs accepting it ask for); "
                    "play this one in BuildSymbolicEnv"
                )
            self.need_colors[b] = need_color_matrix(spec, self.layout)
            for s, sg in enumerate(spec.subgoals):
                self.present[b, s] = True
                self.size[b, s] = sg.size
                for k, nd in enumerate(sg.needs):
                    self.need_count[b, s, k] = nd.count
                    self.need_width[b, s, k] = len(nd.colors)
            for color, count in spec.blocks.items():
                self.start_pool[b, COLOR_INDEX[color]] = count
            order = spec.order_indices
            self.orders[b, :, : len(order)] = order
            self.n_sub[b] = len(order)
            self.horizon[b] = spec.horizon
            profile = spec.h1 or self.distribution.sample_profile(self._rngs[b].task, spec.meta.get("split", "train"))
            self._set_humans(b, spec, profile)
        self.mis_logit, self.hes_logit = _logits(self.mis_logit), _logits(self.hes_logit)
        # rate tables, so a step gathers instead of exponentiating: by colors in play, by fatigue
        self.p_mis = _sigmoid(self.mis_logit[:, None] + self.confusion[:, None] * (np.arange(MAX_COLORS + 1) - 1.0))
        self.p_hes = _sigmoid(self.hes_logit[:, None] + self.fatigue_rate[:, None] * np.arange(humans.FATIGUE_CAP + 1))
        self.max_horizon = int(self.horizon.max())
        # per need, its colors as bits (bit c: color c), so a step tests a color with a shift, not a 4-d gather
        self._need_bits = (self.need_colors > 0).astype(np.int64) @ (np.int64(1) << np.arange(C, dtype=np.int64))
        self._started = False

    def _set_humans(self, b: int, spec: TaskSpec, profile) -> None:
        self.profile[b] = (profile.drop_repeat, profile.drop_switch)
        self.mis_logit[b], self.hes_logit[b] = profile.mispass, profile.hesitate  # logits taken after the loop
        self.confusion[b], self.fatigue_rate[b] = profile.confusion, profile.fatigue
        self.legacy[b] = profile.is_legacy and spec.h2 is None
        if spec.h2 is not None:
            index = spec.subgoal_index
            self.orders[b, 1, : len(spec.order)] = [index[name] for name in spec.h2.alt_order]
            self.loyalty[b] = spec.h2.loyalty
            for c in spec.h2.disliked:
                self.dislike[b, COLOR_INDEX[c]] = spec.h2.pickiness

    # ---- episodes -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None):
        if seed is not None:
            self._seed_slots(seed, None)
        n = self.n
        self.pool = self.start_pool.copy()
        self.remaining = self.need_count.copy()
        self.done = np.zeros((n, self.layout.MAX_SUBGOALS), dtype=bool)
        self.position = np.zeros(n, dtype=np.int64)
        self.k_start = np.zeros(n, dtype=np.int64)
        self.t = np.zeros(n, dtype=np.int64)
        self.last_color = np.full(n, humans.NO_COLOR, dtype=np.int64)
        self.last_outcome = np.zeros(n, dtype=np.int64)
        self.last_hesitated = np.zeros(n, dtype=bool)
        self.fatigue = np.zeros(n, dtype=np.int64)
        self.refused = np.zeros((n, MAX_COLORS), dtype=bool)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.uniforms = self._episode_uniforms()
        # step-major copies, (H, n) and (H, n, 4): the slots of a step read neighbouring numbers (their steps are
        # close), where slot-major rows put each slot's number on its own cache line
        self._u_by_step = np.ascontiguousarray(self.uniforms.T)
        if self.legacy.all():
            self._extra_by_step = np.ones((self.max_horizon, n, 4))
        else:  # a function of each step's number, so padding steps do no harm; one gather a step
            self._extra_by_step = humans.extra_uniforms(self._u_by_step[..., None])[..., 0]
        self.extra = self._extra_by_step.transpose(1, 2, 0)  # (n, 4, H): humans.extra_uniforms rows
        self._in_play = (self.pool > 0).sum(axis=1)  # colors with a block on the robot's side (h1's mis-pass rate)
        alt = self.extra[:, humans.ORDER_COIN, 0] >= self.loyalty
        self.order = self.orders[self._rows, alt.astype(np.int64)]
        self._started = True
        self._obs = self.observe()
        return self._obs.copy(), self.action_mask()

    def _episode_uniforms(self) -> np.ndarray:
        """(n, max_horizon): each slot's `draw_episode_uniforms(rng, horizon)`, padded with 1.

        A slot's generator is drawn several episodes ahead in one call (rng.random(a) then
        rng.random(b) give the numbers of rng.random(a + b)), so a reset makes no per-slot numpy call
        until a slot's numbers run out."""
        H, h = self.max_horizon, self.horizon.astype(np.int64)
        width = NUMBERS_AHEAD * H
        if self._numbers is None or self._numbers.shape[1] < H:
            self._refill(range(self.n), width)
        else:
            self._refill(np.nonzero(self._numbers_at + h > self._numbers.shape[1])[0], self._numbers.shape[1])
        cols = np.arange(H)
        idx = np.minimum(self._numbers_at[:, None] + cols, self._numbers.shape[1] - 1)
        u = np.take_along_axis(self._numbers, idx, axis=1)
        u[cols >= h[:, None]] = 1.0
        self._numbers_at += h
        return u

    def _refill(self, slots, width: int) -> None:
        """Slots' unused numbers moved to the front, the rest of `width` drawn fresh."""
        old, at = self._numbers, self._numbers_at
        if old is None or old.shape[1] != width:
            self._numbers = np.empty((self.n, width))
        for b in slots:
            tail = old[b, at[b]:] if old is not None else np.empty(0)
            self._numbers[b] = np.concatenate([tail, self._rngs[b].humans.random(width - len(tail))])
            self._numbers_at[b] = 0

    def action_mask(self) -> np.ndarray:
        """Legal colors; a slot whose episode ended ignores actions, so all are allowed there."""
        mask = np.ones((self.n, N_ACTIONS), dtype=bool)
        mask[:, :MAX_COLORS] = (self.pool > 0) | (self.terminated | self.truncated)[:, None]
        return mask

    def step(self, actions: np.ndarray):
        if not self._started:
            raise RuntimeError("step: call reset() first")
        act = np.asarray(actions, dtype=np.int64).reshape(self.n)
        rows = self._rows
        active = ~(self.terminated | self.truncated)
        wait = active & (act == WAIT)
        safe_act = np.clip(act, 0, MAX_COLORS - 1)
        illegal = active & ~wait & ((act < 0) | (act >= MAX_COLORS) | (pick(self.pool, safe_act) <= 0))
        if illegal.any():
            b = int(np.flatnonzero(illegal)[0])
            legal = [COLOR_NAMES[c] for c in np.flatnonzero(self.pool[b] > 0)] + ["wait"]
            raise IllegalActionError(f"actions[{b}]: color {int(act[b])} is not on the robot's side (legal: {legal})")
        act = safe_act
        hand = active & ~wait
        t0 = self.t
        col = np.minimum(t0, self.max_horizon - 1)
        drop, mis, hes, dislike_u = self._h1_decisions(act, hand, col)
        steps = np.minimum(np.where(mis | hes, 2, 1), self.horizon - t0) * active
        # Eq. (1) summed over the handover's steps: -(n (t0 - k) + n (n + 1) / 2) / i
        reward = np.where(active, -(steps * (t0 - self.k_start) + steps * (steps + 1) // 2) / (self.position + 1.0),
                          0.0)
        self.t = t0 + steps
        cur = pick(self.order, np.minimum(self.position, self.layout.MAX_SUBGOALS - 1))
        rem_cur = pick(self.remaining, cur)  # (n, K)
        ok = (rem_cur > 0) & ((pick(self._need_bits, cur) >> act[:, None]) & 1).astype(bool)
        need = np.argmin(np.where(ok, pick(self.need_width, cur), 99), axis=1)  # most constrained, first
        to_h2 = hand & ~drop & ~mis
        fits = ok.any(axis=1)
        place = to_h2 & fits & ~(dislike_u < pick(self.dislike, act))
        refuse = to_h2 & ~place
        open_cur = rem_cur.sum(axis=1)
        # a refusal changes the candidates only while h2's current sub-goal has no block yet (observation.py)
        refuse_unseen = refuse & (open_cur >= pick(self.size, cur))
        pr, pa = rows[place], act[place]
        self.pool[pr, pa] -= 1
        self._in_play[pr[self.pool[pr, pa] == 0]] -= 1
        self.remaining[pr, cur[place], need[place]] -= 1
        completed = place & (open_cur == 1)  # its last open block placed
        cr = rows[completed]
        self.done[cr, cur[completed]] = True
        self.position += completed
        self.k_start = np.where(completed, self.t, self.k_start)
        self.refused[rows[refuse], act[refuse]] = True
        self.refused[completed] = False
        self.fatigue = np.where(wait, 0, np.where(hand, np.minimum(self.fatigue + 1, humans.FATIGUE_CAP), self.fatigue))
        self.last_color = np.where(hand, act, self.last_color)
        outcome = place * PLACED + refuse * REFUSED + drop * DROPPED + mis * MISPASSED  # exclusive; 0: none
        self.last_outcome = np.where(hand, outcome, self.last_outcome)
        self.last_hesitated = np.where(hand, hes, self.last_hesitated)
        self.terminated |= active & (self.position >= self.n_sub)
        cut = active & ~self.terminated & (self.t >= self.horizon)
        self.truncated |= cut
        # failures never pay (tasks/truncation.py): the shared rule, 0 at the horizon
        reward = reward + np.where(cut, truncation_charge(self.t, self.k_start, self.position, self.horizon), 0.0)
        self._update_observation(hand, act, outcome, rows[place], act[place], cur[place], completed[place], refuse,
                                 refuse_unseen | completed)
        return (self._obs.copy(), reward.astype(np.float32), self.terminated.copy(), self.truncated.copy(),
                self.action_mask())

    def _h1_decisions(self, act, hand, col):
        """h1's drop, mis-pass and hesitation tests (humans.py) and the dislike numbers, per slot."""
        at = col * self.n + self._rows  # (step, slot) in the step-major copies
        u = self._u_by_step.take(at)
        switched = (self.last_color >= 0) & (act != self.last_color)
        p_drop = np.where(switched, self.profile[:, 1], self.profile[:, 0])
        drop = hand & (u < p_drop)
        if self.legacy.all():  # no new mistakes anywhere: skip their numbers
            never = np.zeros(self.n, dtype=bool)
            return drop, never, never, np.ones(self.n)
        x = self._extra_by_step.reshape(-1, 4).take(at, axis=0)  # (n, 4): self.extra[rows, :, col]
        mis = hand & ~drop & (x[:, humans.MISPASS_U] < pick(self.p_mis, self._in_play))
        hes = hand & ~drop & ~mis & (x[:, humans.HESITATE_U] < pick(self.p_hes, self.fatigue))
        return drop, mis, hes, x[:, humans.DISLIKE_U]

    def _update_observation(self, hand, act, outcome, pr, pa, pslot, pcompleted, refuse, recount) -> None:
        """Bring `self._obs` up to date by touching only what this step changed (== `observe()`).

        CANDIDATE_FIT: a placement that leaves its sub-goal open makes that sub-goal the one candidate (its
        row is FITS_STARTED's); `recount` rows (a finished sub-goal, or a refusal while none is started) are
        recomputed; on every other row the candidates did not change."""
        obs, rows, L = self._obs, self._rows, self.layout
        flat, D = obs.reshape(-1), L.OBS_DIM  # single entries written through flat indices (row * D + column)
        ar = rows[hand]
        if len(ar):
            obs[ar, L.LAST_COLOR.start : L.LAST_OUTCOME.stop] = 0.0
            at = ar * D
            flat[at + (L.LAST_COLOR.start + act[hand])] = 1.0
            shown = outcome[hand] <= DROPPED
            flat[at[shown] + (L.LAST_OUTCOME.start - 1 + self.last_outcome[ar[shown]])] = 1.0
            flat[at + L.LAST_MISHAP.start] = outcome[hand] == MISPASSED
            flat[at + (L.LAST_MISHAP.start + 1)] = self.last_hesitated[ar]
        h = self.horizon.astype(np.float32)
        obs[:, L.TIME] = self.t.astype(np.float32) / h
        obs[:, L.ELAPSED] = (self.t - self.k_start).astype(np.float32) / h
        obs[:, L.FATIGUE] = self.fatigue / np.float32(humans.FATIGUE_CAP)
        flat[rows[refuse] * D + (L.REFUSED.start + act[refuse])] = 1.0
        if len(pr):
            self._update_placed(pr, pa, pslot, pcompleted)
            building = pr[~pcompleted]
            obs[building, L.CANDIDATE_FIT] = obs[building, L.FITS_STARTED]
        if recount.any():
            obs[recount, L.CANDIDATE_FIT] = candidate_fit(obs[recount], L)

    def _update_placed(self, pr, pa, pslot, pcompleted) -> None:
        """The entries a placement changes: pool, the slot's table row, the color summaries."""
        obs, L, D, S = self._obs, self.layout, self.layout.OBS_DIM, self.layout.MAX_SUBGOALS
        flat, at, ps = obs.reshape(-1), pr * D, pr * S + pslot  # flat indices: (row, column), (row, slot)
        scale = np.float32(COUNT_SCALE)
        flat[at + (L.POOL.start + pa)] = self.pool.reshape(-1).take(pr * MAX_COLORS + pa) / scale
        at_slot = at + (L.SLOTS.start + pslot * SLOT_FEATURES)
        remaining = self.remaining.reshape(S * self.n, -1).take(ps, axis=0)  # (placed, K)
        open_total = remaining.sum(axis=1)
        size = self.size.reshape(-1).take(ps)
        flat[at_slot + 1] = self.done.reshape(-1).take(ps)
        flat[at_slot + 2] = (size - open_total.astype(np.float32)) / size
        flat[at_slot + 3] = open_total / scale
        cols = at_slot[:, None] + (4 + np.arange(MAX_COLORS))
        old_accepts = flat[cols] > 0
        need_colors = self.need_colors.reshape(S * self.n, *self.need_colors.shape[2:]).take(ps, axis=0)
        accept = np.einsum("pk,pkc->pc", remaining.astype(np.float32), need_colors)
        flat[cols] = accept / scale
        closed = old_accepts & ~(accept > 0)  # colors this slot stopped accepting
        summary = at[:, None] + np.arange(MAX_COLORS)
        flat[summary + L.OPEN_ACCEPTING.start] -= closed / np.float32(L.MAX_SUBGOALS)
        flat[summary + L.FITS_STARTED.start] = (accept > 0) & ~pcompleted[:, None]
        done_rows = pr[pcompleted]
        obs[done_rows, L.REFUSED.start:L.REFUSED.stop] = 0.0

    def observe(self) -> np.ndarray:
        n, L = self.n, self.layout
        obs = np.zeros((n, L.OBS_DIM), dtype=np.float32)
        obs[:, L.POOL] = self.pool / np.float32(COUNT_SCALE)
        slots = obs[:, L.SLOTS].reshape(n, L.MAX_SUBGOALS, SLOT_FEATURES)
        open_total = self.remaining.sum(axis=2)
        slots[:, :, 0] = self.present
        slots[:, :, 1] = self.done
        slots[:, :, 2] = np.where(self.present, (self.size - open_total.astype(np.float32)) / self.size, 0.0)
        slots[:, :, 3] = open_total / np.float32(COUNT_SCALE)
        accept = np.einsum("nsk,nskc->nsc", self.remaining.astype(np.float32), self.need_colors)
        slots[:, :, 4:] = accept / np.float32(COUNT_SCALE)
        obs[:, L.SLOTS] = slots.reshape(n, -1)
        seen = self.last_color >= 0
        rows = self._rows[seen]
        obs[rows, L.LAST_COLOR.start + self.last_color[seen]] = 1.0
        shown = rows[self.last_outcome[seen] <= DROPPED]
        obs[shown, L.LAST_OUTCOME.start + self.last_outcome[shown] - 1] = 1.0
        obs[rows, L.LAST_MISHAP.start] = self.last_outcome[seen] == MISPASSED
        obs[rows, L.LAST_MISHAP.start + 1] = self.last_hesitated[seen]
        h = self.horizon.astype(np.float32)
        obs[:, L.TIME] = self.t.astype(np.float32) / h
        obs[:, L.ELAPSED] = (self.t - self.k_start).astype(np.float32) / h
        color_summaries(obs, L)
        obs[:, L.REFUSED] = self.refused
        obs[:, L.CANDIDATE_FIT] = candidate_fit(obs, L)
        obs[:, L.FATIGUE] = self.fatigue / np.float32(humans.FATIGUE_CAP)
        return obs
