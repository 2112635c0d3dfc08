"""Run an experiment: baselines, the non-adaptive SAC, PEARL meta-training, meta-test.

The non-adaptive SAC baseline trains in a second thread alongside PEARL
(`ExperimentConfig.parallel_baseline`), or before it.

Resumable: the run folder's state.json says which phase and iteration were
reached; checkpoints hold networks and optimizers (replay buffers are refilled
by a fresh initial collection on resume, as PEARL's first iteration does).
Ctrl-C saves a checkpoint of every phase it interrupts, then exits.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from hhrc_suite.tasks.scoring import iqm_normalized_score, mean_normalized_score
from hhrc_suite.training.experiment import (
    CONTEXT_EPISODES,
    ExperimentConfig,
    RunFolder,
    best_heuristic,
    evaluate_baselines,
    load_tasks,
    machine_description,
    sample_tasks,
    save_tasks,
)
from hhrc_suite.training.pearl import PearlTrainer
from hhrc_suite.training.plots import plot_adaptation, plot_fig3

EVAL_SEED = 12345  # humans' seed of every meta-test: all evaluations see the same draws


class Interrupted(Exception):
    """Raised after Ctrl-C once the checkpoint is safe on disk."""


class _Stopped(Exception):
    """A phase running in a thread was asked to stop (Ctrl-C in the main thread)."""


class PhaseThread(threading.Thread):
    """Runs one training phase; keeps its exception for the main thread to re-raise."""

    def __init__(self, target, name: str, stop: threading.Event):
        super().__init__(name=name, daemon=True)
        self._target_fn = target
        self._stop_all = stop
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            self._target_fn()
        except _Stopped:
            pass
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            self.error = e
            self._stop_all.set()  # no point training PEARL on: the run cannot be summarised


def _tb_writer(folder: RunFolder):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is a dependency; a broken install should not stop training
        return None
    return SummaryWriter(str(folder.file("tb")))


def meta_test_scores(trainer: PearlTrainer, tasks, baselines: dict, rollouts: int) -> dict:
    """Returns after 0..3 context episodes, and normalised scores against the baselines."""
    returns = trainer.meta_test(tasks, n_context_episodes=CONTEXT_EPISODES, n_eval_rollouts=rollouts, seed=EVAL_SEED)
    final = returns[:, -1]
    return {
        "returns": returns,
        "final_return": float(final.mean()),
        "score": iqm_normalized_score(final, baselines["random"], baselines["oracle"]),
        "score_mean": mean_normalized_score(final, baselines["random"], baselines["oracle"]),
        "curve": returns.mean(axis=0).tolist(),
        "score_curve": [iqm_normalized_score(returns[:, k], baselines["random"], baselines["oracle"])
                        for k in range(returns.shape[1])],
    }


def run_experiment(cfg: ExperimentConfig, run_dir: str | Path, resume: bool = False,
                   device: str | None = None, progress: bool = True) -> dict:
    folder = RunFolder(run_dir)
    if resume:
        if not folder.file("state.json").exists():
            raise FileNotFoundError(f"--resume: {folder.path} has no state.json (not a run folder?)")
        cfg = ExperimentConfig.from_dict(folder.read_json("config.json"))
        state = folder.read_json("state.json")
        tasks = load_tasks(folder.file("tasks.json"))
        baselines = folder.read_json("baselines.json")
    else:
        if folder.file("state.json").exists():
            raise FileExistsError(f"{folder.path} already holds a run: pass --resume to continue it, or another --out")
        cfg.validate()
        folder.write_json("config.json", cfg.to_dict())
        tasks = sample_tasks(cfg)
        save_tasks(folder.file("tasks.json"), tasks)
        state = {"sac_iteration": 0, "pearl_iteration": 0, "rows": [], "wall_s": 0.0, "env_steps": 0}
        baselines = None
    if device is not None:
        cfg = dataclasses.replace(cfg, pearl=dataclasses.replace(cfg.pearl, device=device))
    n_eval = min(cfg.n_eval_train_tasks, len(tasks["train"]))
    eval_train = tasks["train"][:n_eval]
    started = time.perf_counter() - state["wall_s"]

    if baselines is None:
        baselines = {
            "train": evaluate_baselines(eval_train, cfg.baseline_episodes, seed=cfg.seed * 7919 + 1),
            "heldout": evaluate_baselines(tasks["heldout"], cfg.baseline_episodes, seed=cfg.seed * 7919 + 50_000),
        }
        folder.write_json("baselines.json", baselines)
        folder.write_json("state.json", state)

    writer = _tb_writer(folder)
    lock = threading.Lock()  # state, metrics.csv and TensorBoard are shared by the two phases
    stop = threading.Event()  # set by the main thread on Ctrl-C or when a phase fails

    def save_state():
        with lock:
            state["wall_s"] = time.perf_counter() - started
            folder.write_json("state.json", state)

    def train_phase(name: str, trainer: PearlTrainer, total: int, key: str, ckpt: Path, evaluate_at,
                    deadline: float, position: int = 0) -> None:
        bar = tqdm(total=total, initial=state[key], desc=name, unit="it", disable=not progress, dynamic_ncols=True,
                   position=position)
        stats: dict = {}
        try:
            while state[key] < total:
                if stop.is_set():
                    raise _Stopped
                if time.perf_counter() > deadline:
                    state[f"{name}_stopped_by_budget"] = True
                    if not any(r["phase"] == name and r["iteration"] == trainer.iteration for r in state["rows"]):
                        evaluate(name, trainer, stats)
                    break
                stats = trainer.train_iteration()
                state[key] = trainer.iteration
                bar.update(1)
                bar.set_postfix(ret=f"{stats.get('collect_return', float('nan')):.1f}",
                                alpha=f"{stats.get('alpha', float('nan')):.3f}")
                if writer is not None:
                    with lock:
                        for k, v in stats.items():
                            writer.add_scalar(f"{name}/{k}", v, trainer.env_steps)
                if evaluate_at(state[key], total):
                    row = evaluate(name, trainer, stats)
                    bar.set_postfix(heldout=f"{row['heldout_score']:.2f}", train=f"{row['train_score']:.2f}")
                    trainer.save_checkpoint(ckpt)
                    save_state()
        except (KeyboardInterrupt, _Stopped):
            trainer.save_checkpoint(ckpt)
            save_state()
            bar.close()
            raise
        bar.close()
        trainer.save_checkpoint(ckpt)
        save_state()

    def evaluate(name: str, trainer: PearlTrainer, stats: dict) -> dict:
        held = meta_test_scores(trainer, tasks["heldout"], baselines["heldout"], 1)
        train = meta_test_scores(trainer, eval_train, baselines["train"], 1)
        row = {
            "phase": name, "iteration": trainer.iteration, "env_steps": trainer.env_steps,
            "wall_s": round(time.perf_counter() - started, 1),
            "train_return": train["final_return"], "heldout_return": held["final_return"],
            "train_score": train["score"], "heldout_score": held["score"],
            **{k: float(v) for k, v in stats.items() if k not in ("iteration", "env_steps")},
        }
        with lock:
            state["rows"].append(row)
            folder.append_metrics(row)
            if writer is not None:
                for k in ("train_return", "heldout_return", "train_score", "heldout_score"):
                    writer.add_scalar(f"{name}/eval_{k}", row[k], trainer.env_steps)
        return row

    def make_trainer(pearl_cfg, ckpt: Path, key: str) -> PearlTrainer:
        trainer = PearlTrainer(pearl_cfg, tasks["train"])
        if state[key] > 0 and ckpt.exists():
            trainer.load_checkpoint(ckpt)
            state[key] = trainer.iteration  # the checkpoint is the truth if state.json ran ahead of it
        return trainer

    # The budget: PEARL (and the SAC running beside it) get all of it less a reserve for the final
    # meta-test; a SAC trained first gets its fraction.
    budget = cfg.time_budget_s if cfg.time_budget_s > 0 else float("inf")
    pearl_deadline = started + 0.93 * budget
    sac_deadline = pearl_deadline if cfg.parallel_baseline else started + cfg.sac_time_fraction * budget

    # 1. the non-adaptive discrete SAC: the same trainer without the encoder (z = None)
    sac_cfg = dataclasses.replace(cfg.pearl, latent_dim=0, seed=cfg.pearl.seed + 1)
    sac = make_trainer(sac_cfg, folder.file("sac.pt"), "sac_iteration")
    pearl = make_trainer(cfg.pearl, folder.file("pearl.pt"), "pearl_iteration")

    def sac_phase():
        train_phase("sac", sac, cfg.sac_iterations, "sac_iteration", folder.file("sac.pt"),
                    lambda it, total: it == total, sac_deadline, position=1 if cfg.parallel_baseline else 0)

    def pearl_phase():
        train_phase("pearl", pearl, cfg.iterations, "pearl_iteration", folder.file("pearl.pt"),
                    lambda it, total: it % cfg.eval_every == 0 or it == total, pearl_deadline)

    # 2. PEARL (in the main thread, which receives Ctrl-C), with the SAC beside it or after it
    sac_thread = PhaseThread(sac_phase, "sac", stop) if cfg.parallel_baseline else None
    try:
        if sac_thread is None:
            sac_phase()
        else:
            sac_thread.start()
        pearl_phase()
    except KeyboardInterrupt:
        stop.set()
        if sac_thread is not None:
            sac_thread.join()
        raise Interrupted(f"interrupted: checkpoints saved in {folder.path}; continue with --resume {folder.path}")
    except _Stopped:  # the SAC thread failed and stopped PEARL; its error is raised below
        pass
    if sac_thread is not None:
        sac_thread.join()
        if sac_thread.error is not None:
            raise sac_thread.error

    # 3. the final meta-test, with more rollouts per context step
    summary = final_summary(cfg, pearl, sac, tasks, baselines, eval_train, state)
    summary["wall_time_s"] = round(time.perf_counter() - started, 1)
    summary["machine"] = machine_description()
    summary["run_dir"] = str(folder.path)
    folder.write_json("summary.json", summary)
    plot_fig3(state["rows"], summary, folder.file("fig3.png"), baselines)
    plot_adaptation(summary, folder.file("adaptation.png"))
    save_state()
    if writer is not None:
        writer.close()
    return summary


def final_summary(cfg, pearl, sac, tasks, baselines, eval_train, state_flags: dict) -> dict:
    held = meta_test_scores(pearl, tasks["heldout"], baselines["heldout"], cfg.eval_rollouts)
    train = meta_test_scores(pearl, eval_train, baselines["train"], cfg.eval_rollouts)
    sac_held = meta_test_scores(sac, tasks["heldout"], baselines["heldout"], cfg.eval_rollouts)
    sac_train = meta_test_scores(sac, eval_train, baselines["train"], cfg.eval_rollouts)
    b_held = baselines["heldout"]
    heuristic = best_heuristic(b_held)
    oracle, rand, sac_ret = float(np.mean(b_held["oracle"])), float(np.mean(b_held["random"])), sac_held["final_return"]
    gap = oracle - sac_ret
    return {
        # the contract (issue #4)
        "heldout_return": held["final_return"],
        "train_return": train["final_return"],
        "theoretical_max": float(np.mean(b_held["theoretical_max"])),
        "oracle_return": oracle,
        "non_adaptive_return": sac_ret,
        "random_return": rand,
        "heldout_normalized_score": held["score"],
        # more
        "train_normalized_score": train["score"],
        "heldout_normalized_score_mean": held["score_mean"],
        "train_normalized_score_mean": train["score_mean"],
        "non_adaptive_normalized_score": sac_held["score"],
        "non_adaptive_train_return": sac_train["final_return"],
        "heuristic_return": float(np.mean(b_held[heuristic])),
        "heuristic_name": heuristic,
        "heuristic_normalized_score": iqm_normalized_score(b_held[heuristic], b_held["random"], b_held["oracle"]),
        "gap_closed": (held["final_return"] - sac_ret) / gap if abs(gap) > 1e-9 else float("nan"),
        "train_minus_heldout_score": train["score"] - held["score"],
        "adaptation": {
            "heldout_return": held["curve"], "train_return": train["curve"],
            "heldout_score": held["score_curve"], "train_score": train["score_curve"],
            "non_adaptive_heldout_return": sac_held["curve"],
        },
        "n_train_tasks": len(tasks["train"]), "n_heldout_tasks": len(tasks["heldout"]),
        "pearl_iterations": pearl.iteration, "pearl_env_steps": pearl.env_steps,
        "sac_iterations": sac.iteration, "seed": cfg.seed,
        "stopped_by_budget": bool(state_flags.get("pearl_stopped_by_budget") or state_flags.get("sac_stopped_by_budget")),
        "score_aggregate": "interquartile mean of per-task scores (rliable); *_mean keys hold plain means",
    }
