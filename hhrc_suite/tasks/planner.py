"""The exact oracle: expectimax over the game's state with the humans' model told everything.

`Rules(spec, profile, order)` is the game as a pure transition function over the hashable
state `Game.key()` returns: `transitions(state, action)` lists (probability, reward, next state).
It executes the same formulas as `Game.branches` + `Game.resolve` (a test holds them together on
random states), without a Game object per branch: a planner steps through many.

`ExactPlanner(rules)` memoises optimal values on those states. The oracle is told h1's
profile, h2's traits and the order h2 follows in this episode; not the humans' future random
numbers. The start state's value is the exact expected return of the optimal policy.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.game import WAIT, is_generous
from hhrc_suite.tasks.spec import COLOR_INDEX, COLOR_NAMES, MAX_COLORS, H1Profile, TaskSpec, max_assignable

TIE = 1e-9  # q-values closer than this count as equal (ties are broken at random)


class Rules:
    """One task's dynamics for one h1 profile and one h2 order, over `Game.key()` states."""

    def __init__(self, spec: TaskSpec, profile: H1Profile, order=None, all_waits: bool = False):
        # all_waits: WAIT in every state (a planner for a hypothesis meets states another h1 reached by waiting)
        self.spec, self.profile = spec, profile
        index = spec.subgoal_index
        order = spec.order if order is None else order
        self.order = tuple(index[o] if isinstance(o, str) else int(o) for o in order)
        self.horizon = spec.horizon
        self.needs = []  # flat need index ranges per sub-goal
        self.mask, self.width, self.colors = [], [], []
        j = 0
        for sg in spec.subgoals:
            self.needs.append(tuple(range(j, j + len(sg.needs))))
            for nd in sg.needs:
                m = sum(1 << COLOR_INDEX[c] for c in nd.colors)
                self.mask.append(m)
                self.width.append(m.bit_count())
                self.colors.append(nd.colors)
                j += 1
        self.dislike = [humans.dislike_probability(spec.h2, c) for c in COLOR_NAMES]
        self.generous = is_generous(spec)
        p = profile
        self.uses_last = p.drop_repeat != p.drop_switch
        self.uses_fatigue = bool(p.hesitate and p.fatigue)
        self.waiting_matters = bool(p.hesitate and p.fatigue > 0) or all_waits
        self._hes = [humans.hesitate_probability(p, f) for f in range(humans.FATIGUE_CAP + 1)]
        self._mis = [humans.mispass_probability(p, n) for n in range(MAX_COLORS + 1)]

    def start(self) -> tuple:
        pool = [0] * MAX_COLORS
        for color, n in self.spec.blocks.items():
            pool[COLOR_INDEX[color]] = n
        rem = tuple(nd.count for sg in self.spec.subgoals for nd in sg.needs)
        return (tuple(pool), rem, 0, 0, 0, humans.NO_COLOR, 0)

    def over(self, state: tuple) -> bool:
        return state[2] >= len(self.order) or state[4] >= self.horizon

    def actions(self, state: tuple) -> list[int]:
        """The legal colors, and WAIT where fatigue makes it useful (elsewhere it only costs a step)."""
        acts = [c for c in range(MAX_COLORS) if state[0][c] > 0]
        return acts + [WAIT] if self.waiting_matters else acts

    def target(self, state: tuple, color: int) -> int:
        """Flat index of the need h2 puts a block of `color` into now, or -1 (humans.h2_choose_need)."""
        pool, rem, pos = state[0], state[1], state[2]
        if pos >= len(self.order):
            return -1
        bit = 1 << color
        best, best_w = -1, 99
        cands = []
        for j in self.needs[self.order[pos]]:
            if rem[j] > 0 and self.mask[j] & bit:
                cands.append(j)
                if self.width[j] < best_w:
                    best, best_w = j, self.width[j]
        if best < 0 or self.generous:
            return best
        for j in [best] + [c for c in cands if c != best]:  # non-generous: keep the rest buildable
            supply = {COLOR_NAMES[c]: n - (c == color) for c, n in enumerate(pool)}
            open_needs = [(self.colors[i], rem[i] - (i == j)) for i in range(len(rem)) if rem[i] - (i == j) > 0]
            if max_assignable(supply, open_needs) == sum(n for _, n in open_needs):
                return j
        return -1

    def _charge(self, state: tuple, steps: int) -> tuple[int, float]:
        t, k, i = state[4], state[3], state[2] + 1
        n = min(steps, self.horizon - t)
        return t + n, -(n * (t - k) + n * (n + 1) // 2) / i

    def transitions(self, state: tuple, action: int) -> list[tuple[float, float, tuple]]:
        """(probability, reward, next state) for `action` in `state`; equal next states merged."""
        pool, rem, pos, k, t, last, fat = state
        if action == WAIT:
            t1, r = self._charge(state, 1)
            return [(1.0, r, (pool, rem, pos, k, t1, last, 0))]
        c = action
        p = self.profile
        p_d = p.drop_switch if (self.uses_last and last != humans.NO_COLOR and c != last) else p.drop_repeat
        new_last = c if self.uses_last else humans.NO_COLOR
        new_fat = min(fat + 1, humans.FATIGUE_CAP) if self.uses_fatigue else 0
        p_m = self._mis[sum(1 for n in pool if n > 0)]
        p_h = self._hes[fat] if self.uses_fatigue else self._hes[0]
        out: dict[tuple, list] = {}

        def add(prob, reward, nxt):
            if prob > 0.0:
                e = out.get(nxt)
                if e is None:
                    out[nxt] = [prob, reward]
                else:
                    e[0] += prob

        t1, r1 = self._charge(state, 1)
        back1 = (pool, rem, pos, k, t1, new_last, new_fat)
        add(p_d, r1, back1)
        t2, r2 = self._charge(state, 2)
        add((1 - p_d) * p_m, r2, (pool, rem, pos, k, t2, new_last, new_fat))
        j = self.target(state, c)
        p_dis = self.dislike[c] if j >= 0 else 0.0
        rest = (1 - p_d) * (1 - p_m)
        for ph, (tn, rn) in ((1 - p_h, (t1, r1)), (p_h, (t2, r2))):
            if rest * ph <= 0.0:
                continue
            add(rest * ph * (1 - p_dis if j >= 0 else 1.0), rn, self._place(state, c, j, tn, new_last, new_fat)
                if j >= 0 else (pool, rem, pos, k, tn, new_last, new_fat))
            if j >= 0 and p_dis > 0:
                add(rest * ph * p_dis, rn, (pool, rem, pos, k, tn, new_last, new_fat))
        return [(v[0], v[1], nxt) for nxt, v in out.items()]

    def _place(self, state, c, j, tn, new_last, new_fat) -> tuple:
        pool, rem, pos, k = state[0], state[1], state[2], state[3]
        pool = pool[:c] + (pool[c] - 1,) + pool[c + 1:]
        rem = rem[:j] + (rem[j] - 1,) + rem[j + 1:]
        if not any(rem[i] for i in self.needs[self.order[pos]]):
            pos, k = pos + 1, tn
        return (pool, rem, pos, k, tn, new_last, new_fat)


class ExactPlanner:
    """Optimal values (memoised) and actions for one `Rules`.

    Transitions depend on time only through Eq. (1)'s reward and the horizon cut, so they are
    computed once per time-free core (pool, remaining, position, last color, fatigue) and action,
    as (probability, steps, next core, sub-goal completed); values are memoised on full states.
    """

    def __init__(self, rules: Rules):
        self.rules = rules
        self.memo: dict[tuple, float] = {}
        self._moves: dict[tuple, list] = {}

    def _core_moves(self, state: tuple) -> list:
        """[(action, [(prob, steps, next core, completed), ...]), ...] for the state's core."""
        pool, rem, pos, k, t, last, fat = state
        core = (pool, rem, pos, last, fat)
        moves = self._moves.get(core)
        if moves is None:
            rules = self.rules
            probe = (pool, rem, pos, 0, 0, last, fat)  # t = k = 0: steps are never cut at the horizon here
            moves = []
            for a in rules.actions(probe):
                branches = []
                for prob, reward, nxt in rules.transitions(probe, a):
                    steps = nxt[4]
                    branches.append((prob, steps, (nxt[0], nxt[1], nxt[2], nxt[5], nxt[6]), nxt[2] > pos))
                moves.append((a, branches))
            self._moves[core] = moves
        return moves

    def _q_from(self, state: tuple, branches) -> float:
        pos, k, t = state[2], state[3], state[4]
        horizon, i = self.rules.horizon, pos + 1
        total = 0.0
        for prob, steps, nc, completed in branches:
            n = min(steps, horizon - t)
            t1 = t + n
            reward = -(n * (t - k) + n * (n + 1) // 2) / i
            nxt = (nc[0], nc[1], nc[2], t1 if completed else k, t1, nc[3], nc[4])
            total += prob * (reward + self.value(nxt))
        return total

    def q(self, state: tuple, action: int) -> float:
        """Expected return from `state` on if `action` is taken now and the optimal policy after."""
        return sum(p * (r + self.value(nxt)) for p, r, nxt in self.rules.transitions(state, action))

    def value(self, state: tuple) -> float:
        """Optimal expected return from `state` on (0 once the episode is over)."""
        v = self.memo.get(state)
        if v is None:
            if self.rules.over(state):
                v = 0.0
            else:
                v = max(self._q_from(state, branches) for _, branches in self._core_moves(state))
            self.memo[state] = v
        return v

    def q_values(self, state: tuple) -> dict[int, float]:
        return {a: self.q(state, a) for a in self.rules.actions(state)}

    def best_actions(self, state: tuple) -> list[int]:
        qs = self.q_values(state)
        top = max(qs.values())
        return [a for a, v in qs.items() if v >= top - TIE]


class ExactOraclePolicy:
    """The exact oracle as a policy: told everything hidden (it reads `game`), acts optimally.

    One planner per episode's (task, h1, h2 order): memo tables are kept across episodes.
    ``all_waits``: WAIT an action in every state (`Rules`), so that another policy's wait can be valued too.
    """

    name = "exact-oracle"

    def __init__(self, all_waits: bool = False):
        self._planners: dict[tuple, ExactPlanner] = {}
        self.all_waits = all_waits

    def planner(self, spec, profile, order) -> ExactPlanner:
        key = (spec.to_json(), profile, tuple(order))  # a spec's blocks dict makes it unhashable
        if key not in self._planners:
            self._planners[key] = TablePlanner(Rules(spec, profile, order, all_waits=self.all_waits))
        return self._planners[key]

    def reset(self) -> None:
        pass

    def act(self, obs, mask, rng, game=None) -> int:
        if game is None:
            raise ValueError("game: the exact oracle is told the hidden part and needs the true game state")
        best = self.planner(game.spec, game.profile, game.order).best_actions(game.key())
        return int(best[0] if len(best) == 1 else rng.choice(best))


def order_prior(spec: TaskSpec) -> list[tuple[float, tuple[str, ...]]]:
    """The orders h2 may follow in an episode, with their probabilities (the order coin)."""
    if spec.h2 is None or spec.h2.loyalty >= 1.0 or tuple(spec.h2.alt_order) == tuple(spec.order):
        return [(1.0, tuple(spec.order))]
    return [(spec.h2.loyalty, tuple(spec.order)), (1.0 - spec.h2.loyalty, tuple(spec.h2.alt_order))]


def expected_optimal_return(spec: TaskSpec, profile: H1Profile | None = None) -> float:
    """Exact expected return of the exact oracle on `spec` (h1 `profile`, default spec.h1), over h2's order coin."""
    profile = profile or spec.h1
    total = 0.0
    for weight, order in order_prior(spec):
        rules = Rules(spec, profile, order)
        total += weight * TablePlanner(rules).value(rules.start())
    return total


def oracle_returns(spec: TaskSpec, episodes: int, seed: int, oracle: ExactOraclePolicy | None = None) -> np.ndarray:
    """The exact oracle's returns on the episodes `make_rngs(seed)` gives: the same humans' numbers (and
    so the same order coins) as any policy played with that seed, episode for episode."""
    from hhrc_suite.tasks.episode import play
    from hhrc_suite.tasks.rng import make_rngs

    oracle = oracle or ExactOraclePolicy()
    rngs = make_rngs(seed)
    return np.array([play(spec, oracle, rngs.humans, rngs.layout) for _ in range(episodes)])


# Student's t, 97.5% quantile, by degrees of freedom (1..30), then a few points beyond: the 95% error of a mean
# of few runs (a 1.96 normal bound at 2 runs would flag about 15% of policies that merely tie the oracle)
T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t975(dof: int) -> float:
    if dof <= len(T975):
        return T975[max(dof, 1) - 1]
    return 2.021 if dof <= 40 else 2.000 if dof <= 60 else 1.980 if dof <= 120 else 1.960


def beats_oracle(returns, paired_oracle_returns, z: float | None = None) -> tuple[float, bool]:
    """(margin in standard errors, beats?) of a policy over the exact oracle, paired episode by episode.

    E[oracle return] is known exactly, so `value + mean(returns - paired)` estimates the policy's
    expected return without the variance the two share (h2's order coin alone can move a return by
    hundreds); the policy beats the oracle where that difference exceeds `z` standard errors
    (default: Student's t 97.5% quantile for n - 1 degrees of freedom).
    """
    d = np.asarray(returns, dtype=float) - np.asarray(paired_oracle_returns, dtype=float)
    se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else 0.0
    z = t975(len(d) - 1) if z is None else z
    margin = d.mean() / se if se > 0 else (np.inf if d.mean() > 1e-9 else 0.0)
    return float(margin), bool(d.mean() > z * se + 1e-9)


def policy_value(spec: TaskSpec, choose, profile: H1Profile | None = None) -> float:
    """Exact expected return of a policy that reads only the game's state, over h2's order coin.

    `choose(game)` lists the actions the policy picks among uniformly at random (for example
    `OraclePolicy().best_actions`); it must depend on nothing but `game.key()`. Expectimax over the
    Game's own `branches` / `resolve`, memoised on the key: no Monte-Carlo error, so "does this
    policy beat the exact oracle" gets an exact answer.
    """
    from hhrc_suite.tasks.game import Game

    profile = profile or spec.h1
    total = 0.0
    for weight, order in order_prior(spec):
        memo: dict[tuple, float] = {}

        def value(game) -> float:
            key = game.key()
            if key not in memo:
                acts = choose(game) if not game.over else []
                q = 0.0
                for a in acts:
                    for prob, decision in game.branches(a):
                        child = game.fork()
                        reward, _ = child.resolve(a, decision)
                        q += prob * (reward + value(child))
                memo[key] = q / len(acts) if acts else 0.0
            return memo[key]

        total += weight * value(Game(spec, profile, np.zeros(spec.horizon), order=order))
    return total


class TablePlanner:
    """`ExactPlanner`'s values, by backward induction over time with numpy, for the whole task at once.

    Cores (time-free states, see `ExactPlanner`) are enumerated from the start; V[core, t, k] is
    filled for t = horizon - 1 down to 0, every k <= t at once. Same values as `ExactPlanner`
    (a test checks it), at a fraction of the cost on large tasks.
    """

    def __init__(self, rules: Rules):
        self.rules = rules
        helper = ExactPlanner(rules)
        start = rules.start()
        key = lambda s: (s[0], s[1], s[2], s[5], s[6])  # noqa: E731
        index = {key(start): 0}
        cores, rows = [start], []  # rows: (core, action, [(prob, steps, next core index, completed)])
        i = 0
        while i < len(cores):
            state = cores[i]
            if state[2] < len(rules.order):
                for action, branches in helper._core_moves(state):
                    out = []
                    for prob, steps, nc, completed in branches:
                        j = index.get(nc)
                        if j is None:
                            j = index[nc] = len(cores)
                            cores.append((nc[0], nc[1], nc[2], 0, 0, nc[3], nc[4]))
                        out.append((prob, steps, j, completed))
                    rows.append((i, action, out))
            i += 1
        self.index, self.cores = index, cores
        self._build(rows)
        self._solve()

    def _build(self, rows) -> None:
        B = max((len(r[2]) for r in rows), default=1)
        R = len(rows)
        self.row_core = np.array([r[0] for r in rows], dtype=np.int64)
        self.row_action = np.array([r[1] for r in rows], dtype=np.int64)
        self.prob = np.zeros((R, B))
        self.steps = np.ones((R, B), dtype=np.int64)
        self.nxt = np.zeros((R, B), dtype=np.int64)
        self.comp = np.zeros((R, B), dtype=bool)
        for r, (_, _, out) in enumerate(rows):
            for b, (p, s, j, c) in enumerate(out):
                self.prob[r, b], self.steps[r, b], self.nxt[r, b], self.comp[r, b] = p, s, j, c
        self.row_pos = np.array([self.cores[c][2] for c in self.row_core], dtype=np.float64)

    def _solve(self) -> None:
        H, C = self.rules.horizon, len(self.cores)
        self.V = np.zeros((C, H + 1, H + 1))
        if len(self.row_core) == 0:
            return
        order = np.argsort(self.row_core, kind="stable")
        assert np.all(order == np.arange(len(order)))  # rows are grouped by core, in order
        starts = np.flatnonzero(np.r_[True, self.row_core[1:] != self.row_core[:-1]])
        cores_with_rows = self.row_core[starts]
        for t in range(H - 1, -1, -1):
            k = np.arange(t + 1)
            n = np.minimum(self.steps, H - t)[..., None]  # (R, B, 1)
            t1 = t + n
            reward = -(n * (t - k) + n * (n + 1) // 2) / (self.row_pos[:, None, None] + 1.0)
            k1 = np.where(self.comp[..., None], t1, k)
            cont = self.V[self.nxt[..., None], t1, k1]
            q = (self.prob[..., None] * (reward + cont)).sum(axis=1)  # (R, K)
            self.V[cores_with_rows, t, : t + 1] = np.maximum.reduceat(q, starts, axis=0)

    def value(self, state: tuple) -> float:
        core = self.index[(state[0], state[1], state[2], state[5], state[6])]
        return float(self.V[core, state[4], state[3]]) if not self.rules.over(state) else 0.0

    def q_values(self, state: tuple) -> dict[int, float]:
        out = {}
        for a in self.rules.actions(state):
            out[a] = sum(p * (r + self.value(nxt)) for p, r, nxt in self.rules.transitions(state, a))
        return out

    def best_actions(self, state: tuple) -> list[int]:
        qs = self.q_values(state)
        top = max(qs.values())
        return [a for a, v in qs.items() if v >= top - TIE]
