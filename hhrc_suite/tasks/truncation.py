"""Failures never pay: what an episode that ends before its horizon is charged.

The rule (the same in every body): an episode that is *truncated* at step ``t`` before the task's
horizon ``H`` (in the physics body: a block knocked out of reach, an unstable simulation) is
charged the Eq. (1) cost of every remaining step of the horizon at the current sub-goal's rate,
as if the robot idled until the horizon:

    charge = sum_{s=t+1..H} -(s - k_i) / i = -(n (t - k_i) + n (n + 1) / 2) / i,   n = H - t,

with i the 1-based position of h2's current sub-goal and k_i its start step (the same closed
form as ``Game``'s per-step charge, so the floats agree with the step rewards). A finished
episode (terminated) and one cut at the horizon are charged 0.

Why this bound holds: any continuation of the episode pays, at every later step s, either 0
(finished) or -(s - k') / i' with i' >= i and k' >= k_i, which is never below -(s - k_i) / i.
So a truncated episode never scores above the same episode (same draws, same actions so far)
played on to its end, whatever the policy does from there.
"""

from __future__ import annotations

import numpy as np

__all__ = ["truncation_charge", "game_truncation_charge"]


def truncation_charge(t, k_start, position, horizon):
    """Eq. (1) summed over the steps ``t+1 .. horizon`` at the rate of sub-goal ``position + 1``.

    ``t``: steps played; ``k_start``: start step of the current sub-goal; ``position``: sub-goals
    done (0-based index of the current one); ``horizon``: the task's. Python ints give a float;
    numpy arrays (the batched body) give an array, element by element. Never positive; 0 where
    ``t >= horizon``.
    """
    if np.ndim(t) == 0 and np.ndim(horizon) == 0:
        n = max(int(horizon) - int(t), 0)
        return -(n * (int(t) - int(k_start)) + n * (n + 1) // 2) / (int(position) + 1)
    n = np.maximum(np.asarray(horizon) - np.asarray(t), 0)
    return -(n * (np.asarray(t) - np.asarray(k_start)) + n * (n + 1) // 2) / (np.asarray(position) + 1.0)


def game_truncation_charge(game) -> float:
    """The charge for ending ``game`` (a ``tasks.game.Game``) now: 0 if it is finished or at its horizon."""
    if game.finished:
        return 0.0
    return truncation_charge(game.t, game.k_start, game.position, game.spec.horizon)
