"""The fixed-size observation of block and sub-goal state, shared by every body.

Layout (float32; `OBS_DIM` = 104 for the default `MAX_SUBGOALS` = 4 slots), padded to
S sub-goal slots in the order the spec lists them (never in h2's order, which stays hidden):

    POOL            8   blocks of each color on the robot's side / MAX_BLOCKS_PER_COLOR
    SLOTS       12 x S  per sub-goal slot: present, done, progress (placed/size), open count / 8,
                        and for each color the open count of needs that accept it / 8
    LAST_COLOR      8   color handed over at the last handover, one-hot (zeros before the first)
    LAST_OUTCOME    3   what happened to it: placed, refused, dropped (one-hot; zeros for a mis-pass)
    TIME            1   t / horizon
    ELAPSED         1   steps since the current sub-goal started / horizon
    FITS_STARTED    8   per color: 1 if it fits the sub-goal h2 is visibly building (started, not done)
    OPEN_ACCEPTING  8   per color: number of open sub-goals that accept it / S
    REFUSED         8   per color: 1 if h2 refused it since its current sub-goal began
    CANDIDATE_FIT   8   per color: fraction of the candidate sub-goals that accept it, where the
                        candidates are the one h2 visibly builds, else the open sub-goals that no
                        refusal ruled out (h2 refused a color they accept, so h2 is not on them)
    LAST_MISHAP     2   the last handover was a mis-pass / a hesitation
    FATIGUE         1   handovers since the robot last waited / FATIGUE_CAP (the robot knows it)

FITS_STARTED .. CANDIDATE_FIT are functions of what is above plus what the robot saw
(refusals); they save a small network from having to learn the relational reading of the
sub-goal table. FATIGUE (with POOL and LAST_COLOR) is the state the robot's own actions create
that h1's mistake rates depend on (`humans.py`).

h1's profile, h2's traits and the order of the sub-goals not yet begun are not in it: what
h2 works on shows only once a block lands on it (its progress rises).

`ObsLayout(max_subgoals)` builds the same layout for more slots (a spec may have up to
`MAX_SPEC_SUBGOALS`); the module-level names are the default layout's.
"""

from __future__ import annotations

from array import array

import numpy as np

from hhrc_suite.tasks.humans import FATIGUE_CAP
from hhrc_suite.tasks.spec import (
    COLOR_INDEX,
    MAX_BLOCKS_PER_COLOR,
    MAX_COLORS,
    MAX_NEEDS_PER_SUBGOAL,
    MAX_SPEC_SUBGOALS,
    MAX_SUBGOALS,
)

SLOT_FEATURES = 4 + MAX_COLORS
COUNT_SCALE = float(MAX_BLOCKS_PER_COLOR)


class ObsLayout:
    """Where each feature sits for `max_subgoals` sub-goal slots (see the module docstring)."""

    def __init__(self, max_subgoals: int = MAX_SUBGOALS):
        if not 1 <= max_subgoals <= MAX_SPEC_SUBGOALS:
            raise ValueError(f"max_subgoals: need 1..{MAX_SPEC_SUBGOALS}, got {max_subgoals}")
        C = MAX_COLORS
        self.MAX_SUBGOALS = int(max_subgoals)
        self.POOL = slice(0, C)
        self.SLOTS = slice(C, C + max_subgoals * SLOT_FEATURES)
        self.LAST_COLOR = slice(self.SLOTS.stop, self.SLOTS.stop + C)
        self.LAST_OUTCOME = slice(self.LAST_COLOR.stop, self.LAST_COLOR.stop + 3)
        self.TIME = self.LAST_OUTCOME.stop
        self.ELAPSED = self.TIME + 1
        self.FITS_STARTED = slice(self.ELAPSED + 1, self.ELAPSED + 1 + C)
        self.OPEN_ACCEPTING = slice(self.FITS_STARTED.stop, self.FITS_STARTED.stop + C)
        self.REFUSED = slice(self.OPEN_ACCEPTING.stop, self.OPEN_ACCEPTING.stop + C)
        self.CANDIDATE_FIT = slice(self.REFUSED.stop, self.REFUSED.stop + C)
        self.LAST_MISHAP = slice(self.CANDIDATE_FIT.stop, self.CANDIDATE_FIT.stop + 2)
        self.FATIGUE = self.LAST_MISHAP.stop
        self.OBS_DIM = self.FATIGUE + 1

    def __eq__(self, other) -> bool:
        return isinstance(other, ObsLayout) and other.MAX_SUBGOALS == self.MAX_SUBGOALS

    def __hash__(self) -> int:
        return hash(self.MAX_SUBGOALS)


DEFAULT_LAYOUT = ObsLayout(MAX_SUBGOALS)
_D = DEFAULT_LAYOUT
POOL, SLOTS, LAST_COLOR, LAST_OUTCOME = _D.POOL, _D.SLOTS, _D.LAST_COLOR, _D.LAST_OUTCOME
TIME, ELAPSED, FITS_STARTED, OPEN_ACCEPTING = _D.TIME, _D.ELAPSED, _D.FITS_STARTED, _D.OPEN_ACCEPTING
REFUSED, CANDIDATE_FIT, LAST_MISHAP, FATIGUE = _D.REFUSED, _D.CANDIDATE_FIT, _D.LAST_MISHAP, _D.FATIGUE
OBS_DIM = _D.OBS_DIM


def layout_for(spec, layout: ObsLayout | None = None) -> ObsLayout:
    """`layout` (default: the default layout), checked to hold the spec's sub-goals."""
    layout = layout or DEFAULT_LAYOUT
    if len(spec.subgoals) > layout.MAX_SUBGOALS:
        raise ValueError(f"task {spec.name!r} has {len(spec.subgoals)} sub-goals; the observation layout holds "
                         f"{layout.MAX_SUBGOALS} (build the env with max_subgoals={len(spec.subgoals)} or more)")
    return layout


def need_color_matrix(spec, layout: ObsLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """(S, MAX_NEEDS, MAX_COLORS) 0/1: which colors each need accepts."""
    out = np.zeros((layout.MAX_SUBGOALS, MAX_NEEDS_PER_SUBGOAL, MAX_COLORS), dtype=np.float32)
    for s, sg in enumerate(spec.subgoals):
        for k, nd in enumerate(sg.needs):
            for c in nd.colors:
                out[s, k, COLOR_INDEX[c]] = 1.0
    return out


def encode(game, need_colors: np.ndarray | None = None, layout: ObsLayout | None = None) -> np.ndarray:
    """Observation of a `Game` (see module docstring).

    Built as a Python list and converted once: on one observation that costs a fraction of numpy's
    per-call overhead. Every entry is a ratio of small integers (or 0/1), computed in double and
    rounded to float32 once, which is the float32 result (division is correctly rounded either way).
    `need_colors` is accepted for compatibility; the spec's needs are read directly.
    """
    return np.array(_encode_list(game, layout_for(game.spec, layout))[0], dtype=np.float32)


def _encode_list(game, L: ObsLayout) -> tuple:
    """`encode` as a Python list, with what it was built from and the tracker keeps: (obs, each slot's
    {color: open count of its needs that accept it} (positive counts only), the started slots (open, a
    block placed: what h2 visibly builds), each need's color ids, each slot's size)."""
    spec = game.spec
    obs = [0.0] * L.OBS_DIM
    for c, n in enumerate(game.pool):
        obs[c] = n / COUNT_SCALE
    ids = [sg.need_color_ids for sg in spec.subgoals]  # computed once per sub-goal (spec.Subgoal)
    sizes = [sg.size for sg in spec.subgoals]
    accepts, open_, started = [], [], []
    fits, n_open = [0.0] * MAX_COLORS, [0] * MAX_COLORS
    for s, (remaining, done, size) in enumerate(zip(game.remaining, game.done, sizes)):
        acc: dict[int, int] = {}
        for need_ids, left in zip(ids[s], remaining):
            if left > 0:
                for i in need_ids:
                    acc[i] = acc.get(i, 0) + left
        accepts.append(acc)
        base = L.SLOTS.start + s * SLOT_FEATURES
        open_total = sum(remaining)
        is_open, is_started = not done, not done and open_total < size
        if is_open:
            open_.append(s)
            if is_started:
                started.append(s)
        obs[base] = 1.0
        obs[base + 1] = 1.0 if done else 0.0
        obs[base + 2] = (size - open_total) / size
        obs[base + 3] = open_total / COUNT_SCALE
        for c, count in acc.items():
            obs[base + 4 + c] = count / COUNT_SCALE
            if is_open:
                n_open[c] += 1
                if is_started:
                    fits[c] = 1.0
    last = _last_handover(game)
    if last is not None:
        for i in _last_indices(L, last):
            obs[i] = 1.0
    obs[L.TIME] = game.t / spec.horizon
    obs[L.ELAPSED] = (game.t - game.k_start) / spec.horizon
    obs[L.FITS_STARTED] = fits
    obs[L.OPEN_ACCEPTING] = [n / L.MAX_SUBGOALS for n in n_open]
    obs[L.REFUSED] = [1.0 if r else 0.0 for r in game.refused]
    obs[L.CANDIDATE_FIT] = _candidate_fit_lists(game, accepts, open_, started)
    obs[L.FATIGUE] = game.fatigue / FATIGUE_CAP
    return obs, accepts, started, ids, sizes


def _candidate_fit_lists(game, accepts, open_, started) -> list[float]:
    """`candidate_fit` from the game's own lists (`accepts[s]`: the colors slot s accepts)."""
    candidates = _candidates(game, accepts, open_, started)
    n = max(len(candidates), 1)
    return [f / n for f in _candidate_counts(accepts, candidates)]


def _candidates(game, accepts, open_, started) -> list[int]:
    """The sub-goals h2 may be building: the started ones, else the open ones that accept no refused
    color (all open ones if none is left)."""
    if started:
        return started
    refused = {c for c, r in enumerate(game.refused) if r}
    return [s for s in open_ if refused.isdisjoint(accepts[s])] or open_


def _candidate_counts(accepts, candidates) -> list[int]:
    """Per color, how many of the candidate sub-goals accept it."""
    counts = [0] * MAX_COLORS
    for s in candidates:
        for c in accepts[s]:
            counts[c] += 1
    return counts


def _last_indices(L: ObsLayout, event) -> tuple:
    """Indices of the one-hot entries that show `event` as the last handover."""
    idx = [L.LAST_COLOR.start + event.color]
    if event.outcome <= 3:
        idx.append(L.LAST_OUTCOME.start + event.outcome - 1)
    if event.outcome == 4:
        idx.append(L.LAST_MISHAP.start)
    if event.hesitated:
        idx.append(L.LAST_MISHAP.start + 1)
    return tuple(idx)


def _last_handover(game):
    for event in reversed(game.events):
        if event.outcome:
            return event
    return None


def color_summaries(obs: np.ndarray, layout: ObsLayout = DEFAULT_LAYOUT) -> None:
    """Fill FITS_STARTED and OPEN_ACCEPTING from the sub-goal table (in place; any leading batch dims)."""
    L = layout
    slots = obs[..., L.SLOTS].reshape(obs.shape[:-1] + (L.MAX_SUBGOALS, SLOT_FEATURES))
    open_ = (slots[..., 0] > 0) & (slots[..., 1] == 0)
    started = open_ & (slots[..., 2] > 0)
    accepts = slots[..., 4:] > 0
    obs[..., L.FITS_STARTED] = (accepts & started[..., None]).any(axis=-2)
    obs[..., L.OPEN_ACCEPTING] = (accepts & open_[..., None]).sum(axis=-2) / np.float32(L.MAX_SUBGOALS)


def candidate_fit(obs: np.ndarray, layout: ObsLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """CANDIDATE_FIT computed from the sub-goal table and the refusal flags (any leading batch dims).

    While no open sub-goal is started, h2 may be on any open one that accepts none of the colors
    it refused since its last sub-goal was finished; each color gets the fraction of those
    candidates that accept it (the chance it fits, with no other knowledge of h2's order).
    """
    L = layout
    slots = obs[..., L.SLOTS].reshape(obs.shape[:-1] + (L.MAX_SUBGOALS, SLOT_FEATURES))
    open_ = (slots[..., 0] > 0) & (slots[..., 1] == 0)
    accepts = slots[..., 4:] > 0  # (..., S, C)
    started = open_ & (slots[..., 2] > 0)
    refused = obs[..., None, L.REFUSED] > 0  # (..., 1, C)
    ruled_out = (accepts & refused).any(axis=-1)
    candidates = np.where(started.any(axis=-1, keepdims=True), started, open_ & ~ruled_out)
    # a disliked color's refusal can rule out every open sub-goal; fall back to the open ones
    candidates = np.where(candidates.any(axis=-1, keepdims=True), candidates, open_)
    count = candidates.sum(axis=-1, keepdims=True).astype(np.float32)
    fitting = (accepts & candidates[..., None]).sum(axis=-2).astype(np.float32)
    return fitting / np.maximum(count, np.float32(1.0))


_LAST_INDICES: dict[int, dict] = {}  # ObservationTracker._indices, per MAX_SUBGOALS
_FIT_ROWS: dict[tuple, np.ndarray] = {}  # ObservationTracker._candidate_fit's float32 rows (read-only)


class ObservationTracker:
    """Keeps a game's observation up to date from its events, in O(changed entries).

    Equal to `encode(game)` after every step (a test checks it); it exists
    because re-encoding from scratch costs more than the rules themselves.
    """

    def __init__(self, game, layout: ObsLayout | None = None):
        self.game = game
        self.layout = L = layout_for(game.spec, layout)
        obs, accepts, started, self._need_color_ids, self._sizes = _encode_list(game, L)
        # float32 entries written one at a time through an array.array (a third of numpy's item cost);
        # `obs` is a numpy view of the same memory for row writes and copies
        self._buf = array("f", obs)
        self.obs = np.frombuffer(self._buf, dtype=np.float32)
        # per slot, {color: open count of its needs that accept it} and those colors as bits (kept by `_placed`)
        self._accepts = accepts
        self._bits = [sum(1 << c for c in a) for a in accepts]
        self._horizon = game.spec.horizon
        self._slot_step = np.float32(1.0 / L.MAX_SUBGOALS)
        self._count_step = np.float32(1.0 / COUNT_SCALE)
        self._time_idx, self._refused0 = (L.TIME, L.ELAPSED, L.FATIGUE), L.REFUSED.start
        self._pool0, self._slots0, self._open0 = L.POOL.start, L.SLOTS.start, L.OPEN_ACCEPTING.start
        # (color, outcome, hesitated) -> one-hot entries: one table per layout size, shared by every episode
        self._indices: dict[tuple, tuple] = _LAST_INDICES.setdefault(L.MAX_SUBGOALS, {})
        last = _last_handover(game)
        # indices of the one-hot entries of the last handover now set in obs
        self._shown = () if last is None else _last_indices(L, last)
        # h2 visibly builds a sub-goal (one has blocks, not done): then it alone is the candidate
        self._building = bool(started)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["obs"]  # a view of _buf: a copied array would no longer see the writes
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.obs = np.frombuffer(self._buf, dtype=np.float32)

    @property
    def need_colors(self) -> np.ndarray:
        """(S, MAX_NEEDS, MAX_COLORS) 0/1 of the game's spec (`need_color_matrix`)."""
        return need_color_matrix(self.game.spec, self.layout)

    def _last_indices(self, event) -> tuple:
        key = (event.color, event.outcome, event.hesitated)
        idx = self._indices.get(key)
        if idx is None:
            idx = self._indices[key] = _last_indices(self.layout, event)
        return idx

    def _candidate_fit(self) -> np.ndarray:
        """`candidate_fit` from the game's own lists and the slots' accept sets: a few dozen Python operations,
        which on one observation cost less than numpy's per-call overhead (this runs on many steps). The
        float32 row is cached per (color counts, number of candidates): the same values as assigning the list."""
        game, sizes, accepts = self.game, self._sizes, self._accepts
        remaining, done = game.remaining, game.done
        open_ = [s for s in range(len(sizes)) if not done[s]]
        started = [s for s in open_ if sum(remaining[s]) < sizes[s]]  # h2 visibly builds it
        candidates = _candidates(game, accepts, open_, started)
        counts = _candidate_counts(accepts, candidates)
        key = (*counts, len(candidates))
        row = _FIT_ROWS.get(key)
        if row is None:
            if len(_FIT_ROWS) > 4096:  # at most 9^8 keys in principle; a few hundred occur
                _FIT_ROWS.clear()
            n = max(len(candidates), 1)
            row = _FIT_ROWS[key] = np.array([f / n for f in counts], dtype=np.float32)
        return row

    def update(self, event) -> np.ndarray:
        game, obs, buf = self.game, self.obs, self._buf
        outcome = event.outcome
        changed = False  # refusal flags or sub-goal table changed: the candidates may have
        if outcome:  # a handover happened (a wait or an idle step leaves the last one shown)
            shown = self._indices.get((event.color, outcome, event.hesitated)) or self._last_indices(event)
            if shown != self._shown:
                for i in self._shown:
                    buf[i] = 0.0
                for i in shown:
                    buf[i] = 1.0
                self._shown = shown
            if outcome == 2:  # refused: changes the candidates only the first time a color is refused (per sub-goal)
                i = self._refused0 + event.color
                if buf[i] == 0.0:
                    buf[i] = 1.0
                    changed = not self._building  # refusals rule out candidates only while none is started
            elif event.subgoal >= 0:  # placed: one block left the pool and filled one need
                fits = self._placed(event)
                if fits is None:  # the sub-goal was finished
                    self._building = False
                    changed = True
                else:  # blocks go only to h2's current sub-goal: it is the one started, the only candidate
                    self._building = True
                    obs[self.layout.CANDIDATE_FIT] = fits
        if changed:
            obs[self.layout.CANDIDATE_FIT] = self._candidate_fit()
        # t / horizon in double, rounded once to float32: the float32 quotient (see `encode`)
        i_t, i_e, i_f = self._time_idx
        t = game.t
        buf[i_t] = t / self._horizon
        buf[i_e] = (t - game.k_start) / self._horizon
        buf[i_f] = game.fatigue / FATIGUE_CAP
        return obs.copy()

    def _placed(self, event) -> np.ndarray | None:
        """The sub-goal table after a placement; returns FITS_STARTED's new row unless the sub-goal was finished."""
        game, obs, buf, L = self.game, self.obs, self._buf, self.layout
        s, k, c = event.subgoal, event.need, event.color
        buf[self._pool0 + c] = game.pool[c] / COUNT_SCALE
        base = self._slots0 + s * SLOT_FEATURES
        open_total = sum(game.remaining[s])
        size = self._sizes[s]
        buf[base + 1] = 1.0 if game.done[s] else 0.0
        buf[base + 2] = (size - open_total) / size
        buf[base + 3] = open_total / COUNT_SCALE
        counts = self._accepts[s]
        for color in self._need_color_ids[s][k]:
            left = counts[color] - 1  # the need was open, so its colors have a count >= 1
            buf[base + 4 + color] = left / COUNT_SCALE  # exact in float32, as encode writes it
            if left > 0:
                counts[color] = left
            else:  # slot s no longer accepts this color
                del counts[color]
                self._bits[s] &= ~(1 << color)
                obs[self._open0 + color] -= self._slot_step  # float32 arithmetic, as ever (1/S is inexact for some S)
        if event.completed_subgoal:
            obs[L.REFUSED] = 0.0
            obs[L.FITS_STARTED] = 0.0
            return None
        row = _indicator_row(self._bits[s])  # slot s is the one h2 visibly builds now: the colors it accepts
        obs[L.FITS_STARTED] = row
        return row


_INDICATOR_ROWS: dict[int, np.ndarray] = {}


def _indicator_row(bits: int) -> np.ndarray:
    """float32 (MAX_COLORS,) row, 1 where bit c of `bits` is set (cached; read-only)."""
    row = _INDICATOR_ROWS.get(bits)
    if row is None:
        row = _INDICATOR_ROWS[bits] = np.array([(bits >> c) & 1 for c in range(MAX_COLORS)], dtype=np.float32)
    return row


def color_feature_index(layout: ObsLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """(MAX_COLORS, 6 + S) indices into the observation of the features that belong to each color.

    Per color: blocks on the robot's side, handed over last, fits the visible sub-goal, open sub-goals accepting it,
    refused, candidate fit, and each slot's open count for it. Colors are exchangeable across tasks (the palette is
    shuffled), so a network may share weights over colors by reading these rows.
    """
    L = layout
    rows = []
    for c in range(MAX_COLORS):
        row = [L.POOL.start + c, L.LAST_COLOR.start + c, L.FITS_STARTED.start + c, L.OPEN_ACCEPTING.start + c,
               L.REFUSED.start + c, L.CANDIDATE_FIT.start + c]
        row += [L.SLOTS.start + s * SLOT_FEATURES + 4 + c for s in range(L.MAX_SUBGOALS)]
        rows.append(row)
    return np.asarray(rows, dtype=np.int64)


def global_feature_index(layout: ObsLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """Indices of the features that belong to no color (sub-goal status, last outcome, time, fatigue)."""
    L = layout
    idx = [L.SLOTS.start + s * SLOT_FEATURES + f for s in range(L.MAX_SUBGOALS) for f in range(4)]
    idx += list(range(L.LAST_OUTCOME.start, L.LAST_OUTCOME.stop)) + [L.TIME, L.ELAPSED]
    idx += list(range(L.LAST_MISHAP.start, L.LAST_MISHAP.stop)) + [L.FATIGUE]
    return np.asarray(idx, dtype=np.int64)


def slot_status_index(layout: ObsLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """(S, 4) indices of each sub-goal slot's status: present, done, progress, open count."""
    L = layout
    return np.asarray([[L.SLOTS.start + s * SLOT_FEATURES + f for f in range(4)] for s in range(L.MAX_SUBGOALS)],
                      dtype=np.int64)


def slot_accept_index(layout: ObsLayout = DEFAULT_LAYOUT) -> np.ndarray:
    """(S, MAX_COLORS) indices of each slot's open count of needs accepting each color."""
    L = layout
    return np.asarray([[L.SLOTS.start + s * SLOT_FEATURES + 4 + c for c in range(MAX_COLORS)]
                       for s in range(L.MAX_SUBGOALS)], dtype=np.int64)
