"""Record the legacy game's golden trace (run once, on the code before the new humans).

Symbolic env, fixed specs (two-towers and sampled legacy tasks, stored in the file so the
sampler may change), several seeds, random-but-seeded legal actions. `tests/test_legacy_golden.py`
replays it: a legacy TaskSpec must play exactly these episodes.

    .venv/bin/python tests/data/make_legacy_game_golden.py
"""

import json
from pathlib import Path

import numpy as np

from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks import TaskDistribution, TaskSpec

OUT = Path(__file__).with_name("legacy_game_golden.json")


def specs():
    two = TaskSpec.from_file(Path(__file__).parents[2] / "hhrc_suite/tasks/library/two-towers.json")
    out = [two.with_h1(None), TaskSpec.from_dict({**two.to_dict(), "h1": {"drop_repeat": 0.4, "drop_switch": 0.1}})]
    dist = TaskDistribution.default()
    rng = np.random.default_rng(1234)
    out += dist.sample_many(rng, 3, "train") + dist.sample_many(rng, 2, "heldout")
    return out


def record(spec, seed, episodes=3):
    env = BuildSymbolicEnv(task=spec)
    act_rng = np.random.default_rng(seed + 99)
    trace = []
    for e in range(episodes):
        obs, info = env.reset(seed=seed) if e == 0 else env.reset()
        ep = {"obs0": obs.tolist(), "steps": []}
        done = False
        while not done:
            mask = info["action_mask"]
            a = int(act_rng.choice(np.flatnonzero(mask)))
            obs, r, term, trunc, info = env.step(a)
            ep["steps"].append({"a": a, "r": float(r), "outcome": info["outcome"], "term": bool(term),
                                "trunc": bool(trunc), "mask": [bool(m) for m in info["action_mask"]],
                                "done_sub": info["subgoals_done"], "obs": obs.tolist()})
            done = term or trunc
        trace.append(ep)
    return trace


def main():
    data = []
    for spec in specs():
        for seed in (0, 7):
            data.append({"spec": spec.to_dict(), "seed": seed, "episodes": record(spec, seed)})
    obs = []  # observations go to an .npz beside it, in step order (obs0, then each step's)
    for run in data:
        for ep in run["episodes"]:
            obs.append(ep.pop("obs0"))
            obs += [s.pop("obs") for s in ep["steps"]]
    OUT.write_text(json.dumps(data))
    np.savez_compressed(OUT.with_name("legacy_game_golden_obs.npz"), obs=np.asarray(obs, dtype=np.float32))
    print(f"wrote {OUT} ({len(data)} runs, {len(obs)} observations)")


if __name__ == "__main__":
    main()
