"""Present a list of gymnasium environments through the batched interface.

The trainer's rollout and meta-test code speak `BatchedBuildEnv`'s interface
(`reset() -> obs, mask`, `step(actions) -> obs, reward, terminated, truncated,
mask`, no auto-reset). `GymEnvsAsBatch` gives the same interface over one
gymnasium environment per task, so the very same evaluation code runs on the
single symbolic environment or on the physics one (`hhrc/Build-v0`).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


class GymEnvsAsBatch:
    def __init__(self, make_env: Callable[[object], object], tasks: Sequence[object], seed: int = 0):
        self._make_env = make_env
        self.envs = [make_env(task) for task in tasks]
        self.n = len(self.envs)
        first = self.envs[0]
        self.obs_dim = int(first.observation_space.shape[0])
        self.n_actions = int(first.action_space.n)
        self.tasks = list(tasks)
        self.max_horizon = max(int(t.horizon) for t in tasks)
        self._seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(self.n)]
        self._seeded = False
        self.infos: list[dict] = [{} for _ in range(self.n)]
        # Every non-empty info["physical_failure"] seen, as (env index, step count, reason).
        self.physical_failures: list[tuple[int, int, str]] = []
        self.steps_taken = 0

    def set_tasks(self, tasks: Sequence[object]) -> None:
        if len(tasks) != self.n:
            raise ValueError(f"tasks: {self.n} environments, got {len(tasks)} tasks")
        for env, task in zip(self.envs, tasks):
            env.unwrapped.set_task(task)
        self.tasks = list(tasks)
        self.max_horizon = max(int(t.horizon) for t in tasks)

    def reset(self, seed: int | None = None):
        if seed is not None:
            self._seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(self.n)]
            self._seeded = False
        obs, masks = [], []
        for b, env in enumerate(self.envs):
            o, info = env.reset(seed=None if self._seeded else self._seeds[b])
            obs.append(o)
            masks.append(info["action_mask"])
            self.infos[b] = info
        self._seeded = True
        self._ended = np.zeros(self.n, dtype=bool)
        self._terminated = np.zeros(self.n, dtype=bool)
        self._truncated = np.zeros(self.n, dtype=bool)
        self._obs = np.stack(obs).astype(np.float32)
        self._mask = np.stack(masks).astype(bool)
        return self._obs.copy(), self._mask.copy()

    def step(self, actions):
        reward = np.zeros(self.n, dtype=np.float32)
        for b, env in enumerate(self.envs):
            if self._ended[b]:
                continue
            o, r, term, trunc, info = env.step(int(actions[b]))
            self._obs[b], reward[b], self.infos[b] = o, r, info
            self.steps_taken += 1
            if info.get("physical_failure"):
                self.physical_failures.append((b, self.steps_taken, str(info["physical_failure"])))
            self._terminated[b], self._truncated[b] = term, trunc
            self._mask[b] = info["action_mask"]
            if term or trunc:
                self._ended[b] = True
                self._mask[b] = True  # as in BatchedBuildEnv: an ended slot ignores actions
        return self._obs.copy(), reward, self._terminated.copy(), self._truncated.copy(), self._mask.copy()

    def close(self) -> None:
        for env in self.envs:
            env.close()
