"""Scripted human motion: a :class:`HumanScript` is a budgeted sequence of :class:`Stage` s.

A stage starts some hand motions (min-jerk, by :class:`~hhrc_suite.models.hands.HandDriver`),
waits for them and for an optional condition, then runs an action (a grasp, a release, a check).
Every script has a step budget, so a human never hangs: past it the script fails with
``human_timeout``.
"""

from __future__ import annotations

HUMAN_TIMEOUT = "human_timeout"
# the humans' mid-air motions take this fraction of the control steps their stages ask for (rounded, at
# least 1): 1.0 was the pace of every act before 2026-12-24, when the longest oracle episodes (4,000
# control steps, 58% of them the arm holding while the humans acted) took 36 s; a stage that reaches
# onto a block until it touches (``stop_early``) keeps its steps (< 1 mm a step at the touch)
HUMAN_PACE = 0.6


def paced(steps: int, stage) -> int:
    """The control steps a motion of ``stage`` asked to take ``steps`` takes at ``HUMAN_PACE``."""
    if stage.stop_early is not None or not stage.paced:
        return int(steps)
    return max(1, int(round(steps * HUMAN_PACE)))


class Stage:
    """One stage of a human script: start some hand motions, wait for them, then do ``then()``.

    ``moves``: {hand: callable() -> (pos, quat, steps)} evaluated when the stage starts (targets
    depend on where things are then). ``until``: extra condition to end the stage, waited for at
    most ``max_wait`` steps after the motions end (then the stage ends anyway); with ``stop_early``
    checked during the motions too, which stop where the hands are when it holds (``True``, or that
    plus an offset in world m, e.g. to keep pressing a touched block 0.5 mm).
    """

    def __init__(self, name, moves=None, then=None, until=None, min_wait=0, max_wait=0, stop_early=False, paced=True):
        self.name, self.moves, self.then = name, moves or {}, then
        self.paced = bool(paced)  # its motions at HUMAN_PACE (False: the steps asked for)
        self.until, self.min_wait, self.max_wait = until, int(min_wait), int(max_wait)
        # ``until`` true mid-motion stops the hands where they are (an offset: that far from there)
        self.stop_early = None if stop_early is False else (0.0, 0.0, 0.0) if stop_early is True else stop_early

    def budget(self) -> int:
        return 2 + self.max_wait + self.min_wait + 40 * len(self.moves)


class HumanScript:
    """A budgeted sequence of :class:`Stage` s, advanced once per control step.

    The env calls :meth:`advance` before the hands are stepped and :meth:`after_step` after;
    a failure (``failed``) is handed over once by :meth:`take_failure`, which also ends the script.
    """

    def __init__(self, name, stages, block=None, tail_from=None):
        self.name, self.stages, self.block = name, list(stages), block
        # stages from this one on (an index, or a stage's name) move only a hand out of the robot's way:
        # the robot may go on meanwhile
        self.tail_from = [s.name for s in self.stages].index(tail_from) if isinstance(tail_from, str) else tail_from
        self.stage_index = 0
        self.steps = 0
        self.budget = sum(s.budget() for s in self.stages) + 10
        self.started = False  # the current stage's motions have been started
        self.waited = 0
        self.moving: list = []
        self.failed: str | None = None

    @property
    def done(self) -> bool:
        return self.stage_index >= len(self.stages) or self.failed is not None

    @property
    def stage_name(self) -> str | None:
        """The running stage's name; None once the script is done."""
        return None if self.done else self.stages[self.stage_index].name

    @property
    def in_tail(self) -> bool:
        """Running its tail (:class:`ScriptRunner` keeps it going while a new script starts)."""
        return self.tail_from is not None and self.stage_index >= self.tail_from and not self.done

    def fail(self, reason: str) -> None:
        self.failed = reason

    def take_failure(self) -> str | None:
        """The failure reason (None if none), reported once; the script ends."""
        reason, self.failed = self.failed, None
        if reason is not None:
            self.stage_index = len(self.stages)
        return reason

    def advance(self, drivers: dict) -> None:
        """Start the current stage's motions (``drivers``: hand name -> HandDriver)."""
        if self.done:
            return
        self.steps += 1
        if self.steps > self.budget:
            self.fail(HUMAN_TIMEOUT)
            return
        stage = self.stages[self.stage_index]
        if not self.started:
            self.started, self.waited = True, 0
            self.moving = []
            for hand, target in stage.moves.items():
                pos, quat, steps = target()
                drivers[hand].move_to(pos, quat, steps=paced(steps, stage))
                self.moving.append(drivers[hand])

    def after_step(self) -> None:
        """End the stage if its motions (and waits) are done."""
        if self.done or not self.started:
            return
        stage = self.stages[self.stage_index]
        if stage.stop_early is not None and not all(d.done for d in self.moving) and stage.until():
            for d in self.moving:
                d.stop(stage.stop_early)
        if not all(d.done for d in self.moving):
            return
        self.waited += 1
        if self.waited <= stage.min_wait:
            return
        if stage.until is not None and not stage.until() and self.waited <= stage.min_wait + stage.max_wait:
            return
        if stage.then is not None:
            stage.then()
        self.stage_index += 1
        self.started = False


class ScriptRunner:
    """The humans' current script, and the tails of earlier ones that go on while it runs.

    :meth:`start` makes a script current; one in its tail (``HumanScript.in_tail``: h2 going back to
    rest after setting a block down) keeps running beside it, so the robot need not wait for it.
    """

    def __init__(self):
        self.current: HumanScript | None = None
        self.tails: list[HumanScript] = []

    def start(self, script: HumanScript | None) -> None:
        if self.current is not None and self.current.in_tail:
            self.tails.append(self.current)
        self.current = script

    def busy(self, with_tails: bool = False) -> bool:
        """A script acts (not only a tail) or, ``with_tails``, any hand still moves for one."""
        cur = self.current
        if cur is not None and not cur.done and not cur.in_tail:
            return True
        return with_tails and (cur is not None and not cur.done or any(not t.done for t in self.tails))

    @property
    def tails_running(self) -> bool:
        return any(not t.done for t in self.tails)

    def moves_hand(self, hand: str) -> bool:
        """Whether a running script (current or tail) has a motion of ``hand`` still to come or going on."""
        scripts = self.tails + ([self.current] if self.current is not None else [])
        return any(not s.done and any(hand in st.moves for st in s.stages[s.stage_index:]) for s in scripts)

    def advance(self, drivers: dict) -> None:
        for s in self.tails + ([self.current] if self.current is not None else []):
            s.advance(drivers)

    def after_step(self) -> list[str]:
        """End the stages whose motions are done; the failures reported this step (each once)."""
        failures = []
        for s in self.tails + ([self.current] if self.current is not None else []):
            s.after_step()
            reason = s.take_failure()
            if reason is not None:
                failures.append(reason)
        self.tails = [t for t in self.tails if not t.done]
        if self.current is not None and self.current.done:
            self.current = None
        return failures
