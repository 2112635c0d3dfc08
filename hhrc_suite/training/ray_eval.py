"""Meta-test a checkpoint task by task, serially or spread over Ray workers, with the same returns.

Each task's draws (the humans', z's and the policy's actions) come from streams
derived from (seed, task index) alone (`task_streams`), so what a task returns
does not depend on which tasks ran before it, beside it, or in which process:
N Ray actors, each holding its own environment (one MuJoCo scene for the physics
body, built afresh for each task), give the returns of one process. The
trainer's batched `meta_test` over all tasks at once shares one action stream
over the batch instead (faster in the symbolic body, used during training).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hhrc_suite.training.config import with_meta_test_settings
from hhrc_suite.training.experiment import CONTEXT_EPISODES
from hhrc_suite.training.pearl import PearlTrainer
from hhrc_suite.training.ray_support import fault_point, run_jobs, say_serial, start_ray


def task_streams(seed: int, index: int) -> tuple[int, int, int]:
    """(episode seed, torch seed, environment-building seed) of task ``index`` of a meta-test seeded with ``seed``."""
    return tuple(int(s) for s in np.random.SeedSequence([int(seed), int(index)]).generate_state(3))


def physics_factory(tasks, seed):
    from hhrc_suite.training.evaluation import physics_env_factory  # evaluation imports this module lazily

    return physics_env_factory(tasks, seed)


class TaskEvaluator:
    """A checkpoint's policy meta-testing one task at a time in an environment of its own (a Ray actor, or in-process)."""

    def __init__(self, checkpoint: str, first_task: Any, backend: str = "symbolic", settings: dict | None = None,
                 rollouts: int = 1):
        self.envs: list = []  # the physics environments the trainer built for the current task
        self.trainer = PearlTrainer.from_checkpoint(checkpoint, [first_task])  # built on the symbolic body
        if backend == "physics":
            self.trainer.set_env_factory(self._recording(physics_factory))
        self.trainer.cfg = with_meta_test_settings(self.trainer.cfg, settings or {})
        self.rollouts = int(rollouts)

    def _recording(self, factory):
        def make(tasks, seed):
            env = factory(tasks, seed)
            self.envs.append(env)
            return env
        return make

    def run(self, task: Any, index: int, seed: int) -> dict:
        """Returns after 0..3 context episodes on ``task``, and its physical failures (physics body)."""
        fault_point("eval_task")
        episode_seed, torch_seed, build_seed = task_streams(seed, index)
        # A fresh environment per task, built from the task's own seed: nothing carries over from the
        # task before (a task file's h1 profile, say, is drawn when the environment is set to the task).
        self.close()
        self.trainer.reset_envs()
        self.trainer.rng = np.random.default_rng(build_seed)
        self.trainer.gen.manual_seed(torch_seed)  # z samples and actions
        returns = self.trainer.meta_test([task], n_context_episodes=CONTEXT_EPISODES,
                                         n_eval_rollouts=self.rollouts, seed=episode_seed)[0]
        failures = [reason for env in self.envs for _, _, reason in env.physical_failures]
        steps = sum(env.steps_taken for env in self.envs)
        return {"index": int(index), "returns": [float(x) for x in returns], "failures": failures, "steps": steps}

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs.clear()


class FixedReturns:
    """Stands in for a trainer in `scores.meta_test_scores`, whose meta-test has already been run."""

    def __init__(self, returns: np.ndarray):
        self.returns = returns

    def meta_test(self, tasks, **_):
        return self.returns


def per_task_meta_test(checkpoint: str | Path, tasks: Sequence[Any], backend: str = "symbolic",
                       settings: dict | None = None, rollouts: int = 1, seed: int = 0, workers: int = 1,
                       address: str | None = None, max_retries: int = 2) -> dict:
    """Meta-test every task on its own streams, in this process (``workers`` 1) or over ``workers`` Ray
    actors. Returns {"returns": (n_tasks, 4) array, "physical_failures": [reasons], "high_level_steps",
    "executor", "workers", "retries"}; the returns do not depend on ``workers``."""
    if workers < 1:
        raise ValueError(f"workers: must be >= 1, got {workers}")
    checkpoint, tasks = str(checkpoint), list(tasks)
    ray = start_ray(num_cpus=workers, address=address, quiet=True) if workers > 1 else None
    if workers > 1 and ray is None:
        say_serial(f"the {len(tasks)} tasks")
    if ray is None:
        evaluator = TaskEvaluator(checkpoint, tasks[0], backend, settings, rollouts)
        rows = [evaluator.run(task, i, seed) for i, task in enumerate(tasks)]
        evaluator.close()
        retries: list = []
    else:
        actor = ray.remote(num_cpus=1, max_restarts=0)(TaskEvaluator)

        def new_actor():
            return actor.remote(checkpoint, tasks[0], backend, settings, rollouts)

        # no more actors than CPUs: an actor waiting for a CPU that the others hold would never start
        cpus = int(ray.cluster_resources().get("CPU", workers))
        pool = [new_actor() for _ in range(max(1, min(workers, len(tasks), cpus)))]

        def replace_dead(retry):  # a fresh actor (a new process, its own environment) takes the slot
            if retry.worker_died:
                pool[retry.slot] = new_actor()

        # longest tasks first (horizon ~ handovers): a long task started last would leave the other workers idle
        order = sorted(range(len(tasks)), key=lambda i: -tasks[i].horizon)
        done = run_jobs(ray, order, lambda i, slot: pool[slot].run.remote(tasks[i], i, seed),
                        slots=len(pool), max_retries=max_retries, on_retry=replace_dead)
        if done.failed:
            raise RuntimeError(f"meta-test: tasks {sorted(done.failed)} lost their worker {max_retries + 1} times: "
                               f"{next(iter(done.failed.values()))}")
        rows = [done.results[i] for i in range(len(tasks))]
        retries = [r.to_dict() for r in done.retries]
        for handle in pool:
            ray.kill(handle)
    return {
        "returns": np.array([r["returns"] for r in rows]),
        "physical_failures": [f for r in rows for f in r["failures"]],
        "high_level_steps": int(sum(r["steps"] for r in rows)),
        "executor": "serial" if ray is None else "ray",
        "workers": 1 if ray is None else len(pool),
        "retries": retries,
    }
