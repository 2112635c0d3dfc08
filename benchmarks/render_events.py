"""Frames of every event kind of the physics body (``hhrc/Build-v0``), for docs/events.md.

    MUJOCO_GL=egl nice -n 19 .venv/bin/python benchmarks/render_events.py --out docs/events [--seed 0] [--kinds drop,pass]

One short episode per scenario, each a small task whose h1 / h2 parameters make its event all but
certain at the first handover (``SCENARIOS``), played with fixed actions and seed through the
existing render path (:func:`hhrc_suite.environments.render.record`, the one ``hhrc-render`` uses)
with no frames taken while it plays: after every control step the hook notes the humans' script and
stage (``HHRCBuild.script``) and saves the MuJoCo state (qpos, mocap poses). After the episode the
event finder (:func:`find_frames`, pure Python) picks, for each event kind, the control steps of
its act (stages of the act's script, from the game core's event and the env's log of changes of
holder); only those states are put back into the simulation and rendered (``BuildEnv.render_frame``).
Each kind gets a strip of 3 frames (4 for a mis-pass), ``OUT/<kind>.png``, with its stage and control
step written on each frame, and ``OUT/events.json`` lists what was found (steps, stages, the core's event).

If an act's stages are renamed, the finder falls back to frames spread over the act's span (and says
so in events.json and on the frame), so the script still renders after the acts change.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

KINDS = ("handover", "pass", "place", "stack", "hesitation", "drop", "refusal", "mispass")

_TASK = {  # two red blocks for one two-block tower, a blue one that fits nothing
    "blocks": {"red": 2, "blue": 1},
    "subgoals": [{"name": "tower", "needs": [{"colors": ["red"], "count": 2}]}],
    "order": ["tower"],
    "horizon": 10,
}
_CALM = {"drop_repeat": 0.0, "drop_switch": 0.0}
# scenario: (task changes, the colors handed over in order, the kinds it shows)
SCENARIOS = {
    "build": ({"h1": _CALM}, ["red", "red"], ("handover", "pass", "place", "stack")),
    "hesitation": ({"h1": {**_CALM, "hesitate": 0.9999, "mispass": 0.0}}, ["red"], ("hesitation",)),
    "drop": ({"h1": {"drop_repeat": 0.9999, "drop_switch": 0.9999}}, ["red"], ("drop",)),
    # h2 dislikes red (a new trait of h2): the fitting red block is refused
    "refusal": ({"h1": _CALM,
                 "h2": {"alt_order": ["tower"], "loyalty": 1.0, "disliked": ["red"], "pickiness": 0.9999}},
                ["red"], ("refusal",)),
    "mispass": ({"h1": {**_CALM, "hesitate": 0.0, "mispass": 0.9999}}, ["red"], ("mispass",)),
}

# per kind: which event of the core it is, and its frames as (stage, where in the stage, offset in control steps);
# stage None: relative to the change of holder that starts the act (robot -> h1)
FRAMES = {
    "handover": (None, [(None, "at", -14), (None, "at", 0), (None, "at", 8)]),
    "pass": ("placed", [("h2_reaches", "mid", 0), ("take", "end", 0), ("h2_lifts", "end", 0)]),
    "place": ("placed_level0", [("carry", "mid", 0), ("lower", "end", 0), ("rise", "end", 0)]),
    "stack": ("placed_level1", [("carry", "mid", 0), ("lower", "end", 0), ("rise", "end", 0)]),
    "hesitation": ("hesitated", [("robot_lets_go", "end", 0), ("hesitate", "mid", 0), ("to_pass", "end", 0)]),
    "drop": ("dropped", [("lower", "start", 0), ("let_go", "end", 1), ("rise", "end", 0)]),
    "refusal": ("refused", [("h2_reaches", "end", 0), ("pushes_back", "end", 0), ("h2_lets_it_be", "end", 0),
                            ("let_go", "end", 0)]),
    "mispass": ("mispassed", [("h1_back", "end", 0), ("h2_lifts", "end", 0), ("h2_rises", "end", 0), ("h1_lifts", "end", 0)]),
}
# the drop as a fumble (the default; human_acts.FUMBLE off, HHRC_FUMBLE=0: the put-down's stages above)
FUMBLE_FRAMES = ("dropped", [("turn", "start", 0), ("slips", "start", 0), ("lands", "end", 0)])
PUT_DOWN_FRAMES = FRAMES["drop"]
FRAMES["drop"] = FUMBLE_FRAMES
# the fumble at the pass point (human_fumble.FUMBLE_AT "pass", HHRC_FUMBLE_AT=pass): at the pass point, falling,
# lying where it fell, put back by h1 on the robot's side
PASS_FUMBLE_FRAMES = ("dropped", [("to_pass", "end", 0), ("slips", "start", 0), ("lands", "end", 0), ("rise", "end", 0)])
# the refusal as a put-down without an offer (human_acts.HAND_BACK off, HHRC_HAND_BACK=0: before 2026-12-24's ninth session)
HAND_BACK_FRAMES = FRAMES["refusal"]
REFUSAL_PUT_DOWN_FRAMES = ("refused", [("turn_over", "mid", 0), ("carry", "mid", 0), ("let_go", "end", 0)])
# per kind: (camera, render size as multiples of the frame's width and height, center of the frame in that
# render as fractions); the frame is cut out of the larger render: a zoom on part of an existing camera's view
_BUILD_AREA = ("hhrc_handover", (3.375, 1.5), (0.73, 0.42))  # h2's towers, at the right of the pass-point view
_ROBOT_AREA = ("sideview", (1.5, 1.5), (0.5, 0.62))  # the robot's block area from the side, h1 over it
_PASS_POINT = ("hhrc_handover", (1.5, 1.5), (0.66, 0.36))  # where h2 takes the block from h1's palm
DEFAULT_VIEW = ("hhrc_handover", (1.0, 1.0), (0.5, 0.5))  # the pass point and h1's side of the table
_OVERVIEW = ("hhrc_overview", (2.2, 2.2), (0.47, 0.45))  # from above: the offer at the pass point, h2 pushing it back, the put-down
_FUMBLE_VIEW = ("hhrc_overview", (2.0, 2.0), (0.42, 0.5))  # the fumbled block lands beyond h1's hand, hidden from the side
# FRAMES and VIEWS as they are for the fumble beside a spot and the hand back; ``use_flags`` sets them for the acts
# physics_flags() names (main() calls it: the frames of the acts that play)
VIEWS = {"pass": _PASS_POINT, "place": _BUILD_AREA, "stack": _BUILD_AREA, "drop": _FUMBLE_VIEW, "refusal": _OVERVIEW}


def use_flags(flags: dict) -> None:
    """Set the drop's and the refusal's frames and views (FRAMES, VIEWS) for the acts ``flags`` names
    (``environments.flags.physics_flags()``: ``FUMBLE``, ``FUMBLE_AT_PASS``, ``HAND_BACK``)."""
    FRAMES["drop"], VIEWS["drop"] = (FUMBLE_FRAMES, _FUMBLE_VIEW) if flags["FUMBLE"] else (PUT_DOWN_FRAMES, _ROBOT_AREA)
    if flags["FUMBLE"] and flags.get("FUMBLE_AT_PASS", False):  # from above: the pass point and the robot's area
        FRAMES["drop"], VIEWS["drop"] = PASS_FUMBLE_FRAMES, _OVERVIEW
    FRAMES["refusal"], VIEWS["refusal"] = ((HAND_BACK_FRAMES, _OVERVIEW) if flags["HAND_BACK"]
                                           else (REFUSAL_PUT_DOWN_FRAMES, _ROBOT_AREA))


def view_frame(env, kind: str, width: int, height: int):
    """The frame of ``kind``'s view (VIEWS) of the simulation's current state, ``height`` x ``width``."""
    camera, (fw, fh), (cx, cy) = VIEWS.get(kind, DEFAULT_VIEW)
    rw, rh = round(width * fw), round(height * fh)
    img = env.unwrapped.render_frame(camera, rw, rh)
    x0 = min(max(0, round(cx * rw - width / 2)), rw - width)
    y0 = min(max(0, round(cy * rh - height / 2)), rh - height)
    return img[y0 : y0 + height, x0 : x0 + width]


def task_for(scenario: str) -> dict:
    """The TaskSpec JSON (a dict) of ``scenario``."""
    changes, _, _ = SCENARIOS[scenario]
    return {"name": f"events-{scenario}", **_TASK, **changes}


# ---- the event finder (pure Python: reads what the hook and the env logged) ----------------------------------
def act_spans(timeline: list[dict]) -> list[dict]:
    """The humans' scripts as they ran: ``{"uid", "name", "block", "start", "end", "stages": {name: (first, last)}}``
    from the timeline's entries (``{"step", "uid", "script", "block", "stage"}``, one a control step)."""
    spans: dict[int, dict] = {}
    for e in timeline:
        if e["uid"] is None:
            continue
        s = spans.setdefault(e["uid"], {"uid": e["uid"], "name": e["script"], "block": e["block"],
                                        "start": e["step"], "end": e["step"], "stages": {}})
        s["end"] = e["step"]
        if e["stage"] is not None:
            first, _ = s["stages"].get(e["stage"], (e["step"], e["step"]))
            s["stages"][e["stage"]] = (first, e["step"])
    return sorted(spans.values(), key=lambda s: s["start"])


def _matches(kind_event: str, ev: dict) -> bool:
    out = ev["outcome"]
    if kind_event == "placed":
        return out == "placed"
    if kind_event.startswith("placed_level"):
        level = int(kind_event[len("placed_level"):])
        return out == "placed" and (ev.get("level") == level if level == 0 else (ev.get("level") or 0) >= level)
    if kind_event == "hesitated":
        return bool(ev.get("hesitated"))
    if kind_event == "refused":
        return out == "refused" and not ev.get("hesitated")
    return out == kind_event


def find_frames(kind: str, record: dict) -> dict | None:
    """The control steps to render for event ``kind`` in an episode's ``record`` (None: not in it).

    ``record``: ``timeline`` (the hook's entries), ``events`` (the core's events, each ``{"step", "block",
    "outcome", "hesitated", "completed", "level"}``, ``step`` the control step it was resolved in) and
    ``transfers`` (``HHRCBuild.transfers``). Returns ``{"steps", "labels", "fallback", "event"}``: each frame at
    its stage (start, middle or end) plus an offset; where a stage is missing (an act renamed), as many
    frames spread over the act's span instead (``fallback`` True)."""
    which, wanted = FRAMES[kind]
    n = len(wanted)
    last = max((e["step"] for e in record["timeline"]), default=0)
    if which is None:  # the robot hands a block to h1: the first change of holder from the robot
        t = next((tr for tr in record["transfers"] if tr["from"] == "robot"), None)
        if t is None:
            return None
        steps = [min(max(1, t["step"] + off), last) for _, _, off in wanted]
        labels = [("before h1 takes it" if off < 0 else "after h1 took it") + f" ({off:+d})" if off else "h1 takes it"
                  for _, _, off in wanted]
        return {"steps": steps, "labels": labels, "fallback": False, "event": dict(t)}
    ev = next((e for e in record["events"] if _matches(which, e)), None)
    if ev is None:
        return None
    spans = act_spans(record["timeline"])
    act = next((s for s in spans if s["start"] >= ev["step"] and s["block"] == ev["block"]), None)
    if act is None:
        return None
    steps, labels, fallback = [], [], False
    for stage, where, off in wanted:
        if stage not in act["stages"]:
            fallback = True
            break
        first, end = act["stages"][stage]
        at = {"start": first, "mid": (first + end) // 2, "end": end}[where]
        steps.append(min(max(act["start"], at + off), last))
        labels.append(f"{stage}{'' if where == 'mid' else ' (' + where + ')'}{f' +{off}' if off else ''}")
    if fallback:  # spread over the act
        span = act["end"] - act["start"]
        steps = [act["start"] + round(span * (k + 1) / (n + 1)) for k in range(n)]
        labels = [f"{act['name']} {k + 1}/{n + 1}" for k in range(n)]
    return {"steps": steps, "labels": labels, "fallback": fallback, "act": act["name"], "event": ev}


# ---- playing and rendering (MuJoCo) --------------------------------------------------------------------------
class EpisodeLog:
    """What the event finder reads, logged while an episode plays: ``note`` is the env's control-step hook
    (``BuildEnv.on_control_step``: the humans' current script and stage, and the MuJoCo state to render
    later, ``keep_states``); ``record(sim_env)`` adds the game core's events and the changes of holder."""

    def __init__(self, keep_states: bool = True):
        self.timeline: list[dict] = []
        self.states: dict[int, tuple] = {}
        self.keep_states = keep_states
        self._seen: dict[int, tuple] = {}

    def note(self, e) -> None:
        s = e.script
        if s is not None and id(s) not in self._seen:
            self._seen[id(s)] = (len(self._seen), s)  # (holding s: no id is reused)
        stage = s.stage_name if s is not None else None
        self.timeline.append({"step": int(e.timestep), "uid": self._seen[id(s)][0] if s is not None else None,
                              "script": s.name if s is not None else None,
                              "block": s.block if s is not None else None, "stage": stage})
        if self.keep_states:
            d = e.sim.data
            self.states[int(e.timestep)] = (d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy())

    def record(self, e) -> dict:
        from hhrc_suite.tasks.game import OUTCOME_NAMES

        part_level = {i: k for blocks in e.part_blocks for k, i in enumerate(blocks)}
        events = [{"step": int(t), "block": int(i), "color": ev.color_name, "outcome": OUTCOME_NAMES[ev.outcome],
                   "hesitated": bool(ev.hesitated), "completed": bool(ev.completed_subgoal),
                   "level": part_level.get(int(i)), "game_t": int(ev.t), "steps": int(ev.steps), "reward": float(r)}
                  for (r, ev, i), t in zip(e.game_log, e.game_log_steps)]
        return {"timeline": self.timeline, "events": events, "transfers": [dict(t) for t in e.transfers]}

    def render_at(self, env, step: int, kind: str, width: int, height: int):
        """``kind``'s view of the state saved after control step ``step`` (put back into the simulation)."""
        e = env.unwrapped.sim_env
        q, mp, mq = self.states[step]
        d = e.sim.data
        d.qpos[:], d.mocap_pos[:], d.mocap_quat[:] = q, mp, mq
        e.sim.forward()
        return view_frame(env, kind, width, height)


def play(scenario: str, seed: int, kinds, width: int, height: int) -> dict:
    """Play ``scenario`` through ``render.record`` and render its kinds' frames: {"frames": {kind: (found,
    frames)}, "events", "physical_failures", "return", "steps"}."""
    from hhrc_suite.environments.render import record
    from hhrc_suite.tasks.spec import COLOR_INDEX, TaskSpec

    spec = TaskSpec.from_dict(task_for(scenario))
    colors = [COLOR_INDEX[c] for c in SCENARIOS[scenario][1]]
    log = EpisodeLog()

    def actor(env):
        queue = list(colors)
        return lambda obs, mask, game: queue.pop(0)

    def finish(env):  # after the episode (before the env closes): find the events, render their saved states
        e = env.unwrapped.sim_env
        rec = log.record(e)
        out = {}
        for kind in kinds:
            found = find_frames(kind, rec)
            frames = [] if found is None else [log.render_at(env, step, kind, width, height) for step in found["steps"]]
            out[kind] = (found, frames)
        return {"frames": out, "events": rec["events"], "transfers": rec["transfers"],
                "physical_failures": list(e.physical_failures)}

    _, summary = record(spec, act_factory=actor, camera="hhrc_handover", width=width, height=height, every=0,
                        seed=seed, max_steps=len(colors), on_control_step=log.note, on_episode_end=finish)
    got = summary["on_episode_end"]
    got["return"], got["steps"] = summary["return"], summary["steps"]
    return got


def strip(frames, labels, title: str):
    """The frames side by side, 4 px apart, each with its label; ``title`` on the first."""
    import numpy as np
    from PIL import Image, ImageDraw

    h, w = frames[0].shape[:2]
    canvas = Image.new("RGB", (len(frames) * w + 4 * (len(frames) - 1), h), "white")
    for k, (f, label) in enumerate(zip(frames, labels)):
        img = Image.fromarray(np.asarray(f))
        draw = ImageDraw.Draw(img)
        lines = ([title] if k == 0 else []) + [label]
        for j, line in enumerate(lines):
            x, y = 4, 3 + 12 * j
            draw.rectangle([x - 2, y - 1, x + draw.textlength(line) + 2, y + 10], fill=(255, 255, 255))
            draw.text((x, y), line, fill=(0, 0, 0))
        canvas.paste(img, (k * (w + 4), 0))
    return canvas


def git_state() -> dict:
    """The commit the frames were rendered at and the package files that differed from it then."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "hhrc_suite"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return {"head": None, "modified": []}
    return {"head": head, "modified": [line[3:] for line in dirty if line.strip()]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="docs/events", help="folder for <kind>.png and events.json")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kinds", default=",".join(KINDS), help="comma-separated subset of " + ",".join(KINDS))
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    args = ap.parse_args(argv)
    kinds = [k for k in args.kinds.split(",") if k]
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        ap.error(f"--kinds: unknown {bad} (known: {', '.join(KINDS)})")
    os.environ.setdefault("MUJOCO_GL", "egl")  # (before the first import of mujoco)
    from hhrc_suite.environments.flags import physics_flags

    flags = physics_flags()
    use_flags(flags)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {"command": " ".join(["benchmarks/render_events.py", *(argv if argv is not None else sys.argv[1:])]),
              "seed": args.seed, "flags": flags, "kinds": {}, "scenarios": {}}
    t0, c0 = time.time(), time.process_time()
    for scenario, (_, _, shows) in SCENARIOS.items():
        wanted = [k for k in shows if k in kinds]
        if not wanted:
            continue
        got = play(scenario, args.seed, wanted, args.width, args.height)
        report["scenarios"][scenario] = {"task": task_for(scenario), "events": got["events"], "transfers": got["transfers"],
                                         "return": got["return"],
                                         "physical_failures": got["physical_failures"]}
        for kind in wanted:
            found, frames = got["frames"][kind]
            if found is None:
                print(f"{kind}: not in the {scenario} episode (seed {args.seed}); try another --seed", file=sys.stderr)
                report["kinds"][kind] = None
                continue
            title = f"{kind}: {found.get('act', 'hand_over')}" + (" (stages not found: spread over the act)" if found["fallback"] else "")
            labels = [f"{lab}, step {s}" for lab, s in zip(found["labels"], found["steps"])]
            strip(frames, labels, title).save(out / f"{kind}.png", optimize=True)
            report["kinds"][kind] = {"scenario": scenario, "view": VIEWS.get(kind, DEFAULT_VIEW),
                                     **{k: v for k, v in found.items()}}
            print(f"{kind}: {out / (kind + '.png')} steps {found['steps']}" + (" (fallback)" if found["fallback"] else ""))
    report["wall_s"], report["cpu_s"] = round(time.time() - t0, 1), round(time.process_time() - c0, 1)
    report["git"] = git_state()
    report["load_avg"] = [round(x, 2) for x in os.getloadavg()]
    (out / "events.json").write_text(json.dumps(report, indent=1, default=str) + "\n")
    missing = [k for k in kinds if report["kinds"].get(k) is None]
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
