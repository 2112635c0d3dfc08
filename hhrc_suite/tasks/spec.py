"""The task specification: blocks, sub-goals, h2's order, horizon, h1's profile.

A `TaskSpec` is plain data. It reads and writes JSON of exactly this shape::

    {"name": "two-towers",
     "blocks": {"red": 3, "blue": 2, "green": 2, "yellow": 1},
     "subgoals": [{"name": "base", "needs": [{"colors": ["red"], "count": 2}]},
                  {"name": "left", "needs": [{"colors": ["blue", "green"], "count": 2}]},
                  {"name": "top",  "needs": [{"colors": ["yellow", "red"], "count": 1}]}],
     "order": ["base", "left", "top"],
     "horizon": 40,
     "h1": {"drop_repeat": 0.05, "drop_switch": 0.3,          # optional
            "hesitate": 0.05, "fatigue": 0.6, "mispass": 0.03, "confusion": 0.8},
     "h2": {"alt_order": ["left", "base", "top"], "loyalty": 0.7,   # optional
            "disliked": ["green"], "pickiness": 0.5}}

An `h1` with only `drop_repeat`/`drop_switch` (the legacy form) is read with
hesitate = mispass = fatigue = confusion = 0: such an h1 never hesitates or
mis-passes, and the task plays exactly the episodes it played before. No `h2`
means loyalty 1 (always `order`) and no disliked colors.

Every way a spec can be unplayable raises `TaskSpecError` (a `ValueError`)
whose message starts with the field that is wrong.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# The palette. Index i of a color is its action id and its slot in observations.
COLOR_NAMES: tuple[str, ...] = ("red", "green", "blue", "yellow", "orange", "purple", "cyan", "white")
COLOR_INDEX: dict[str, int] = {name: i for i, name in enumerate(COLOR_NAMES)}
MAX_COLORS = len(COLOR_NAMES)

# Bounds that fix the (padded) observation and action spaces.
MAX_SUBGOALS = 4  # sub-goal slots of the default spaces (observation.DEFAULT_LAYOUT); larger layouts pad further
MAX_SPEC_SUBGOALS = 8  # a spec may have this many; play it in an env built with a layout that large
MAX_NEEDS_PER_SUBGOAL = 2
MAX_BLOCKS_PER_COLOR = 8


class TaskSpecError(ValueError):
    """A task specification that cannot be played. The message names the field."""


H1_PROBABILITIES = ("drop_repeat", "drop_switch", "hesitate", "mispass")
H1_RATES = ("fatigue", "confusion")
H1_FIELDS = H1_PROBABILITIES + H1_RATES
RATE_BOUND = 5.0  # logit change per unit of state; beyond it a probability jumps from ~0 to ~1 in one step


def _check_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TaskSpecError(f"{where}: expected a number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class H1Profile:
    """h1's error model (the formulas are in `hhrc_suite.tasks.humans`).

    drop_repeat, drop_switch: probability of a drop after a handover of the same / another color.
    hesitate: probability of a hesitation when h1 is rested; `fatigue` adds to its logit per
        handover since the robot last waited.
    mispass: probability of a mis-pass when one color is in play (on the robot's side);
        `confusion` adds to its logit per further color in play.
    A legacy profile (only the two drop probabilities) has the other four at 0: it never
    hesitates or mis-passes and plays exactly as before.
    """

    drop_repeat: float
    drop_switch: float
    hesitate: float = 0.0
    mispass: float = 0.0
    fatigue: float = 0.0
    confusion: float = 0.0

    def __post_init__(self) -> None:
        for name in H1_PROBABILITIES:
            value = _check_number(getattr(self, name), f"h1.{name}")
            if not 0.0 <= value < 1.0:
                raise TaskSpecError(f"h1.{name}: must lie in [0, 1), got {value!r}")
        for name in H1_RATES:
            value = _check_number(getattr(self, name), f"h1.{name}")
            if abs(value) > RATE_BOUND:
                raise TaskSpecError(f"h1.{name}: must lie in [-{RATE_BOUND}, {RATE_BOUND}], got {value!r}")

    @property
    def is_legacy(self) -> bool:
        """Only the drop probabilities are set (the game before several kinds of mistake)."""
        return self.hesitate == 0.0 and self.mispass == 0.0

    def to_dict(self) -> dict[str, float]:
        out = {"drop_repeat": float(self.drop_repeat), "drop_switch": float(self.drop_switch)}
        if not self.is_legacy or self.fatigue or self.confusion:
            out.update({name: float(getattr(self, name)) for name in H1_FIELDS[2:]})
        return out


@dataclass(frozen=True)
class H2Traits:
    """h2's hidden traits, constant over a task, not revealed by one episode.

    alt_order: the other order h2 follows in an episode with probability 1 - loyalty
        (drawn once per episode); with loyalty 1 it is never used.
    disliked: colors h2 dislikes: a fitting block of one is refused with probability `pickiness`.
    """

    alt_order: tuple[str, ...]
    loyalty: float = 1.0
    disliked: tuple[str, ...] = ()
    pickiness: float = 0.0

    def __post_init__(self) -> None:
        loyalty = _check_number(self.loyalty, "h2.loyalty")
        if not 0.0 < loyalty <= 1.0:
            raise TaskSpecError(f"h2.loyalty: must lie in (0, 1], got {self.loyalty!r}")
        pick = _check_number(self.pickiness, "h2.pickiness")
        if not 0.0 <= pick < 1.0:
            raise TaskSpecError(f"h2.pickiness: must lie in [0, 1), got {self.pickiness!r}")
        for c in self.disliked:
            if c not in COLOR_INDEX:
                raise TaskSpecError(f"h2.disliked: unknown color {c!r} (palette: {', '.join(COLOR_NAMES)})")

    def to_dict(self) -> dict[str, Any]:
        return {"alt_order": list(self.alt_order), "loyalty": float(self.loyalty),
                "disliked": list(self.disliked), "pickiness": float(self.pickiness)}


@dataclass(frozen=True)
class Need:
    """`count` blocks, each of any of the allowed `colors`."""

    colors: tuple[str, ...]
    count: int


@dataclass(frozen=True)
class Subgoal:
    name: str
    needs: tuple[Need, ...]

    # Derived once per sub-goal (its fields are immutable): every episode's rules and observation read them.
    @functools.cached_property
    def size(self) -> int:
        """Number of blocks the sub-goal takes."""
        return sum(need.count for need in self.needs)

    @functools.cached_property
    def need_color_ids(self) -> tuple[tuple[int, ...], ...]:
        """Per need, the palette indices of the colors it allows."""
        return tuple(tuple(COLOR_INDEX[c] for c in nd.colors) for nd in self.needs)

    @functools.cached_property
    def need_masks(self) -> tuple[int, ...]:
        """Per need, a bit mask of the colors it allows (bit i: palette color i)."""
        return tuple(sum(1 << i for i in ids) for ids in self.need_color_ids)


@dataclass(frozen=True)
class TaskSpec:
    name: str
    blocks: dict[str, int]
    subgoals: tuple[Subgoal, ...]
    order: tuple[str, ...]
    horizon: int
    h1: H1Profile | None = None
    # Not part of the JSON: free-form tags a distribution attaches (e.g. its split).
    meta: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    h2: H2Traits | None = None

    def __post_init__(self) -> None:
        validate(self)

    # ---- derived quantities used by the rules -------------------------------------
    @property
    def subgoal_index(self) -> dict[str, int]:
        return {sg.name: i for i, sg in enumerate(self.subgoals)}

    @functools.cached_property
    def order_indices(self) -> tuple[int, ...]:
        """h2's order as indices into `subgoals` (computed once: both are tuples)."""
        index = self.subgoal_index
        return tuple(index[name] for name in self.order)

    @property
    def min_steps(self) -> int:
        """Handovers needed when nothing goes wrong: one per block of the structure."""
        return sum(sg.size for sg in self.subgoals)

    def with_h1(self, h1: H1Profile | None) -> "TaskSpec":
        return TaskSpec(self.name, dict(self.blocks), self.subgoals, self.order, self.horizon, h1, dict(self.meta),
                        self.h2)

    def with_h2(self, h2: H2Traits | None) -> "TaskSpec":
        return TaskSpec(self.name, dict(self.blocks), self.subgoals, self.order, self.horizon, self.h1,
                        dict(self.meta), h2)

    @property
    def is_legacy(self) -> bool:
        """No h2 traits and a legacy (or no) h1: plays exactly as the game before the new humans."""
        return self.h2 is None and (self.h1 is None or self.h1.is_legacy)

    # ---- JSON -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "blocks": {color: int(n) for color, n in self.blocks.items()},
            "subgoals": [
                {"name": sg.name, "needs": [{"colors": list(nd.colors), "count": nd.count} for nd in sg.needs]}
                for sg in self.subgoals
            ],
            "order": list(self.order),
            "horizon": self.horizon,
        }
        if self.h1 is not None:
            out["h1"] = self.h1.to_dict()
        if self.h2 is not None:
            out["h2"] = self.h2.to_dict()
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def to_file(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json() + "\n")

    @classmethod
    def from_dict(cls, data: Any) -> "TaskSpec":
        return _parse(data)

    @classmethod
    def from_json(cls, text: str) -> "TaskSpec":
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise TaskSpecError(f"file: not valid JSON ({err})") from None
        return _parse(data)

    @classmethod
    def from_file(cls, path: str | Path) -> "TaskSpec":
        try:
            raw = Path(path).read_bytes()
        except OSError as err:
            raise TaskSpecError(f"file: cannot read {str(path)!r} ({err.strerror or err})") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise TaskSpecError(f"file: {str(path)!r} is not UTF-8 text, so not JSON") from None
        return cls.from_json(text)


# ---- parsing ------------------------------------------------------------------------
_TOP_FIELDS = {"name", "blocks", "subgoals", "order", "horizon", "h1", "h2"}


def _expect(value: Any, kind: type | tuple[type, ...], where: str, what: str) -> Any:
    # bool is an int in Python; a JSON `true` is never a valid count.
    if isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,)):
        raise TaskSpecError(f"{where}: expected {what}, got {value!r}")
    if not isinstance(value, kind):
        raise TaskSpecError(f"{where}: expected {what}, got {type(value).__name__} {value!r}")
    return value


def _check_keys(obj: dict, required: tuple[str, ...], allowed: set[str], where: str) -> None:
    """Every required key present, no key outside `allowed`; `where` prefixes the field in messages."""
    prefix = f"{where}." if where else ""
    for key in required:
        if key not in obj:
            raise TaskSpecError(f"{prefix}{key}: missing field")
    unknown = set(obj) - allowed
    if unknown:
        raise TaskSpecError(f"{prefix}{sorted(unknown)[0]}: unknown field (allowed: {sorted(allowed)})")


def _parse(data: Any) -> TaskSpec:
    _expect(data, dict, "spec", "a JSON object")
    _check_keys(data, ("name", "blocks", "subgoals", "order", "horizon"), _TOP_FIELDS, "")
    name = _expect(data["name"], str, "name", "a string")
    blocks_raw = _expect(data["blocks"], dict, "blocks", "an object of color: count")
    blocks = {}
    for color, count in blocks_raw.items():
        blocks[color] = _expect(count, int, f"blocks.{color}", "an integer count")
    subgoals = []
    for i, sg in enumerate(_expect(data["subgoals"], list, "subgoals", "a list")):
        where = f"subgoals[{i}]"
        _expect(sg, dict, where, "an object with 'name' and 'needs'")
        _check_keys(sg, ("name", "needs"), {"name", "needs"}, where)
        sg_name = _expect(sg["name"], str, f"{where}.name", "a string")
        needs = []
        for j, nd in enumerate(_expect(sg["needs"], list, f"{where}.needs", "a list")):
            nwhere = f"{where}.needs[{j}]"
            _expect(nd, dict, nwhere, "an object with 'colors' and 'count'")
            _check_keys(nd, ("colors", "count"), {"colors", "count"}, nwhere)
            colors = _expect(nd["colors"], list, f"{nwhere}.colors", "a list of color names")
            for k, c in enumerate(colors):
                _expect(c, str, f"{nwhere}.colors[{k}]", "a color name")
            count = _expect(nd["count"], int, f"{nwhere}.count", "an integer")
            needs.append(Need(tuple(colors), count))
        subgoals.append(Subgoal(sg_name, tuple(needs)))
    order = _expect(data["order"], list, "order", "a list of sub-goal names")
    for k, o in enumerate(order):
        _expect(o, str, f"order[{k}]", "a sub-goal name")
    horizon = _expect(data["horizon"], int, "horizon", "an integer")
    h1 = h2 = None
    if data.get("h1") is not None:
        h1_raw = _expect(data["h1"], dict, "h1", "an object with drop_repeat and drop_switch")
        _check_keys(h1_raw, ("drop_repeat", "drop_switch"), set(H1_FIELDS), "h1")
        h1 = H1Profile(**h1_raw)
    if data.get("h2") is not None:
        h2_raw = _expect(data["h2"], dict, "h2", "an object with alt_order, loyalty, disliked, pickiness")
        _check_keys(h2_raw, ("alt_order",), {"alt_order", "loyalty", "disliked", "pickiness"}, "h2")
        alt = _expect(h2_raw["alt_order"], list, "h2.alt_order", "a list of sub-goal names")
        disliked = _expect(h2_raw.get("disliked", []), list, "h2.disliked", "a list of color names")
        for k, c in enumerate(disliked):
            _expect(c, str, f"h2.disliked[{k}]", "a color name")
        h2 = H2Traits(tuple(alt), h2_raw.get("loyalty", 1.0), tuple(disliked), h2_raw.get("pickiness", 0.0))
    return TaskSpec(name, blocks, tuple(subgoals), tuple(order), horizon, h1, h2=h2)


def prevalidated(cls, **fields):
    """An instance of the frozen dataclass `cls` (TaskSpec, H1Profile, ...) with every field given, without
    its checks: only for a sampler whose every output passes them by construction (`TaskDistribution.sample`;
    tests check its outputs pass `validate`)."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


# ---- validation ---------------------------------------------------------------------
def validate(spec: TaskSpec) -> None:
    """Raise `TaskSpecError` naming the field if `spec` cannot be played."""
    if not isinstance(spec.name, str) or not spec.name:
        raise TaskSpecError("name: must be a non-empty string")
    if not isinstance(spec.blocks, dict) or not spec.blocks:
        raise TaskSpecError("blocks: must name at least one color")
    for color, count in spec.blocks.items():
        if color not in COLOR_INDEX:
            raise TaskSpecError(f"blocks.{color}: unknown color (palette: {', '.join(COLOR_NAMES)})")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise TaskSpecError(f"blocks.{color}: count must be an integer >= 1, got {count!r}")
        if count > MAX_BLOCKS_PER_COLOR:
            raise TaskSpecError(f"blocks.{color}: at most {MAX_BLOCKS_PER_COLOR} blocks of a color, got {count}")
    if not spec.subgoals:
        raise TaskSpecError("subgoals: need at least one sub-goal")
    if len(spec.subgoals) > MAX_SPEC_SUBGOALS:
        raise TaskSpecError(f"subgoals: at most {MAX_SPEC_SUBGOALS} sub-goals, got {len(spec.subgoals)}")
    names = [sg.name for sg in spec.subgoals]
    for i, sg in enumerate(spec.subgoals):
        where = f"subgoals[{i}]"
        if not isinstance(sg.name, str) or not sg.name:
            raise TaskSpecError(f"{where}.name: must be a non-empty string")
        if sg.name in names[:i]:
            raise TaskSpecError(f"{where}.name: duplicate sub-goal name {sg.name!r}")
        if not sg.needs:
            raise TaskSpecError(f"{where}.needs: need at least one requirement")
        if len(sg.needs) > MAX_NEEDS_PER_SUBGOAL:
            raise TaskSpecError(f"{where}.needs: at most {MAX_NEEDS_PER_SUBGOAL} requirements, got {len(sg.needs)}")
        for j, nd in enumerate(sg.needs):
            nwhere = f"{where}.needs[{j}]"
            if not nd.colors:
                raise TaskSpecError(f"{nwhere}.colors: need at least one color")
            for c in nd.colors:
                if c not in COLOR_INDEX:
                    raise TaskSpecError(f"{nwhere}.colors: unknown color {c!r} (palette: {', '.join(COLOR_NAMES)})")
            if len(set(nd.colors)) != len(nd.colors):
                raise TaskSpecError(f"{nwhere}.colors: a color is listed twice")
            if isinstance(nd.count, bool) or not isinstance(nd.count, int) or nd.count < 1:
                raise TaskSpecError(f"{nwhere}.count: must be an integer >= 1, got {nd.count!r}")
            if nd.count > MAX_BLOCKS_PER_COLOR:
                raise TaskSpecError(f"{nwhere}.count: at most {MAX_BLOCKS_PER_COLOR}, got {nd.count}")
    order = list(spec.order)
    if sorted(order) != sorted(names):
        missing = sorted(set(names) - set(order))
        extra = sorted(set(order) - set(names))
        dup = sorted({o for o in order if order.count(o) > 1})
        detail = "; ".join(
            part
            for part in (
                f"missing {missing}" if missing else "",
                f"unknown {extra}" if extra else "",
                f"repeated {dup}" if dup else "",
            )
            if part
        )
        raise TaskSpecError(f"order: must be a permutation of the sub-goal names ({detail})")
    short = unsatisfiable_needs(spec)
    if short:
        raise TaskSpecError(f"blocks: the blocks cannot satisfy all needs together ({short})")
    if isinstance(spec.horizon, bool) or not isinstance(spec.horizon, int):
        raise TaskSpecError(f"horizon: must be an integer, got {spec.horizon!r}")
    if spec.horizon < spec.min_steps:
        raise TaskSpecError(
            f"horizon: {spec.horizon} is shorter than the theoretical minimum of {spec.min_steps} handovers"
        )
    if spec.h1 is not None and not isinstance(spec.h1, H1Profile):
        raise TaskSpecError(f"h1: expected an H1Profile, got {type(spec.h1).__name__}")
    if spec.h2 is not None:
        if not isinstance(spec.h2, H2Traits):
            raise TaskSpecError(f"h2: expected an H2Traits, got {type(spec.h2).__name__}")
        if sorted(spec.h2.alt_order) != sorted(names):
            raise TaskSpecError(f"h2.alt_order: must be a permutation of the sub-goal names, got {list(spec.h2.alt_order)}")


def unsatisfiable_needs(spec: TaskSpec) -> str:
    """'' if one assignment of blocks to needs satisfies every need, else a reason.

    A bipartite b-matching (blocks of a color -> needs that allow the color),
    solved as a max flow; sizes are tiny (at most 8 colors, 8 needs).
    """
    needs = [(nd.colors, nd.count) for sg in spec.subgoals for nd in sg.needs]
    wanted = sum(count for _, count in needs)
    if all(spec.blocks.get(c, 0) >= sum(n for cs, n in needs if c in cs) for cs, _ in needs for c in cs):
        return ""  # every color covers all demand on it: trivially satisfiable, skip the flow
    got = max_assignable(dict(spec.blocks), needs)
    return "" if got == wanted else f"needs {wanted} blocks in all, at most {got} can be assigned"


def max_assignable(supply: dict[str, int], needs: list[tuple[tuple[str, ...], int]]) -> int:
    """Maximum number of need units that the supply of colored blocks can fill."""
    colors = [c for c, n in supply.items() if n > 0]
    # Nodes: 0 source, 1..C colors, C+1..C+N needs, C+N+1 sink.
    n_c, n_n = len(colors), len(needs)
    size = n_c + n_n + 2
    sink = size - 1
    cap = [[0] * size for _ in range(size)]
    for i, c in enumerate(colors):
        cap[0][1 + i] = supply[c]
        for j, (allowed, _) in enumerate(needs):
            if c in allowed:
                cap[1 + i][1 + n_c + j] = supply[c]
    for j, (_, count) in enumerate(needs):
        cap[1 + n_c + j][sink] = count
    flow = 0
    while True:  # Edmonds-Karp: breadth-first augmenting paths
        parent = [-1] * size
        parent[0] = 0
        queue = [0]
        for u in queue:
            for v in range(size):
                if parent[v] < 0 and cap[u][v] > 0:
                    parent[v] = u
                    queue.append(v)
        if parent[sink] < 0:
            return flow
        push, v = math.inf, sink
        while v != 0:
            push = min(push, cap[parent[v]][v])
            v = parent[v]
        v = sink
        while v != 0:
            cap[parent[v]][v] -= push
            cap[v][parent[v]] += push
            v = parent[v]
        flow += push
