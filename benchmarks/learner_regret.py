"""Where a learner loses to the exact oracle, step by step (issue 13: what the RL has not learned).

    python benchmarks/learner_regret.py --root ROOT [--split validation] [--tasks 40] [--episodes 4]
        [--out benchmarks/results/learner_regret.json]

For each structured-PEARL checkpoint ROOT/default/seed*/pearl.pt (its first meta-test episode: z from the
prior, re-inferred within the episode where the checkpoint meta-tests online, actions at its meta-test temperature), the best context-free heuristic of the split and the
Bayes-adaptive reference's first episode play the split's tasks in the pure-Python game. At every step the
exact oracle's planner for the episode's truth (h1's profile, h2's traits and the order h2 follows this
episode) gives V*(s) - Q*(s, a), the expected return the step gives up; summed over an episode it is the
policy's expected gap to the oracle (the performance-difference identity; the script checks the sum against
oracle value minus return). Each step's loss is put in one class:

- "wait where the oracle hands over" / "hands over where the oracle waits";
- "a color that does not fit h2's current sub-goal" (h2 refuses it, or it cannot be placed now);
- "a fitting color, not the oracle's" (the switch-or-repeat and which-need choices);
Means per episode, over seeds x tasks x episodes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.tasks.bayes import BeliefPolicy, state_before
from hhrc_suite.tasks.episode import new_game
from hhrc_suite.tasks.game import WAIT
from hhrc_suite.tasks.observation import encode
from hhrc_suite.tasks.planner import TIE, ExactOraclePolicy
from hhrc_suite.tasks.policies import context_free_policies
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.training.experiment import ExperimentConfig, experiment_distribution, load_tasks, sample_tasks
from hhrc_suite.training.pearl import PearlTrainer

CLASSES = ("wait where the oracle hands over", "hands over where the oracle waits",
           "a color that does not fit h2's current sub-goal", "a fitting color, not the oracle's")
SPLITS = {"validation": "validation", "test": "heldout", "train": "train"}


class LearnerPolicy:
    """A trained PEARL checkpoint acting in the pure-Python game as in its first meta-test episode: z from the
    prior, re-inferred after every step from the steps so far where the checkpoint meta-tests online
    (``PearlTrainer.inferred_online``), else one z for the episode."""

    def __init__(self, trainer: PearlTrainer, name: str):
        self.trainer, self.name, self.z, self.steps = trainer, name, None, []

    def reset(self) -> None:
        self.z, self.steps = self.trainer.sample_z(1), []

    def act(self, obs, mask, rng, game=None) -> int:
        with torch.no_grad():
            a = self.trainer.sac.act(torch.as_tensor(obs[None], dtype=torch.float32),
                                     torch.as_tensor(np.asarray(mask, bool)[None]), self.z,
                                     generator=self.trainer.gen, temperature=self.trainer.cfg.eval_temperature)
        return int(a.item())

    def after_step(self, obs, action: int, reward: float, next_obs) -> None:
        if not self.trainer.inferred_online:
            return
        self.steps.append((obs, action, reward, next_obs))
        obs_seq, actions, rewards, next_seq = zip(*self.steps)
        data = {"obs": np.asarray([obs_seq], np.float32), "action": np.asarray([actions], np.int64),
                "reward": np.asarray([rewards], np.float32), "next_obs": np.asarray([next_seq], np.float32)}
        self.z = self.trainer.infer_online(data, np.ones((1, len(self.steps)), bool))


def classify(game, action: int, best: list[int]) -> int:
    if action == WAIT:
        return 0
    if best == [WAIT]:
        return 1
    return 2 if not game.fits(action) else 3


def episode_regret(spec, policy, oracle: ExactOraclePolicy, seed: int) -> tuple[np.ndarray, float, float]:
    """(loss per class, the episode's return, the oracle's value at its start)."""
    rngs = make_rngs(seed)
    game = new_game(spec, rngs.humans)
    planner = oracle.planner(game.spec, game.profile, game.order)
    start_value, total, loss = planner.value(game.key()), 0.0, np.zeros(len(CLASSES))
    policy.reset()
    obs = encode(game)
    while not game.over:
        mask = game.legal_mask()
        action = policy.act(obs, mask, rngs.layout, game=game)
        state = game.key()
        q = planner.q_values(state)
        gap = planner.value(state) - q[action]
        if gap > TIE:
            loss[classify(game, action, planner.best_actions(state))] += gap
        observes = hasattr(policy, "observe")
        before = state_before(game) if observes else None
        reward, event = game.step(action)
        if observes:
            policy.observe(before, action, event)
        next_obs = encode(game)
        if hasattr(policy, "after_step"):
            policy.after_step(obs, action, reward, next_obs)
        obs = next_obs
        total += reward
    return loss, total, start_value


def policy_rows(specs, make_policy, episodes: int, oracle) -> dict:
    losses, gaps = [], []
    for i, spec in enumerate(specs):
        policy = make_policy(spec)
        for e in range(episodes):
            loss, ret, v0 = episode_regret(spec, policy, oracle, 5000 + 97 * i + e)
            losses.append(loss)
            gaps.append(v0 - ret)
    losses = np.array(losses)
    return {"loss_per_episode": dict(zip(CLASSES, losses.mean(axis=0).round(3).tolist())),
            "sum_of_losses": float(losses.sum(axis=1).mean()), "oracle_value_minus_return": float(np.mean(gaps)),
            "episodes": len(gaps)}


class FirstEpisode:
    """The reference on its first episode of a task each time (its belief reset to the prior)."""

    def __init__(self, belief: BeliefPolicy):
        self.belief = belief

    def reset(self) -> None:
        self.belief.set_task(self.belief.spec)  # the prior again: every episode is a first one
        self.belief.reset()

    def act(self, obs, mask, rng, game=None) -> int:
        return self.belief.act(obs, mask, rng, game=game)

    def observe(self, before, action, event) -> None:
        self.belief.observe(before, action, event)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", type=Path, required=True, help="folder with default/seed*/pearl.pt")
    parser.add_argument("--split", choices=sorted(SPLITS), default="validation")
    parser.add_argument("--tasks", type=int, default=40)
    parser.add_argument("--episodes", type=int, default=4, help="episodes per task and policy")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/learner_regret.json"))
    args = parser.parse_args(argv)
    runs = sorted(p.parent for p in (args.root / "default").glob("seed*/pearl.pt"))
    if not runs:
        raise SystemExit(f"{args.root}/default/seed*/pearl.pt: no finished structured-PEARL run there")
    cfg = ExperimentConfig(suite=json.loads((runs[0] / "config.json").read_text()).get("suite"))
    specs = sample_tasks(cfg)[SPLITS[args.split]][:args.tasks]
    # WAIT valued in every state: a policy may wait where waiting cannot help, and that loss counts too
    dist, oracle, t0 = experiment_distribution(cfg), ExactOraclePolicy(all_waits=True), time.time()
    cf = context_free_policies()
    result = {"runs": [str(r) for r in runs], "split": args.split, "tasks": len(specs), "policies": {}}
    for run in runs:
        trainer = PearlTrainer.from_checkpoint(run / "pearl.pt", load_tasks(run / "tasks.json")["train"][:1])
        torch.manual_seed(0)
        trainer.gen.manual_seed(0)
        result["policies"][f"PEARL {run.name}, first episode"] = policy_rows(
            specs, lambda spec, t=trainer, n=run.name: LearnerPolicy(t, n), args.episodes, oracle)
    for name, policy in cf.items():
        result["policies"][name] = policy_rows(specs, lambda spec, p=policy: p, args.episodes, oracle)

    def fresh_belief(spec):
        belief = BeliefPolicy(dist, args.split, seed=1)  # the prior of the split's region
        belief.set_task(spec)
        return FirstEpisode(belief)

    result["policies"]["Bayes-adaptive, first episode"] = policy_rows(specs, fresh_belief, args.episodes, oracle)
    result["seconds"] = round(time.time() - t0, 1)
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
