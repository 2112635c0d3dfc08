"""A legacy TaskSpec (h1 with only drop_switch/drop_repeat, no h2 traits) plays exactly the episodes
recorded from the game before the new humans (tests/data/make_legacy_game_golden.py, run on a289340)."""

import json
from pathlib import Path

import numpy as np
import pytest

from hhrc_suite.environments.batched import BatchedBuildEnv
from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks import TaskSpec
from hhrc_suite.tasks import observation as ob

DATA = Path(__file__).parent / "data"
RUNS = json.loads((DATA / "legacy_game_golden.json").read_text())
OBS = np.load(DATA / "legacy_game_golden_obs.npz")["obs"]
LEGACY_SUBGOALS, SLOT_FEATURES = 4, 12


def legacy_view(obs: np.ndarray) -> np.ndarray:
    """The 101 floats of the legacy layout, read from today's layout by name."""
    slots = obs[ob.SLOTS].reshape(-1, ob.SLOT_FEATURES)[:LEGACY_SUBGOALS, :SLOT_FEATURES]
    parts = [obs[ob.POOL], slots.reshape(-1), obs[ob.LAST_COLOR], obs[ob.LAST_OUTCOME], obs[[ob.TIME, ob.ELAPSED]],
             obs[ob.FITS_STARTED], obs[ob.OPEN_ACCEPTING] * (ob.MAX_SUBGOALS / LEGACY_SUBGOALS), obs[ob.REFUSED],
             obs[ob.CANDIDATE_FIT]]
    return np.concatenate(parts).astype(np.float32)


def offsets():
    out, k = [], 0
    for run in RUNS:
        eps = []
        for ep in run["episodes"]:
            eps.append(k)
            k += 1 + len(ep["steps"])
        out.append(eps)
    return out


# Runs of a spec without h1 drew its profile from the old default distribution (since replaced by
# the six-dimensional one): they are recorded, but only specs with a legacy h1 must replay.
LEGACY = [i for i, r in enumerate(RUNS) if r["spec"].get("h1")]


@pytest.mark.parametrize("i", LEGACY)
def test_symbolic_env_replays_the_legacy_golden_trace(i):
    run, start = RUNS[i], offsets()[i]
    env = BuildSymbolicEnv(task=TaskSpec.from_dict(run["spec"]))
    for e, ep in enumerate(run["episodes"]):
        obs, info = env.reset(seed=run["seed"]) if e == 0 else env.reset()
        k = start[e]
        np.testing.assert_allclose(legacy_view(obs), OBS[k], atol=1e-6)
        for j, st in enumerate(ep["steps"]):
            assert info["action_mask"][st["a"]]
            obs, r, term, trunc, info = env.step(st["a"])
            assert (r, info["outcome"], term, trunc) == (st["r"], st["outcome"], st["term"], st["trunc"]), (e, j)
            assert list(info["action_mask"][: len(st["mask"])]) == st["mask"] and info["subgoals_done"] == st["done_sub"]
            np.testing.assert_allclose(legacy_view(obs), OBS[k + 1 + j], atol=1e-6)


def test_batched_body_replays_the_first_legacy_episodes():
    runs = [r for r in RUNS if r["spec"].get("h1")]
    env = BatchedBuildEnv([TaskSpec.from_dict(r["spec"]) for r in runs], seeds=[r["seed"] for r in runs])
    env.reset()
    steps = [r["episodes"][0]["steps"] for r in runs]
    for t in range(max(len(s) for s in steps)):
        acts = np.array([s[t]["a"] if t < len(s) else 0 for s in steps])
        _, reward, term, trunc, _ = env.step(acts)
        for b, s in enumerate(steps):
            if t < len(s):
                assert reward[b] == pytest.approx(s[t]["r"]) and term[b] == s[t]["term"] and trunc[b] == s[t]["trunc"]
