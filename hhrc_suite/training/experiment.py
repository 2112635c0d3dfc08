"""The paper's experiment, made real: meta-train PEARL, meta-test it, compare baselines.

One `ExperimentConfig` says everything a run does. `run_experiment` writes a
run folder::

    RUN/config.json        the config it ran (feed it back with --config)
    RUN/tasks.json         the training and held-out tasks (TaskSpec JSON)
    RUN/baselines.json     per-task returns of random, heuristics, oracle, theoretical max
    RUN/pearl.pt, sac.pt   policy checkpoints (torch.load(..., weights_only=True)), for hhrc-eval
    RUN/checkpoints/       each learner's last resume checkpoint (adds buffers and generator states)
    RUN/state.json         progress and the checkpoints --resume continues from
    RUN/metrics.csv        one row per evaluation (and TensorBoard events in RUN/tb/)
    RUN/summary.json       the final numbers
    RUN/fig3.png           returns against training steps, with the baselines as lines
    RUN/adaptation.png     return after 0, 1, 2, 3 context episodes
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hhrc_suite.tasks import TaskDistribution, TaskSpec, baseline_policies, theoretical_max
from hhrc_suite.tasks.episode import mean_return
from hhrc_suite.training.config import RUNTIME_FIELDS, ConfigError, PearlConfig, with_legacy_fields
from hhrc_suite.training.files import atomic_write_text
from hhrc_suite.training.scores import CONTEXT_EPISODES
from hhrc_suite.training.validation import boolean, device, integer, number

__all__ = ["CONTEXT_EPISODES", "ConfigError", "ExperimentConfig", "best_heuristic", "evaluate_baselines",
           "VARIANTS", "load_tasks", "machine_description", "quick_config", "sample_tasks", "save_tasks"]


# `pearl.variant` presets. "structured": the project's PEARL (color-equivariant heads with FiLM, the
# slot latent that reads h2's order). "paper": PEARL as Rakelly et al. ran it: a flat latent from a
# generic MLP over (s, a, r, s'), plain MLP actor and critics, nothing task-specific in the networks
# (the observation itself still carries the env's hand-built candidate-fit features).
VARIANTS = {
    # meta-test: z re-inferred after every step, on the posterior mean (chosen on validation, docs/training.md 12-25)
    "structured": dict(variant="structured", architecture="color_equivariant", hidden_sizes=(64,), film=True,
                       slot_latent_dim=2, num_grad_steps_per_iteration=100,
                       eval_online_context=True, eval_posterior_mean=True),
    # PEARL's own protocol at meta-test too: one z per episode, sampled
    "paper": dict(variant="paper", architecture="mlp", hidden_sizes=(128, 128), film=False, slot_latent_dim=0,
                  num_grad_steps_per_iteration=100, eval_online_context=False, eval_posterior_mean=False),
}


@dataclass
class ExperimentConfig:
    seed: int = 0  # baselines, networks, data collection (and the tasks when suite is "")
    # Tasks: the first n_* of each split of this shipped suite (tasks/suites/, the same for every seed,
    # so that runs stay comparable); "" draws them from TaskDistribution.default() instead.
    suite: str = "hhrc-v2"
    n_train_tasks: int = 150  # meta-training tasks, from the "train" split
    n_heldout_tasks: int = 40  # meta-test tasks from the test region ("heldout" in file and key names)
    n_validation_tasks: int = 40  # tasks of the validation region: hyperparameters are chosen on these only
    n_eval_train_tasks: int = 20  # training tasks meta-tested at each evaluation
    # Without a suite, validation and test tasks come from this seed, the same for every training seed:
    # scores of several seeds are then a (runs x tasks) matrix for rliable's stratified bootstrap.
    eval_task_seed: int = 2026
    # A fixed schedule (the run's length does not depend on the machine): 60 x 100 gradient steps,
    # evaluated at iteration 0 and every 3 iterations (21 points), chosen on the validation region;
    # timings and the runs behind the choice in docs/training.md (2026-12-25).
    iterations: int = 60  # PEARL meta-training iterations (fewer only if a time_budget_s runs out first)
    eval_every: int = 3  # iterations between evaluations (and checkpoints); iteration 0 is always evaluated
    sac_iterations: int = 60  # non-adaptive discrete SAC baseline iterations (latent_dim=0)
    baseline_episodes: int = 4  # episodes per task for the random/heuristic/oracle baselines
    eval_rollouts: int = 2  # rollouts per context step in the final meta-test
    # Wall-clock budget of the whole run in seconds (0: none, the default: a budget makes where training
    # stops depend on the machine). Training stops early when it is spent, keeping time for the meta-test.
    time_budget_s: float = 0.0
    # Train the non-adaptive SAC in a second thread while PEARL trains (torch releases the GIL in its ops,
    # so on two cores both get the whole budget; docs/log.md). False: SAC first, in sac_time_fraction of it.
    parallel_baseline: bool = True
    sac_time_fraction: float = 0.2
    # The experiment's networks: color-equivariant, with the slot latent that reads h2's order (docs/log.md).
    pearl: PearlConfig = field(default_factory=lambda: PearlConfig(**VARIANTS["structured"]))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["pearl"] = self.pearl.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ExperimentConfig":
        if not isinstance(d, dict):
            raise ConfigError("config: expected a JSON object")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"config: unknown field {unknown[0]!r} (known: {sorted(names)})")
        kw = dict(d)
        if "suite" not in kw and names - {"suite"} <= set(kw):
            kw["suite"] = ""  # a whole config.json written before suites: its tasks were drawn, not a suite's
        pearl = kw.pop("pearl", {})
        if not isinstance(pearl, dict):
            raise ConfigError("config.pearl: expected an object of PearlConfig fields")
        # fields not given keep the experiment's defaults (which differ from PearlConfig's own)
        defaults = cls().pearl.to_dict()
        try:
            pearl_cfg = PearlConfig.from_dict({**defaults, **with_legacy_fields(pearl)})
        except ConfigError as e:
            raise ConfigError(f"config.{e}") from None
        cfg = cls(**kw, pearl=pearl_cfg)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """Every field, the PEARL section included; raises ConfigError naming it (``config.<name>``)."""
        integer("config.seed", self.seed, 0, 2**31 - 1)
        integer("config.eval_task_seed", self.eval_task_seed, 0, 2**31 - 1)
        _check_suite(self)
        for name in ("n_train_tasks", "n_heldout_tasks", "n_validation_tasks", "n_eval_train_tasks", "eval_every",
                     "baseline_episodes", "eval_rollouts"):
            integer(f"config.{name}", getattr(self, name), 1)
        if self.n_eval_train_tasks > self.n_train_tasks:
            raise ConfigError(f"config.n_eval_train_tasks ({self.n_eval_train_tasks}) must be <= "
                              f"config.n_train_tasks ({self.n_train_tasks})")
        for name in ("iterations", "sac_iterations"):
            integer(f"config.{name}", getattr(self, name), 0)
        number("config.time_budget_s", self.time_budget_s, 0.0, None)
        boolean("config.parallel_baseline", self.parallel_baseline)
        number("config.sac_time_fraction", self.sac_time_fraction, 0.0, 1.0, lo_open=True, hi_open=True)
        if not isinstance(self.pearl, PearlConfig):
            raise ConfigError(f"config.pearl: expected a PearlConfig, got {type(self.pearl).__name__}")
        try:
            self.pearl.validate()
            device("pearl.device", self.pearl.device)  # before any work: is the device there?
        except ConfigError as e:
            raise ConfigError(f"config.{e}") from None

    @staticmethod
    def runtime_fields() -> frozenset[str]:
        """Fields a resumed run may change: where it runs and how the final meta-test acts."""
        return frozenset({"eval_rollouts"}) | {f"pearl.{n}" for n in RUNTIME_FIELDS}

    def changes_to(self, other: "ExperimentConfig") -> list[str]:
        """Dotted names of the fields whose values differ in ``other``."""
        a, b = _flatten(self.to_dict()), _flatten(other.to_dict())
        return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))

    def with_overrides(self, overrides: list[str]) -> "ExperimentConfig":
        """Apply `key=value` strings (`pearl.kl_lambda=1.0`); values are parsed as JSON."""
        d = self.to_dict()
        # a variant preset first, so that the other --set pairs may still change its fields
        for item in overrides:
            key, _, raw = item.partition("=")
            if key == "pearl.variant":
                if raw not in VARIANTS:
                    raise ConfigError(f"--set pearl.variant: one of {sorted(VARIANTS)}, got {raw!r}")
                d["pearl"].update(VARIANTS[raw])
        for item in overrides:
            if "=" not in item:
                raise ConfigError(f"--set {item!r}: expected key=value")
            key, raw = item.split("=", 1)
            try:
                value = json.loads(raw)
            except json.JSONDecodeError:
                value = raw
            target, parts = d, key.split(".")
            for part in parts[:-1]:
                if not isinstance(target.get(part), dict):
                    raise ConfigError(f"--set {key}: {part!r} is not a section")
                target = target[part]
            if parts[-1] not in target:
                raise ConfigError(f"--set {key}: unknown field")
            target[parts[-1]] = value
        return ExperimentConfig.from_dict(d)


def quick_config(seed: int = 0) -> ExperimentConfig:
    """A tiny run for tests and smoke checks (well under a minute on two cores)."""
    return ExperimentConfig(
        seed=seed, n_train_tasks=8, n_heldout_tasks=6, n_validation_tasks=4, n_eval_train_tasks=6, iterations=6, eval_every=3,
        sac_iterations=3, baseline_episodes=4, eval_rollouts=1,
        time_budget_s=0.0,
        pearl=PearlConfig(seed=seed, architecture="mlp", num_grad_steps_per_iteration=40, meta_batch_size=4, batch_size=64,
                          context_batch_size=32, num_tasks_per_collect=4, hidden_sizes=(64, 64),
                          encoder_hidden_sizes=(64, 64), eval_online_context=True, eval_posterior_mean=True),
    )  # meta-tests as the default preset does


# ---- tasks and baselines --------------------------------------------------------------------------
def _check_suite(cfg: ExperimentConfig) -> None:
    if not isinstance(cfg.suite, str):
        raise ConfigError(f"config.suite: expected a suite name or \"\", got {cfg.suite!r}")
    if not cfg.suite:
        return
    from hhrc_suite.tasks.suites import available_suites, suite_sizes

    if cfg.suite not in available_suites():
        raise ConfigError(f"config.suite: {cfg.suite!r} is not shipped (available: {available_suites()}, "
                          "or \"\" to sample tasks)")
    sizes = suite_sizes(cfg.suite)
    for name, split in (("n_train_tasks", "train"), ("n_validation_tasks", "validation"), ("n_heldout_tasks", "test")):
        if getattr(cfg, name) > sizes[split]:
            raise ConfigError(f"config.{name} ({getattr(cfg, name)}) exceeds suite {cfg.suite!r}'s {sizes[split]} "
                              f"{split} tasks")


def experiment_distribution(cfg: ExperimentConfig) -> TaskDistribution:
    """The distribution the run's tasks come from: its suite's (the prior the Bayes-adaptive reference
    assumes, and the regions), or the default's when tasks are drawn."""
    if cfg.suite:
        from hhrc_suite.tasks.suites import suite_distribution

        return suite_distribution(cfg.suite)
    return TaskDistribution.default()


def sample_tasks(cfg: ExperimentConfig) -> dict[str, list[TaskSpec]]:
    """The run's tasks: the first n_* of the suite's splits, or drawn from the default distribution."""
    if cfg.suite:
        suite = TaskDistribution.suite(cfg.suite)
        return {"train": suite["train"][:cfg.n_train_tasks], "heldout": suite["test"][:cfg.n_heldout_tasks],
                "validation": suite["validation"][:cfg.n_validation_tasks]}
    dist = TaskDistribution.default()
    rng, eval_rng = np.random.default_rng(cfg.seed), np.random.default_rng(cfg.eval_task_seed)
    return {
        "train": dist.sample_many(rng, cfg.n_train_tasks, "train"),
        "heldout": dist.sample_many(eval_rng, cfg.n_heldout_tasks, "test"),
        "validation": dist.sample_many(eval_rng, cfg.n_validation_tasks, "validation"),
    }


def save_tasks(path: Path, tasks: dict[str, list[TaskSpec]]) -> None:
    atomic_write_text(path, json.dumps({k: [t.to_dict() for t in v] for k, v in tasks.items()}, indent=1))


def load_tasks(path: Path) -> dict[str, list[TaskSpec]]:
    data = json.loads(path.read_text())
    out = {}
    for split, specs in data.items():
        tasks = []
        for d in specs:
            spec = TaskSpec.from_dict(d)
            spec.meta["split"] = split
            tasks.append(spec)
        out[split] = tasks
    return out


def best_heuristic(baselines: dict[str, list[float]]) -> str:
    """Name of the heuristic with the highest mean return in one split's baselines."""
    heuristics = [k for k in baselines if k.startswith("heuristic")]
    return max(heuristics, key=lambda k: np.mean(baselines[k]))


def evaluate_baselines(tasks: list[TaskSpec], episodes: int, seed: int) -> dict[str, list[float]]:
    """Mean return per task of each baseline policy, the exact oracle's expected return (the 1.0 of
    normalised scores; "oracle" is the greedy two-step planner) and the theoretical maximum."""
    from hhrc_suite.tasks.oracle_values import exact_oracle_values

    out: dict[str, list[float]] = {name: [] for name in baseline_policies()}
    for i, spec in enumerate(tasks):
        for name, policy in baseline_policies().items():
            out[name].append(mean_return(spec, policy, episodes, seed=seed + i))
    out["exact_oracle"] = exact_oracle_values(tasks)
    out["theoretical_max"] = [theoretical_max(t) for t in tasks]
    return out


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = tuple(v) if isinstance(v, list) else v
    return out


def machine_description() -> str:
    import torch

    return f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}"
