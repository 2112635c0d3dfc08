"""Stack robosuite's Stack cubes with any single-arm robot, using hhrc_suite's OSC primitives, and
write a video of it.

    MUJOCO_GL=egl python examples/stack_cubes.py --robot UR5e --episodes 2 --video stack_ur5e.mp4

Copy it into your own robosuite project: it needs only robosuite, imageio and hhrc_suite.controllers.
"""

import argparse

import imageio
import numpy as np
import robosuite

from hhrc_suite.controllers import apply_model_fixes, pick, place, retreat

CUBE_GAP = 0.045  # cube A's center above cube B's when stacked: half sizes 0.02 + 0.025 (robosuite's Stack)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="Panda", help="Panda, Sawyer, IIWA, Jaco, Kinova3 or UR5e")
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--video", default="stack.mp4")
    ap.add_argument("--camera", default="frontview")
    ap.add_argument("--size", type=int, default=384, help="frame width and height (pixels)")
    args = ap.parse_args()

    env = robosuite.make(
        "Stack", robots=args.robot, has_renderer=False, has_offscreen_renderer=True, use_camera_obs=False,
        seed=args.seed,
    )
    apply_model_fixes(env)  # robosuite 1.5.2's Sawyer and Robotiq85 contact defects (no-op for the Panda)
    frames = []

    def record(_obs):
        # sim.render returns the image upside down
        frames.append(env.sim.render(width=args.size, height=args.size, camera_name=args.camera)[::-1])

    for ep in range(args.episodes):
        env.reset()
        steps = []
        r = pick(env, env.sim.data.body_xpos[env.cubeA_body_id], obj=env.cubeA, on_step=record)
        steps.append(("pick", r))
        if r.success:
            target = env.sim.data.body_xpos[env.cubeB_body_id] + np.array([0.0, 0.0, CUBE_GAP])
            r = place(env, target, obj=env.cubeA, on_step=record)
            steps.append(("place", r))
        if r.success:
            steps.append(("retreat", retreat(env, on_step=record)))
        ok = env._check_success()
        print(f"episode {ep}: {'stacked' if ok else 'failed'}; "
              + ", ".join(f"{name} {res.reason} in {res.steps} steps" for name, res in steps))
    imageio.mimsave(args.video, frames, fps=int(env.control_freq))
    print(f"wrote {args.video} ({len(frames)} frames)")
    env.close()


if __name__ == "__main__":
    main()
