"""``hhrc-render``: a physics episode of a baseline policy or a PEARL checkpoint, as mp4 or gif.

    MUJOCO_GL=egl hhrc-render --task two-towers --policy oracle --out episode.mp4
    MUJOCO_GL=egl hhrc-render --checkpoint runs/x/pearl.pt --task two-towers --out pearl.gif
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from hhrc_suite.environments.render import baseline_actor, build_parser, check_args, render


def checkpoint_actor(path: str | Path):
    """An act factory (see environments.render.record) for a PEARL checkpoint, read once, now: z from the
    prior, actions at the checkpoint's eval_temperature."""
    import torch

    from hhrc_suite.training import checkpoint
    from hhrc_suite.training.pearl import PearlTrainer

    ckpt = checkpoint.read(path)
    cfg = checkpoint.config_of(ckpt, path)

    def factory(env):
        trainer = PearlTrainer(dataclasses.replace(cfg, device="cpu"), [env.unwrapped.task])
        checkpoint.restore(trainer, ckpt, path)
        z = trainer.sample_z(1)

        def act(obs, mask, game):
            with torch.no_grad():
                o = torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0)
                m = torch.as_tensor(mask, dtype=torch.bool).unsqueeze(0)
                a = trainer.sac.act(o, m, z, temperature=trainer.cfg.eval_temperature)
            return int(np.asarray(a.cpu()).reshape(-1)[0])

        return act

    return factory


def main(argv=None) -> int:
    from hhrc_suite.training.cli import OneLineParser, input_errors

    parser = build_parser(OneLineParser)  # one-line flag errors, as hhrc-train and hhrc-eval
    parser.add_argument("--checkpoint", default=None, help="a PEARL checkpoint (RUN/pearl.pt) instead of --policy")
    args = parser.parse_args(argv)
    try:
        try:
            check_args(args)
            factory = baseline_actor(args.policy, args.seed) if args.checkpoint is None else None
        except ValueError as err:  # a flag's value
            parser.error(str(err))
        if args.checkpoint is not None:
            factory = checkpoint_actor(args.checkpoint)
        render(args, factory)
    except input_errors() as err:
        print(f"hhrc-render: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
