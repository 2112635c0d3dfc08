"""``hhrc-render``: record a physics episode of ``hhrc/Build-v0`` as an mp4 or gif.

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
import sys
from pathlib import Path

import numpy as np


def _policy_fn(args, env):
    """act(obs, mask, game) -> color, for a baseline or a PEARL checkpoint."""
    if args.checkpoint is None:
        from hhrc_suite.tasks.policies import baseline_policies

        policies = baseline_policies()
        if args.policy not in policies:
            raise SystemExit(f"--policy: one of {', '.join(policies)}, got {args.policy!r}")
        pol = policies[args.policy]
        rng = np.random.default_rng(args.seed)
        pol.reset()
        return lambda obs, mask, game: pol.act(obs, mask, rng, game=game)
    import torch

    from hhrc_suite.training.pearl import PearlTrainer

    path = Path(args.checkpoint)
    if not path.is_file():
        raise SystemExit(f"--checkpoint: no file {str(path)!r}")
    trainer = PearlTrainer.from_checkpoint(path, [env.unwrapped.task], device="cpu")
    z = trainer.sample_z(1)

    def act(obs, mask, game):
        with torch.no_grad():
            o = torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0)
            m = torch.as_tensor(mask, dtype=torch.bool).unsqueeze(0)
            a = trainer.sac.act(o, m, z, temperature=trainer.cfg.eval_temperature)
        return int(np.asarray(a.cpu() if hasattr(a, "cpu") else a).reshape(-1)[0])

    return act


def record(task="two-towers", policy="oracle", checkpoint=None, camera="hhrc_overview", width=320, height=240,
           every=4, seed=0, max_steps=None, frame_at=0.5):
    """Play one episode; returns (frames, summary dict)."""
    import gymnasium as gym

    import hhrc_suite  # noqa: F401

    env = gym.make("hhrc/Build-v0", task=task, render_mode="rgb_array", camera=camera, width=width, height=height)
    ns = argparse.Namespace(policy=policy, checkpoint=checkpoint, seed=seed)
    frames: list[np.ndarray] = []
    count = [0]

    def grab(sim_env):
        count[0] += 1
        if count[0] % every == 0:
            frames.append(env.unwrapped.render_frame())

    obs, info = env.reset(seed=seed)
    act = _policy_fn(ns, env)
    env.unwrapped.on_control_step = grab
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
    frames.append(env.unwrapped.render_frame())
    summary = {"return": ret, "steps": steps, "terminated": bool(done and info.get("subgoals_done", 0)),
               "failures": failures, "frames": len(frames), "sim_time": float(env.unwrapped.sim_env.cur_time)}
    env.close()
    return frames, summary


def main(argv=None):
    ap = argparse.ArgumentParser(prog="hhrc-render", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="two-towers", help="task name, JSON path")
    ap.add_argument("--policy", default="oracle", help="oracle | heuristic-switch | heuristic-repeat | random")
    ap.add_argument("--checkpoint", default=None, help="a PEARL checkpoint (RUN/pearl.pt) instead of --policy")
    ap.add_argument("--camera", default="hhrc_overview", help="hhrc_overview | hhrc_handover | frontview | birdview | ...")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--every", type=int, default=4, help="keep one frame in this many control steps")
    ap.add_argument("--fps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=None, help="stop after this many high-level steps")
    ap.add_argument("--out", default="episode.mp4", help=".mp4 or .gif")
    ap.add_argument("--frame", default=None, help="also save one frame as PNG here")
    ap.add_argument("--frame-at", type=float, default=0.5, help="which frame for --frame (fraction of the episode)")
    args = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    if args.every < 1:
        raise SystemExit("--every: must be >= 1")
    out = Path(args.out)
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise SystemExit(f"--out: .mp4 or .gif, got {out.suffix!r}")
    import imageio.v2 as imageio

    frames, summary = record(args.task, args.policy, args.checkpoint, args.camera, args.width, args.height,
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
