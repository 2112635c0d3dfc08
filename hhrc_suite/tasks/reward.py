"""The paper's reward, Eq. (1), and the theoretical maximum return.

While h2 works on the i-th sub-goal of its order (i = 1..n), started at step
k_i, the reward at step t is

    r_t = -(t - k_i) / i .

Steps are counted from 1 (the first handover is step t = 1); k_1 = 0, and
when sub-goal i is completed at step t, sub-goal i + 1 starts at k_{i+1} = t.
The step that completes sub-goal i is still charged to sub-goal i.
"""

from __future__ import annotations

from hhrc_suite.tasks.spec import TaskSpec


def step_reward(t: int, k_i: int, i: int) -> float:
    """Eq. (1): reward at step t while on the i-th sub-goal (1-based), started at k_i."""
    return -(t - k_i) / i


def subgoal_return(duration: int, i: int) -> float:
    """Sum of Eq. (1) over a sub-goal that takes `duration` steps: -d(d+1)/(2i)."""
    return -duration * (duration + 1) / (2.0 * i)


def theoretical_max(spec: TaskSpec) -> float:
    """Return when robot and humans act optimally: every handover fits, nothing drops.

    Then the i-th sub-goal of h2's order takes exactly as many steps as it has
    blocks. No policy can do better: each sub-goal needs one handover per block.
    """
    by_name = {sg.name: sg for sg in spec.subgoals}
    return sum(subgoal_return(by_name[name].size, i) for i, name in enumerate(spec.order, start=1))
