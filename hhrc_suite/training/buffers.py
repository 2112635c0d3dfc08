"""Per-task numpy ring buffers of transitions.

One ``MultiTaskBuffer`` holds a separate ring buffer for each of ``n_tasks`` tasks in shared
arrays of shape (n_tasks, capacity, ...), so that a meta-batch of tasks is sampled with one fancy
index. PEARL keeps two of them: the replay buffer (the actor-critic's data, all history) and the
context buffer (the encoder's data, cleared before each collection).

Stored per transition: obs, action, reward, next_obs, done, mask, next_mask. ``done`` is the
no-bootstrap flag (the collector decides whether truncation counts).
"""

from __future__ import annotations

import numpy as np

FIELDS = ("obs", "action", "reward", "next_obs", "done", "mask", "next_mask")


def random_prefix(valid: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``valid`` (T, N), each row cut to its first k True entries, k uniform in 1..n (n its True count, at
    least 1). Of ``sample_without_replacement``'s random sample, a random subset of random size."""
    keep = rng.integers(1, np.maximum(valid.sum(axis=1), 1) + 1)
    return valid & (np.arange(valid.shape[1])[None, :] < keep[:, None])


def with_episode_so_far(stored: tuple[dict, np.ndarray], tr: dict, valid: np.ndarray, t: int):
    """``MultiTaskBuffer.all``'s (arrays, valid) with the first ``t`` steps of a batched rollout
    (arrays (n, H, ...), ``valid`` (n, H)) appended per task: the context for online inference."""
    data, data_valid = stored
    return ({k: np.concatenate([data[k], tr[k][:, :t]], axis=1) for k in FIELDS},
            np.concatenate([data_valid, valid[:, :t]], axis=1))


class MultiTaskBuffer:
    def __init__(self, n_tasks: int, capacity: int, obs_dim: int, n_actions: int):
        if n_tasks < 1 or capacity < 1:
            raise ValueError(f"need n_tasks >= 1 and capacity >= 1, got {n_tasks}, {capacity}")
        self.n_tasks, self.capacity = int(n_tasks), int(capacity)
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        shape = (self.n_tasks, self.capacity)
        self.data = {
            "obs": np.zeros((*shape, obs_dim), np.float32),
            "action": np.zeros(shape, np.int64),
            "reward": np.zeros(shape, np.float32),
            "next_obs": np.zeros((*shape, obs_dim), np.float32),
            "done": np.zeros(shape, np.bool_),
            "mask": np.zeros((*shape, n_actions), np.bool_),
            "next_mask": np.zeros((*shape, n_actions), np.bool_),
        }
        self.size = np.zeros(self.n_tasks, np.int64)  # valid transitions per task
        self.ptr = np.zeros(self.n_tasks, np.int64)  # next write position per task

    def __len__(self) -> int:
        return int(self.size.sum())

    def add(self, task: int, **transitions: np.ndarray) -> None:
        """Append N transitions (each field an array with leading dim N) to ``task``'s ring.

        When full, the oldest transitions are overwritten; of more than ``capacity`` new ones
        only the last ``capacity`` are kept.
        """
        missing = set(FIELDS) - set(transitions)
        extra = set(transitions) - set(FIELDS)
        if missing or extra:
            raise ValueError(f"add() needs exactly the fields {FIELDS}; missing {sorted(missing)}, "
                             f"unexpected {sorted(extra)}")
        n = len(transitions["action"])
        for k in FIELDS:
            if len(transitions[k]) != n:
                raise ValueError(f"field {k!r} has {len(transitions[k])} rows, action has {n}")
        if n == 0:
            return
        start = 0
        if n > self.capacity:
            start, n = n - self.capacity, self.capacity
        idx = (self.ptr[task] + np.arange(n)) % self.capacity
        for k in FIELDS:
            self.data[k][task, idx] = transitions[k][start:]
        self.ptr[task] = (self.ptr[task] + n) % self.capacity
        self.size[task] = min(self.size[task] + n, self.capacity)

    def add_rollouts(self, task_ids, tr: dict, valid: np.ndarray) -> None:
        """Append batched rollout arrays (slots, H, ...): slot k's valid steps to task ``task_ids[k]``."""
        for slot, task in enumerate(task_ids):
            self.add(int(task), **{k: tr[k][slot][valid[slot]] for k in FIELDS})

    def clear(self, task: int) -> None:
        self.size[task] = 0
        self.ptr[task] = 0

    def sample(self, tasks: np.ndarray, batch_size: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``batch_size`` transitions per task, uniformly with replacement: arrays (T, B, ...)."""
        tasks = np.asarray(tasks, np.int64)
        sizes = self.size[tasks]
        if (sizes == 0).any():
            raise ValueError(f"cannot sample from empty task buffers: {tasks[sizes == 0].tolist()}")
        idx = (rng.random((len(tasks), batch_size)) * sizes[:, None]).astype(np.int64)
        return {k: v[tasks[:, None], idx] for k, v in self.data.items()}

    def sample_without_replacement(
        self, tasks: np.ndarray, n: int, rng: np.random.Generator
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Up to ``n`` distinct transitions per task: arrays (T, n, ...) and ``valid`` (T, n).

        A task with fewer than ``n`` transitions gives all of them, the rest padding
        (``valid`` False). For PEARL's context, whose posterior counts every transition.
        """
        tasks = np.asarray(tasks, np.int64)
        sizes = self.size[tasks]
        keys = rng.random((len(tasks), self.capacity))
        keys[np.arange(self.capacity)[None, :] >= sizes[:, None]] = np.inf  # empty slots sort last
        idx = np.argsort(keys, axis=1)[:, :n]
        if idx.shape[1] < n:  # n > capacity: pad
            idx = np.pad(idx, ((0, 0), (0, n - idx.shape[1])))
        valid = np.arange(n)[None, :] < np.minimum(sizes, n)[:, None]
        return {k: v[tasks[:, None], idx] for k, v in self.data.items()}, valid

    def all(self, tasks: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Every stored transition of each task: arrays (T, capacity, ...) and ``valid`` (T, capacity)."""
        tasks = np.asarray(tasks, np.int64)
        valid = np.arange(self.capacity)[None, :] < self.size[tasks][:, None]
        return {k: v[tasks] for k, v in self.data.items()}, valid

    def state_dict(self, all_rows: bool = False) -> dict:
        """Sizes, write positions and the stored rows (rows 0..size-1 of each task: a ring wraps only
        when full). ``all_rows``: every row, stale ones included, for a bit-exact copy of what ``all``
        returns (the context buffer's padding)."""
        import torch

        rows = np.full(self.n_tasks, self.capacity) if all_rows else self.size
        state = {"n_tasks": self.n_tasks, "capacity": self.capacity, "all_rows": bool(all_rows),
                 "size": torch.from_numpy(self.size.copy()), "ptr": torch.from_numpy(self.ptr.copy())}
        for k in FIELDS:
            state[k] = torch.from_numpy(np.concatenate([self.data[k][t, :rows[t]] for t in range(self.n_tasks)]))
        return state

    def load_state_dict(self, state: dict) -> None:
        if (state["n_tasks"], state["capacity"]) != (self.n_tasks, self.capacity):
            raise ValueError(f"buffer state for {state['n_tasks']} tasks x {state['capacity']} rows, "
                             f"this buffer has {self.n_tasks} x {self.capacity}")
        size, ptr = state["size"].numpy().astype(np.int64), state["ptr"].numpy().astype(np.int64)
        rows = np.full(self.n_tasks, self.capacity) if state["all_rows"] else size
        offsets = np.concatenate([[0], np.cumsum(rows)])
        for k in FIELDS:
            flat = state[k].numpy()
            if len(flat) != offsets[-1] or flat.shape[1:] != self.data[k].shape[2:]:
                raise ValueError(f"buffer state field {k!r} has shape {tuple(flat.shape)}, expected "
                                 f"({offsets[-1]}, ...{self.data[k].shape[2:]})")
            for t in range(self.n_tasks):
                self.data[k][t, :rows[t]] = flat[offsets[t]:offsets[t + 1]]
        self.size[:], self.ptr[:] = size, ptr
