"""Run an experiment: baselines, the non-adaptive SAC, PEARL meta-training, meta-test.

The non-adaptive SAC baseline trains in a second thread alongside PEARL
(`ExperimentConfig.parallel_baseline`), or before it.

Faults: every learner writes a resume checkpoint (networks, optimizers, buffers, generator states)
at every evaluation interval, then state.json names it; a kill at any point leaves state.json
pointing at complete checkpoints, and ``--resume`` continues each learner from there on the same
schedule. Reproducible: without a wall-clock budget, the same config gives the same summary.json
(less WALL_CLOCK_KEYS and the resume record), interrupted and resumed or not. With a budget, where
training stops depends on the machine's speed.
"""

from __future__ import annotations

import dataclasses
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from hhrc_suite.training import checkpoint
from hhrc_suite.training.experiment import (
    ConfigError,
    ExperimentConfig,
    evaluate_baselines,
    load_tasks,
    machine_description,
    sample_tasks,
    save_tasks,
)
from hhrc_suite.training.faults import fault_point
from hhrc_suite.training.files import RunFolder, RunFolderError
from hhrc_suite.training.pearl import IterationAborted, PearlTrainer
from hhrc_suite.training.scores import EVAL_SEED, meta_test_scores
from hhrc_suite.training.signals import StopRequests
from hhrc_suite.training.summary import final_summary, write_meta_test

STATE_VERSION = 2
WALL_CLOCK_KEYS = ("wall_time_s", "machine", "run_dir")  # summary keys that differ between equal runs
LEARNERS = ("sac", "pearl")

__all__ = ["EVAL_SEED", "Interrupted", "WALL_CLOCK_KEYS", "final_summary", "meta_test_scores", "run_experiment"]


class Interrupted(Exception):
    """Raised after SIGINT/SIGTERM once what could be saved is on disk."""


class _Stopped(Exception):
    """A learner stopped early: a signal, or the other learner failed."""


@dataclass
class Learner:
    """One trainer of the run and its schedule; ``rows`` and ``checkpoint`` are what state.json holds."""

    name: str
    trainer: PearlTrainer
    total: int
    evaluate_at: Callable[[int], bool]
    deadline: float
    rows: list[dict] = field(default_factory=list)
    pending: list[dict] = field(default_factory=list)  # evaluations not yet covered by a checkpoint
    checkpoint: str | None = None
    committed: int = 0
    stopped_by_budget: bool = False


def seeded_trainer(cfg, tasks) -> PearlTrainer:
    """A trainer whose initial weights (torch's global generator) follow from its seed."""
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    random.seed(cfg.seed)
    return PearlTrainer(cfg, tasks)


def new_state() -> dict:
    return {"version": STATE_VERSION, "phase": "baselines", "wall_s": 0.0, "resumes": [],
            "learners": {name: {"iteration": 0, "checkpoint": None, "rows": [], "stopped_by_budget": False}
                         for name in LEARNERS}}


class Experiment:
    """One run folder, from a fresh start or a resume, to summary.json."""

    def __init__(self, cfg: ExperimentConfig | None, run_dir, resume: bool = False, device: str | None = None,
                 progress: bool = True, overwrite: bool = False):
        if not resume:
            if not isinstance(cfg, ExperimentConfig):
                raise ConfigError(f"a new run needs an ExperimentConfig, got {type(cfg).__name__}")
            cfg.validate()  # before the folder exists: a bad config leaves nothing behind
        self.folder = RunFolder(run_dir, create=not resume)
        self.progress = progress
        self.lock = threading.Lock()  # state.json, metrics.csv and TensorBoard are shared by the learners
        self.failed = threading.Event()  # a learner's thread raised
        self.stops = StopRequests()
        if resume:
            self.cfg, self.state = self._open(cfg, overwrite)
        else:
            self.cfg, self.state = self._create(cfg)
        if device is not None:
            self.cfg = dataclasses.replace(self.cfg, pearl=dataclasses.replace(self.cfg.pearl, device=device))
            self.cfg.validate()
        self.started = time.perf_counter() - self.state["wall_s"]
        self.learners: dict[str, Learner] = {}
        self.writer = None

    def _create(self, cfg: ExperimentConfig):
        if self.folder.file("state.json").exists():
            raise FileExistsError(f"{self.folder.path} already holds a run: pass --resume to continue it, or another --out")
        self.folder.write_json("config.json", cfg.to_dict())
        save_tasks(self.folder.file("tasks.json"), sample_tasks(cfg))
        state = new_state()
        self.folder.write_json("state.json", state)  # from here on --resume accepts the folder
        return cfg, state

    def _open(self, requested: ExperimentConfig | None, overwrite: bool):
        if not self.folder.file("state.json").exists():
            raise FileNotFoundError(f"--resume: {self.folder.path} has no state.json (not a run folder?)")
        saved = ExperimentConfig.from_dict(self.folder.read_json("config.json"))
        state = self.folder.read_json("state.json")
        if not isinstance(state, dict) or state.get("version") != STATE_VERSION:
            raise RunFolderError(f"--resume: {self.folder.path}/state.json is from an older hhrc_suite (no "
                                 "resumable checkpoints): start a new run")
        cfg = saved
        if requested is not None:
            changed = saved.changes_to(requested)
            fixed = [c for c in changed if c not in ExperimentConfig.runtime_fields()]
            if fixed:
                allowed = sorted(ExperimentConfig.runtime_fields())
                raise ConfigError(f"--resume: {', '.join(fixed)} differ from the run's config.json; a run continues "
                                  f"with the settings it started with (only {allowed} may change)")
            cfg = requested
        if state["phase"] == "done" and not overwrite:
            raise FileExistsError(f"--resume: {self.folder.path} is finished (summary.json); pass --overwrite to "
                                  "redo its final meta-test and overwrite summary.json")
        self.folder.clean_temp()
        state["resumes"].append({"phase": state["phase"],
                                 **{f"{n}_iteration": state["learners"][n]["iteration"] for n in LEARNERS}})
        return cfg, state

    # ---- the run ---------------------------------------------------------------------------------
    def run(self) -> dict:
        with self.stops:
            try:
                return self._run()
            except KeyboardInterrupt:
                self.stops.hard.set()
                raise Interrupted(self._interrupted_message()) from None
            finally:
                if self.writer is not None:
                    self.writer.close()

    def _interrupted_message(self) -> str:
        done = ", ".join(f"{n} at iteration {self.state['learners'][n]['iteration']}" for n in LEARNERS)
        return (f"{self.stops.signal_name or 'interrupted'}: checkpoints saved in {self.folder.path} ({done}); "
                f"continue with: hhrc-train --resume {self.folder.path}")

    def _run(self) -> dict:
        tasks = load_tasks(self.folder.file("tasks.json"))
        self.tasks = tasks
        self.eval_train = tasks["train"][: min(self.cfg.n_eval_train_tasks, len(tasks["train"]))]
        self.baselines = self._baselines()
        self.writer = _tb_writer(self.folder)
        self._build_learners()
        self._set_phase("training")
        self._train_all()
        self._set_phase("meta_test")
        fault_point("meta_test")
        summary = self._summary()
        self._set_phase("done")
        return summary

    def _baselines(self) -> dict:
        if self.folder.file("baselines.json").exists():
            return self.folder.read_json("baselines.json")
        fault_point("baselines")
        seed, episodes = self.cfg.seed * 7919, self.cfg.baseline_episodes
        baselines = {"train": evaluate_baselines(self.eval_train, episodes, seed=seed + 1),
                     "heldout": evaluate_baselines(self.tasks["heldout"], episodes, seed=seed + 50_000)}
        if self.tasks.get("validation"):
            baselines["validation"] = evaluate_baselines(self.tasks["validation"], episodes, seed=seed + 90_000)
        self.folder.write_json("baselines.json", baselines)
        return baselines

    def _set_phase(self, phase: str) -> None:
        with self.lock:
            self.state["phase"] = phase
            self._save_state()

    def _save_state(self) -> None:
        """state.json and metrics.csv from the committed learners (call with the lock held)."""
        self.state["wall_s"] = time.perf_counter() - self.started
        for name, learner in self.learners.items():
            self.state["learners"][name] = {"iteration": learner.committed, "checkpoint": learner.checkpoint,
                                            "rows": learner.rows, "stopped_by_budget": learner.stopped_by_budget}
        rows = [r for n in LEARNERS for r in self.state["learners"][n]["rows"]]
        for n in LEARNERS:  # the old state.json keys, kept for readers of the first format
            self.state[f"{n}_iteration"] = self.state["learners"][n]["iteration"]
        self.state["rows"] = rows
        self.folder.write_json("state.json", self.state)
        self.folder.write_metrics(rows)

    # ---- learners ----------------------------------------------------------------------------------
    def _build_learners(self) -> None:
        cfg = self.cfg
        # The budget: PEARL (and the SAC running beside it) get all of it less a reserve for the final
        # meta-test; a SAC trained first gets its fraction.
        budget = cfg.time_budget_s if cfg.time_budget_s > 0 else float("inf")
        pearl_deadline = self.started + 0.93 * budget
        sac_deadline = pearl_deadline if cfg.parallel_baseline else self.started + cfg.sac_time_fraction * budget
        sac_cfg = dataclasses.replace(cfg.pearl, latent_dim=0, seed=cfg.pearl.seed + 1)  # z = None: no encoder
        plans = {"sac": (sac_cfg, cfg.sac_iterations, lambda it: it % cfg.eval_every == 0 or it == cfg.sac_iterations,
                         sac_deadline),
                 "pearl": (cfg.pearl, cfg.iterations, lambda it: it % cfg.eval_every == 0 or it == cfg.iterations,
                           pearl_deadline)}
        for name in LEARNERS:
            pcfg, total, evaluate_at, deadline = plans[name]
            learner = Learner(name, seeded_trainer(pcfg, self.tasks["train"]), total, evaluate_at, deadline)
            self._restore(learner, self.state["learners"][name])
            self.learners[name] = learner
        with self.lock:
            self._save_state()  # drops rows that no checkpoint covered (a kill after an evaluation)
        for learner in self.learners.values():
            self._remove_stale_checkpoints(learner)
            if learner.checkpoint is not None:  # the public policy file may lag after a kill
                learner.trainer.save_checkpoint(self.folder.file(f"{learner.name}.pt"))

    def _restore(self, learner: Learner, saved: dict) -> None:
        learner.rows = list(saved["rows"])
        learner.stopped_by_budget = bool(saved["stopped_by_budget"])
        if saved["checkpoint"] is None:
            return
        path = self.folder.file(saved["checkpoint"])
        ckpt = checkpoint.read(path)
        if not checkpoint.has_resume_state(ckpt) or int(ckpt["iteration"]) != saved["iteration"]:
            raise checkpoint.CheckpointError(f"checkpoint {str(path)!r} is not the resume checkpoint of iteration "
                                             f"{saved['iteration']} that state.json names")
        checkpoint.restore(learner.trainer, ckpt, path)
        learner.checkpoint, learner.committed = saved["checkpoint"], learner.trainer.iteration

    def _remove_stale_checkpoints(self, learner: Learner) -> None:
        for p in self.folder.file("checkpoints").glob(f"{learner.name}-*.pt"):
            if f"checkpoints/{p.name}" != learner.checkpoint:
                p.unlink(missing_ok=True)

    def _commit(self, learner: Learner) -> None:
        """Resume checkpoint first, then state.json naming it, then the public policy file; old ones last."""
        trainer = learner.trainer
        if learner.committed == trainer.iteration and learner.checkpoint is not None and not learner.pending:
            return
        self.folder.file("checkpoints").mkdir(exist_ok=True)
        name = f"checkpoints/{learner.name}-{trainer.iteration:06d}.pt"
        trainer.save_checkpoint(self.folder.file(name), resume=True)
        fault_point("before_state", Path(name).name)
        with self.lock:
            learner.rows += learner.pending
            learner.pending = []
            learner.checkpoint, learner.committed = name, trainer.iteration
            self._save_state()
        trainer.save_checkpoint(self.folder.file(f"{learner.name}.pt"))
        self._remove_stale_checkpoints(learner)

    def _train_all(self) -> None:
        self.stops.training = True
        sac, pearl = self.learners["sac"], self.learners["pearl"]
        thread = None
        try:
            if self.cfg.parallel_baseline:
                thread = LearnerThread(lambda: self._train(sac, position=1), self.failed)
                thread.start()
            else:
                self._train(sac)
            self._train(pearl)
        except _Stopped:
            pass
        finally:
            if thread is not None:
                while thread.is_alive():
                    thread.join(0.2)
        self.stops.training = False
        if thread is not None and thread.error is not None:
            raise thread.error
        if self.stops.soft.is_set():
            raise Interrupted(self._interrupted_message())

    def _train(self, learner: Learner, position: int = 0) -> None:
        trainer = learner.trainer
        bar = tqdm(total=learner.total, initial=trainer.iteration, desc=learner.name, unit="it",
                   disable=not self.progress, dynamic_ncols=True, position=position)
        stats: dict = {}
        if trainer.iteration == 0 and not any(r["iteration"] == 0 for r in learner.rows + learner.pending):
            self._evaluate(learner, stats)  # Fig. 3 starts from the untrained policy
        try:
            while trainer.iteration < learner.total and not learner.stopped_by_budget:
                if self.failed.is_set() or self.stops.soft.is_set():
                    raise _Stopped
                if time.perf_counter() > learner.deadline:
                    learner.stopped_by_budget = True
                    if not any(r["iteration"] == trainer.iteration for r in learner.rows + learner.pending):
                        self._evaluate(learner, stats)
                    break
                stats = self._iteration(learner, bar)
        except IterationAborted:
            raise _Stopped from None
        except _Stopped:
            self._commit(learner)  # at an iteration boundary: the state is exact
            raise
        finally:
            bar.close()
        self._commit(learner)

    def _iteration(self, learner: Learner, bar) -> dict:
        trainer = learner.trainer
        stats = trainer.train_iteration(stop=lambda: self.stops.hard.is_set() or self.failed.is_set())
        trainer.reset_envs()  # see PearlTrainer.reset_envs: a resume rebuilds them the same way
        bar.update(1)
        bar.set_postfix(ret=f"{stats.get('collect_return', float('nan')):.1f}",
                        alpha=f"{stats.get('alpha', float('nan')):.3f}")
        if self.writer is not None:
            with self.lock:
                for k, v in stats.items():
                    self.writer.add_scalar(f"{learner.name}/{k}", v, trainer.env_steps)
        if learner.evaluate_at(trainer.iteration):
            row = self._evaluate(learner, stats)
            bar.set_postfix(heldout=f"{row['heldout_score']:.2f}", train=f"{row['train_score']:.2f}")
        if trainer.iteration % self.cfg.eval_every == 0:
            self._commit(learner)
        fault_point(f"{learner.name}_iteration")
        return stats

    def _evaluate(self, learner: Learner, stats: dict) -> dict:
        trainer = learner.trainer
        held = meta_test_scores(trainer, self.tasks["heldout"], self.baselines["heldout"], 1)
        train = meta_test_scores(trainer, self.eval_train, self.baselines["train"], 1)
        extra = {}
        if "validation" in self.baselines:
            val = meta_test_scores(trainer, self.tasks["validation"], self.baselines["validation"], 1)
            extra = {"validation_return": val["final_return"], "validation_score": val["score"]}
        trainer.reset_envs()
        row = {
            "phase": learner.name, "iteration": trainer.iteration, "env_steps": trainer.env_steps,
            "wall_s": round(time.perf_counter() - self.started, 1),
            "train_return": train["final_return"], "heldout_return": held["final_return"],
            "train_score": train["score"], "heldout_score": held["score"], **extra,
            **{k: float(v) for k, v in stats.items() if k not in ("iteration", "env_steps")},
        }
        learner.pending.append(row)
        if self.writer is not None:
            with self.lock:
                for k in ("train_return", "heldout_return", "train_score", "heldout_score"):
                    self.writer.add_scalar(f"{learner.name}/eval_{k}", row[k], trainer.env_steps)
        return row

    # ---- the final meta-test ---------------------------------------------------------------------------
    def _summary(self) -> dict:
        pearl, sac = self.learners["pearl"].trainer, self.learners["sac"].trainer
        flags = {f"{n}_stopped_by_budget": self.learners[n].stopped_by_budget for n in LEARNERS}
        summary, per_task = final_summary(self.cfg, pearl, sac, self.tasks, self.baselines, self.eval_train, flags)
        write_meta_test(self.folder, per_task)
        summary["resumed_from"] = self.state["resumes"]
        summary["wall_time_s"] = round(time.perf_counter() - self.started, 1)
        summary["machine"] = machine_description()
        summary["run_dir"] = str(self.folder.path)
        self.folder.write_json("summary.json", summary)
        from hhrc_suite.training.plots import plot_adaptation, plot_fig3  # matplotlib: 1.4 s to import

        rows = [r for n in LEARNERS for r in self.learners[n].rows]
        plot_fig3(rows, summary, self.folder.file("fig3.png"), self.baselines)
        plot_adaptation(summary, self.folder.file("adaptation.png"))
        return summary


class LearnerThread(threading.Thread):
    """Trains one learner beside the main thread; keeps its exception for the main thread to re-raise.

    It computes with the torch threads of the thread that made it (``pearl.torch_num_threads``): MKL keeps its
    thread count per OS thread, and a new thread's matmuls ran at the process default (the machine's cores) until
    some op happened to set it there, so the same step could give other floats on another machine."""

    def __init__(self, target, failed: threading.Event):
        super().__init__(name="sac", daemon=True)
        self._target_fn, self._failed = target, failed
        self._torch_threads = torch.get_num_threads()
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            torch.set_num_threads(self._torch_threads)
            self._target_fn()
        except _Stopped:
            pass
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            self.error = e
            self._failed.set()  # no point training PEARL on: the run cannot be summarised


def _tb_writer(folder: RunFolder):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is a dependency; a broken install should not stop training
        return None
    return SummaryWriter(str(folder.file("tb")))


def run_experiment(cfg: ExperimentConfig | None, run_dir: str | Path, resume: bool = False,
                   device: str | None = None, progress: bool = True, overwrite: bool = False) -> dict:
    """Run (or, with ``resume``, continue) the experiment in ``run_dir``; returns summary.json's contents.

    ``resume`` with a ``cfg``: only runtime fields may differ from the run's own config
    (``ExperimentConfig.runtime_fields``). ``overwrite``: a finished run redoes its final meta-test.
    """
    return Experiment(cfg, run_dir, resume, device, progress, overwrite).run()
