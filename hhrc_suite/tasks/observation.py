"""The fixed-size observation of block and sub-goal state, shared by every body.

Layout (float32, `OBS_DIM` = 101), padded to `MAX_SUBGOALS` sub-goal slots in the
order the spec lists them (never in h2's order, which stays hidden):

    [0:8)     blocks of each color on the robot's side / MAX_BLOCKS_PER_COLOR
    [8:56)    per sub-goal slot (12 each): present, done, progress (placed/size),
              open count / 8, and for each color the open count of needs that
              accept it / 8
    [56:64)   color handed over at the last step, one-hot (zeros before the first)
    [64:67)   what happened to it: placed, refused, dropped (one-hot)
    [67]      t / horizon
    [68]      steps since the current sub-goal started / horizon
    [69:77)   per color: 1 if it fits the sub-goal h2 is visibly building (started, not done)
    [77:85)   per color: number of open sub-goals that accept it / MAX_SUBGOALS
    [85:93)   per color: 1 if h2 refused it since its current sub-goal began
    [93:101)  per color: fraction of the candidate sub-goals that accept it, where the
              candidates are the one h2 visibly builds, else the open sub-goals that no
              refusal ruled out (h2 refused a color they accept, so h2 is not on them)

The last four blocks are functions of what is above plus what the robot saw
(refusals); they save a small network from having to learn the relational
reading of the sub-goal table. Without [93:101) the learned policies handed
over a second color of a sub-goal right after h2 refused the first.

h1's profile and the order of the sub-goals not yet begun are not in it: what
h2 works on shows only once a block lands on it (its progress rises).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks.spec import COLOR_INDEX, MAX_BLOCKS_PER_COLOR, MAX_COLORS, MAX_SUBGOALS

SLOT_FEATURES = 4 + MAX_COLORS
POOL = slice(0, MAX_COLORS)
SLOTS = slice(MAX_COLORS, MAX_COLORS + MAX_SUBGOALS * SLOT_FEATURES)
LAST_COLOR = slice(SLOTS.stop, SLOTS.stop + MAX_COLORS)
LAST_OUTCOME = slice(LAST_COLOR.stop, LAST_COLOR.stop + 3)
TIME = LAST_OUTCOME.stop
ELAPSED = TIME + 1
FITS_STARTED = slice(ELAPSED + 1, ELAPSED + 1 + MAX_COLORS)
OPEN_ACCEPTING = slice(FITS_STARTED.stop, FITS_STARTED.stop + MAX_COLORS)
REFUSED = slice(OPEN_ACCEPTING.stop, OPEN_ACCEPTING.stop + MAX_COLORS)
CANDIDATE_FIT = slice(REFUSED.stop, REFUSED.stop + MAX_COLORS)
OBS_DIM = CANDIDATE_FIT.stop
COUNT_SCALE = float(MAX_BLOCKS_PER_COLOR)


def need_color_matrix(spec) -> np.ndarray:
    """(MAX_SUBGOALS, MAX_NEEDS, MAX_COLORS) 0/1: which colors each need accepts."""
    from hhrc_suite.tasks.spec import MAX_NEEDS_PER_SUBGOAL

    out = np.zeros((MAX_SUBGOALS, MAX_NEEDS_PER_SUBGOAL, MAX_COLORS), dtype=np.float32)
    for s, sg in enumerate(spec.subgoals):
        for k, nd in enumerate(sg.needs):
            for c in nd.colors:
                out[s, k, COLOR_INDEX[c]] = 1.0
    return out


def encode(game, need_colors: np.ndarray | None = None) -> np.ndarray:
    """Observation of a `Game` (see module docstring)."""
    spec = game.spec
    if need_colors is None:
        need_colors = need_color_matrix(spec)
    obs = np.zeros(OBS_DIM, dtype=np.float32)
    obs[POOL] = np.asarray(game.pool, dtype=np.float32) / COUNT_SCALE
    for s, sg in enumerate(spec.subgoals):
        base = SLOTS.start + s * SLOT_FEATURES
        remaining = game.remaining[s]
        open_total = sum(remaining)
        obs[base] = 1.0
        obs[base + 1] = 1.0 if game.done[s] else 0.0
        obs[base + 2] = np.float32(sg.size - open_total) / np.float32(sg.size)
        obs[base + 3] = open_total / COUNT_SCALE
        accept = np.zeros(MAX_COLORS, dtype=np.float32)
        for k, left in enumerate(remaining):
            accept += need_colors[s, k] * np.float32(left)
        obs[base + 4 : base + SLOT_FEATURES] = accept / np.float32(COUNT_SCALE)
    if game.last_color >= 0:
        obs[LAST_COLOR.start + game.last_color] = 1.0
        obs[LAST_OUTCOME.start + game.last_outcome - 1] = 1.0
    horizon = np.float32(spec.horizon)
    obs[TIME] = np.float32(game.t) / horizon
    obs[ELAPSED] = np.float32(game.t - game.k_start) / horizon
    color_summaries(obs)
    obs[REFUSED] = np.asarray(game.refused, dtype=np.float32)
    obs[CANDIDATE_FIT] = candidate_fit(obs)
    return obs


def color_summaries(obs: np.ndarray) -> None:
    """Fill FITS_STARTED and OPEN_ACCEPTING from the sub-goal table (in place; any leading batch dims)."""
    slots = obs[..., SLOTS].reshape(obs.shape[:-1] + (MAX_SUBGOALS, SLOT_FEATURES))
    open_ = (slots[..., 0] > 0) & (slots[..., 1] == 0)
    started = open_ & (slots[..., 2] > 0)
    accepts = slots[..., 4:] > 0
    obs[..., FITS_STARTED] = (accepts & started[..., None]).any(axis=-2)
    obs[..., OPEN_ACCEPTING] = (accepts & open_[..., None]).sum(axis=-2) / np.float32(MAX_SUBGOALS)


def candidate_fit(obs: np.ndarray) -> np.ndarray:
    """CANDIDATE_FIT computed from the sub-goal table and the refusal flags (any leading batch dims).

    While no open sub-goal is started, h2 may be on any open one that accepts none of the colors
    it refused since its last sub-goal was finished; each color gets the fraction of those
    candidates that accept it (the chance it fits, with no other knowledge of h2's order).
    """
    slots = obs[..., SLOTS].reshape(obs.shape[:-1] + (MAX_SUBGOALS, SLOT_FEATURES))
    open_ = (slots[..., 0] > 0) & (slots[..., 1] == 0)
    accepts = slots[..., 4:] > 0  # (..., S, C)
    started = open_ & (slots[..., 2] > 0)
    refused = obs[..., None, REFUSED] > 0  # (..., 1, C)
    ruled_out = (accepts & refused).any(axis=-1)
    candidates = np.where(started.any(axis=-1, keepdims=True), started, open_ & ~ruled_out)
    # refusals cannot rule out every open sub-goal in a consistent game; fall back to the open ones
    candidates = np.where(candidates.any(axis=-1, keepdims=True), candidates, open_)
    count = candidates.sum(axis=-1, keepdims=True).astype(np.float32)
    fitting = (accepts & candidates[..., None]).sum(axis=-2).astype(np.float32)
    return fitting / np.maximum(count, np.float32(1.0))


class ObservationTracker:
    """Keeps a game's observation up to date from its events, in O(changed entries).

    Equal to `encode(game)` after every step (a test checks it); it exists
    because re-encoding from scratch costs more than the rules themselves.
    """

    def __init__(self, game):
        self.game = game
        self.need_colors = need_color_matrix(game.spec)
        self._need_color_ids = [
            [[COLOR_INDEX[c] for c in nd.colors] for nd in sg.needs] for sg in game.spec.subgoals
        ]
        self._sizes = [sg.size for sg in game.spec.subgoals]
        self.obs = encode(game, self.need_colors)
        self._horizon = np.float32(game.spec.horizon)
        # indices of the one-hot entries of the last handover now set in obs
        self._shown = None
        if game.last_color >= 0:
            self._shown = (LAST_COLOR.start + game.last_color, LAST_OUTCOME.start + game.last_outcome - 1)

    def _candidate_fit(self) -> list[float]:
        """`candidate_fit` from the game's own lists: a few dozen Python operations, which on one
        observation cost less than numpy's per-call overhead (this runs on most steps)."""
        game = self.game
        accepts = [
            {c for k, left in enumerate(game.remaining[s]) if left > 0 for c in self._need_color_ids[s][k]}
            for s in range(len(self._sizes))
        ]
        open_ = [s for s in range(len(self._sizes)) if not game.done[s]]
        started = [s for s in open_ if sum(game.remaining[s]) < self._sizes[s]]
        if started:
            candidates = started
        else:
            refused = {c for c in range(MAX_COLORS) if game.refused[c]}
            candidates = [s for s in open_ if not accepts[s] & refused] or open_
        fit = [0.0] * MAX_COLORS
        for s in candidates:
            for c in accepts[s]:
                fit[c] += 1.0
        n = max(len(candidates), 1)
        return [f / n for f in fit]

    def update(self, event) -> np.ndarray:
        game, obs = self.game, self.obs
        if event.outcome:  # a handover happened (an idle step leaves the last one shown)
            if self._shown is not None:
                obs[self._shown[0]] = 0.0
                obs[self._shown[1]] = 0.0
            self._shown = (LAST_COLOR.start + event.color, LAST_OUTCOME.start + event.outcome - 1)
            obs[self._shown[0]] = 1.0
            obs[self._shown[1]] = 1.0
        # a refusal changes the candidates only the first time a color is refused (per sub-goal)
        newly_refused = event.outcome == 2 and obs[REFUSED.start + event.color] == 0.0
        if newly_refused:  # refused (game.REFUSED)
            obs[REFUSED.start + event.color] = 1.0
        if event.subgoal >= 0:  # placed: one block left the pool and filled one need
            s, k, c = event.subgoal, event.need, event.color
            obs[POOL.start + c] = game.pool[c] / COUNT_SCALE
            base = SLOTS.start + s * SLOT_FEATURES
            open_total = sum(game.remaining[s])
            obs[base + 1] = 1.0 if game.done[s] else 0.0
            obs[base + 2] = np.float32(self._sizes[s] - open_total) / np.float32(self._sizes[s])
            obs[base + 3] = open_total / COUNT_SCALE
            for color in self._need_color_ids[s][k]:
                obs[base + 4 + color] -= np.float32(1.0 / COUNT_SCALE)
                if obs[base + 4 + color] <= 0:  # slot s no longer accepts this color
                    obs[OPEN_ACCEPTING.start + color] -= np.float32(1.0 / MAX_SUBGOALS)
            if event.completed_subgoal:
                obs[REFUSED] = 0.0
                obs[FITS_STARTED] = 0.0
            else:  # slot s is the one h2 visibly builds now
                obs[FITS_STARTED] = obs[base + 4 : base + SLOT_FEATURES] > 0
        if newly_refused or event.subgoal >= 0:  # refusal flags or sub-goal table changed
            obs[CANDIDATE_FIT] = self._candidate_fit()
        obs[TIME] = np.float32(game.t) / self._horizon
        obs[ELAPSED] = np.float32(game.t - game.k_start) / self._horizon
        return obs.copy()


def color_feature_index() -> np.ndarray:
    """(MAX_COLORS, 10) indices into the observation of the features that belong to each color.

    Per color: blocks on the robot's side, handed over last, fits the visible
    sub-goal, open sub-goals accepting it, refused, candidate fit, and each slot's open count
    for it. Colors are exchangeable across tasks (the palette is shuffled), so
    a network may share weights over colors by reading these rows.
    """
    rows = []
    for c in range(MAX_COLORS):
        row = [POOL.start + c, LAST_COLOR.start + c, FITS_STARTED.start + c, OPEN_ACCEPTING.start + c, REFUSED.start + c,
               CANDIDATE_FIT.start + c]
        row += [SLOTS.start + s * SLOT_FEATURES + 4 + c for s in range(MAX_SUBGOALS)]
        rows.append(row)
    return np.asarray(rows, dtype=np.int64)


def global_feature_index() -> np.ndarray:
    """Indices of the features that belong to no color (sub-goal status, last outcome, time)."""
    idx = [SLOTS.start + s * SLOT_FEATURES + f for s in range(MAX_SUBGOALS) for f in range(4)]
    idx += list(range(LAST_OUTCOME.start, LAST_OUTCOME.stop)) + [TIME, ELAPSED]
    return np.asarray(idx, dtype=np.int64)


def slot_status_index() -> np.ndarray:
    """(MAX_SUBGOALS, 4) indices of each sub-goal slot's status: present, done, progress, open count."""
    return np.asarray([[SLOTS.start + s * SLOT_FEATURES + f for f in range(4)] for s in range(MAX_SUBGOALS)],
                      dtype=np.int64)


def slot_accept_index() -> np.ndarray:
    """(MAX_SUBGOALS, MAX_COLORS) indices of each slot's open count of needs accepting each color."""
    return np.asarray([[SLOTS.start + s * SLOT_FEATURES + 4 + c for c in range(MAX_COLORS)]
                       for s in range(MAX_SUBGOALS)], dtype=np.int64)
