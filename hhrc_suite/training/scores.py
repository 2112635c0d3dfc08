"""Meta-test a trainer on tasks and score it against the baselines."""

from __future__ import annotations

from hhrc_suite.tasks.scoring import iqm_normalized_score, mean_normalized_score

EVAL_SEED = 12345  # humans' seed of every meta-test: all evaluations see the same draws
CONTEXT_EPISODES = 3  # the adaptation curve: return after 0, 1, 2, 3 context episodes
CURVE_EPISODES = tuple(range(CONTEXT_EPISODES + 1))  # meta_test.json's "context_episodes": 0, 1, 2, 3


def oracle_reference(baselines: dict) -> list[float]:
    """The 1.0 of normalised scores: the exact oracle's values (runs before it was in baselines.json
    normalised by the greedy two-step planner, "oracle", which is what they still get)."""
    return baselines["exact_oracle"] if "exact_oracle" in baselines else baselines["oracle"]


def oracle_reference_label(baselines: dict) -> str:
    """What `oracle_reference` returned for these baselines, for plot legends."""
    return "exact oracle (told everything)" if "exact_oracle" in baselines else "greedy oracle (told h1 and h2's order)"


def meta_test_scores(trainer, tasks, baselines: dict, rollouts: int) -> dict:
    """Returns after 0..3 context episodes, and normalised scores (random 0, exact oracle 1)."""
    returns = trainer.meta_test(tasks, n_context_episodes=CONTEXT_EPISODES, n_eval_rollouts=rollouts, seed=EVAL_SEED)
    final, top = returns[:, -1], oracle_reference(baselines)
    return {
        "returns": returns,
        "final_return": float(final.mean()),
        "score": iqm_normalized_score(final, baselines["random"], top),
        "score_mean": mean_normalized_score(final, baselines["random"], top),
        "curve": returns.mean(axis=0).tolist(),
        "score_curve": [iqm_normalized_score(returns[:, k], baselines["random"], top)
                        for k in range(returns.shape[1])],
    }
