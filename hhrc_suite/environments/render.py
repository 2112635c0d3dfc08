"""Record a physics episode of ``hhrc/Build-v0`` as an mp4 or gif (the ``hhrc-render`` command:
hhrc_suite.training.render_cli, which adds trained policies; this module knows no training).

    MUJOCO_GL=egl hhrc-render --task two-towers --policy oracle --camera hhrc_overview --out episode.mp4
    MUJOCO_GL=egl hhrc-render --checkpoint runs/x/pearl.pt --task two-towers --out pearl.gif

Frames are taken after every control step (``BuildEnv.on_control_step``), keeping one in
``--every`` (default 4: 5 fps of sim time at 20 Hz control), offscreen (EGL; on machines without
EGL use ``MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa``). ``--frame PNG`` also saves one frame
(the one at ``--frame-at``, a fraction of the episode).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np


def baseline_actor(policy: str = "oracle", seed: int = 0):
    """An act factory for a baseline policy: ``factory(env) -> act(obs, mask, game) -> action``."""
    from hhrc_suite.tasks.policies import baseline_policies

    policies = baseline_policies()
    if policy not in policies:
        raise ValueError(f"--policy: one of {', '.join(policies)}, got {policy!r}")

    def factory(env):
        pol = policies[policy]
        rng = np.random.default_rng(seed)
        pol.reset()
        return lambda obs, mask, game: pol.act(obs, mask, rng, game=game)

    return factory


def record(task="two-towers", policy="oracle", act_factory=None, camera="hhrc_overview", width=320, height=240,
           every=4, seed=0, max_steps=None, frame_at=0.5, on_control_step=None, on_episode_end=None):
    """Play one episode with a baseline ``policy``, or ``act_factory(env) -> act(obs, mask, game)`` (e.g. a
    trained policy, hhrc_suite.training.render_cli); returns (frames, summary dict).

    ``every=0`` keeps no frames at all. ``on_control_step(sim_env)``, if given, is called after every
    control step (beside the frame grab); ``on_episode_end(env)`` after the last step, before the env
    closes (e.g. to render saved states: benchmarks/render_events.py), its result in
    ``summary["on_episode_end"]``."""
    import gymnasium as gym

    import hhrc_suite  # noqa: F401

    env = gym.make("hhrc/Build-v0", task=task, render_mode="rgb_array", camera=camera, width=width, height=height)
    act_factory = act_factory or baseline_actor(policy, seed)
    frames: list[np.ndarray] = []
    count = [0]

    def grab(sim_env):
        count[0] += 1
        if every and count[0] % every == 0:
            frames.append(env.unwrapped.render_frame())
        if on_control_step is not None:
            on_control_step(sim_env)

    obs, info = env.reset(seed=seed)
    act = act_factory(env)
    env.unwrapped.on_control_step = grab
    if every:
        frames.append(env.unwrapped.render_frame())
    ret, steps, failures, done = 0.0, 0, [], False
    while not done and (max_steps is None or steps < max_steps):
        a = act(obs, info["action_mask"], env.unwrapped.game)
        obs, r, term, trunc, info = env.step(a)
        ret += r
        steps += 1
        done = term or trunc
        if info["physical_failure"]:
            failures.append(info["physical_failure"])
        print(f"step {steps}: {a} -> {info['outcome']} reward {r:.2f}"
              + (f" (physical failure: {info['physical_failure']})" if info["physical_failure"] else ""))
    if every:
        frames.append(env.unwrapped.render_frame())
    summary = {"return": ret, "steps": steps, "terminated": bool(done and info.get("subgoals_done", 0)),
               "failures": failures, "frames": len(frames), "sim_time": float(env.unwrapped.sim_env.cur_time)}
    if on_episode_end is not None:
        summary["on_episode_end"] = on_episode_end(env)
    env.close()
    return frames, summary


def build_parser(parser_class=argparse.ArgumentParser) -> argparse.ArgumentParser:
    """hhrc-render's flags (the command itself, with --checkpoint, is hhrc_suite.training.render_cli)."""
    ap = parser_class(prog="hhrc-render", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="two-towers", help="task name, JSON path")
    ap.add_argument("--policy", default="oracle", help="oracle | heuristic-switch | heuristic-repeat | random")
    ap.add_argument("--camera", default="hhrc_overview",
                    help="hhrc_overview | hhrc_handover | frontview | birdview | ...")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--every", type=int, default=4, help="keep one frame in this many control steps")
    ap.add_argument("--fps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=None, help="stop after this many high-level steps")
    ap.add_argument("--out", default="episode.mp4", help=".mp4 or .gif")
    ap.add_argument("--frame", default=None, help="also save one frame as PNG here")
    ap.add_argument("--frame-at", type=float, default=0.5, help="which frame for --frame (fraction of the episode)")
    return ap


def check_args(args) -> None:
    """Flag errors before MuJoCo starts (ValueError naming the flag)."""
    if args.every < 1:
        raise ValueError(f"--every: must be >= 1, got {args.every}")
    if Path(args.out).suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out: .mp4 or .gif, got {Path(args.out).suffix!r}")


def render(args, act_factory=None) -> dict:
    """Record the episode the parsed flags ask for and write it; returns the summary."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import imageio.v2 as imageio

    out = Path(args.out)
    frames, summary = record(args.task, args.policy, act_factory, args.camera, args.width, args.height,
                             args.every, args.seed, args.max_steps)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        imageio.mimsave(out, frames, duration=1.0 / args.fps, loop=0)
    else:
        imageio.mimsave(out, frames, fps=args.fps, macro_block_size=8)
    if args.frame:
        k = min(len(frames) - 1, max(0, int(args.frame_at * len(frames))))
        imageio.imwrite(args.frame, frames[k])
    print(f"wrote {out} ({summary['frames']} frames); return {summary['return']:.2f} in {summary['steps']} steps, "
          f"sim {summary['sim_time']:.1f}s, failures {summary['failures']}")
    return summary
