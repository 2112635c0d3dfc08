"""Why every learner's greedy validation return sits at one value from iteration 3 to ~13 (Fig. 3).

    python benchmarks/wait_collapse_probe.py [--iterations 3] [--initial-alpha 0.2] [--alpha-lr 3e-4] [--set n_step=3 ...]

Trains the default run's non-adaptive SAC (the experiment's own config, latent_dim 0) for a few
iterations and prints, after each, on one rollout of the 40 validation tasks: the greedy (T = 0.1) and
sampled (T = 1) returns and WAIT's share of their actions, and the critics' min(Q1, Q2) of WAIT against
the legal hand-overs' in the states visited.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import torch

from hhrc_suite.training.experiment import ExperimentConfig, sample_tasks
from hhrc_suite.training.loop import seeded_trainer

WAIT = 8


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--initial-alpha", type=float, default=None)
    parser.add_argument("--alpha-lr", type=float, default=None)
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="other PearlConfig fields of the probed SAC, values as JSON (e.g. n_step=3)")
    args = parser.parse_args(argv)
    cfg = ExperimentConfig()
    tasks = sample_tasks(cfg)
    changes = {k: v for k, v in (("initial_alpha", args.initial_alpha), ("alpha_lr", args.alpha_lr)) if v is not None}
    changes.update({k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)})
    pcfg = dataclasses.replace(cfg.pearl, latent_dim=0, seed=cfg.pearl.seed + 1, **changes)  # the run's SAC
    trainer = seeded_trainer(pcfg, tasks["train"])
    env = trainer.env_for(tasks["validation"])
    for it in range(args.iterations + 1):
        if it:
            trainer.train_iteration()
            trainer.reset_envs()
        line = [f"iteration {it}"]
        for temp in (0.1, 1.0):
            tr, valid, ret = trainer.rollout(env, None, temperature=temp, seed=0)
            line.append(f"T={temp}: return {ret.mean():.1f}, WAIT share {np.mean(tr['action'][valid] == WAIT):.2f}")
        obs = torch.as_tensor(tr["obs"][valid], dtype=torch.float32)
        mask = torch.as_tensor(tr["mask"][valid])
        with torch.no_grad():
            q = torch.min(trainer.sac.evaluate(trainer.sac.q1, obs, None), trainer.sac.evaluate(trainer.sac.q2, obs, None))
        colors = q[:, :WAIT].masked_fill(~mask[:, :WAIT], float("-inf")).max(dim=1).values
        line.append(f"Q(WAIT) {q[:, WAIT].mean():.2f} vs best legal hand-over {colors.mean():.2f}, "
                    f"WAIT on top in {(q[:, WAIT] >= colors).float().mean():.2f} of states")
        print("; ".join(line), flush=True)


if __name__ == "__main__":
    main()
