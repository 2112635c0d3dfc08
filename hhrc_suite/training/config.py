"""Every hyperparameter of discrete SAC and PEARL, in one dataclass (CleanRL style).

Defaults follow PEARL (Rakelly et al. 2019, katerakelly/oyster) and discrete SAC
(Christodoulou 2019), scaled down for a 2-core CPU where the paper's values are
expensive (network width, gradient steps per iteration). The runs behind the
choices are in docs/log.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from hhrc_suite.training.validation import ConfigError, boolean, choice, device, integer, number, widths


@dataclass
class PearlConfig:
    # --- run ---
    seed: int = 0  # seeds numpy (task/batch sampling), torch (z, actions) and the environments
    device: str = "cpu"  # torch device for all networks ("cuda" where torch sees a GPU)
    # torch.set_num_threads at trainer start (0 leaves torch's default); 1 is fastest on a shared 2-core box
    torch_num_threads: int = 1

    # --- networks ---
    # "structured" (the project's PEARL) or "paper" (flat latent, plain MLPs); ExperimentConfig's
    # --set pearl.variant=... applies the preset (experiment.VARIANTS), validate() checks it holds.
    variant: str = "structured"
    # "color_equivariant": weights shared over colors (networks.ColorEquivariantNet); "mlp": a plain MLP
    architecture: str = "color_equivariant"
    film: bool = True  # color_equivariant only: FiLM gains from the global features and z on the per-color ones
    # actor and each critic: MLP widths (PEARL: 300x3); color_equivariant takes 1 width (both layers) or 2
    hidden_sizes: tuple[int, ...] = (128, 128)
    encoder_hidden_sizes: tuple[int, ...] = (128, 128)  # context encoder MLP widths (PEARL: 200x3)
    latent_dim: int = 5  # task latent z (PEARL: 5); 0 = no encoder, z=None: the non-adaptive SAC baseline
    # Per sub-goal slot, this many more dimensions of z, read by one network shared over slots
    # (encoder.SlotFactors, networks.SlotAttention); 0: PEARL's flat latent only. Ignored when latent_dim = 0.
    slot_latent_dim: int = 0
    use_next_obs_in_context: bool = True  # context transition is (s, one-hot a, r, s') rather than (s, a, r)
    # False (needs slot_latent_dim > 0): the flat part of z is not inferred, its posterior is always the prior
    # (encoder.ContextEncoder infer_flat): only the slot part carries the task across episodes.
    infer_flat_latent: bool = True
    # Diagnostic, off by default: z is the task's true hidden parameters (encoder.privileged_z: per slot its
    # rank in h2's order and alt order, flat part h2's loyalty/pickiness and h1's profile), no encoder at all.
    # Tells whether the RL can use a perfect latent (the bottleneck is then the inference) or not.
    privileged_latent: bool = False

    # --- discrete SAC ---
    gamma: float = 0.99  # discount
    tau: float = 0.005  # Polyak rate of the target critics, updated every gradient step
    actor_lr: float = 3e-4  # Adam learning rate of the policy
    critic_lr: float = 3e-4  # Adam learning rate of the twin Q networks
    alpha_lr: float = 3e-4  # Adam learning rate of log(alpha)
    encoder_lr: float = 3e-4  # Adam learning rate of the context encoder (PEARL's context_lr)
    initial_alpha: float = 0.2  # starting temperature
    # Per-state target entropy = ratio * log(n_legal(s)): reachable however few actions the mask leaves
    # (Christodoulou's 0.98 drives alpha up without bound on 2-4 legal actions).
    target_entropy_ratio: float = 0.3
    reward_scale: float = 1.0  # rewards are multiplied by this in the critic target (PEARL: 5, tuned for fixed alpha)
    # The observation holds the time fraction, so truncation is visible: treat it as terminal (no bootstrap).
    terminal_on_truncation: bool = True
    # Critic targets over n steps of the replayed episode (sum of n discounted rewards, then gamma^n times the
    # soft value of the state n steps on; fewer where the episode ends first). 1: the one-step target.
    n_step: int = 1
    # Start the critics' outputs at the mean discounted return-to-go of the first collection (their output biases
    # set once, before the first update) instead of about 0. Every reward here is negative: with critics at 0 the
    # action seen least in the replay keeps the highest value (WAIT, docs/training.md tenth session).
    q_init_return: bool = False

    # --- PEARL ---
    # Weight of the auxiliary slot decoder's loss (encoder.SlotDecoder: predicts from the slot latent which slot
    # a handed-over block went into), added to the critic loss; 0 (default): off, PEARL's critic-only encoder.
    decoder_lambda: float = 0.0
    kl_lambda: float = 0.1  # weight of the per-task KL(q(z|c) || N(0,I)), meta-batch mean (oyster sums over tasks)
    meta_batch_size: int = 8  # tasks per gradient step (PEARL: 16; 8 x 128 is ~3x cheaper on CPU)
    batch_size: int = 128  # RL transitions per task per gradient step (PEARL: 256)
    context_batch_size: int = 64  # context transitions per task per gradient step (PEARL: 64)
    # Each task's context in a gradient step keeps only a uniform 1..n of its n sampled transitions, so the
    # encoder also learns from a few (as online inference asks of it early in an episode). False: all n.
    context_subsample: bool = False
    num_grad_steps_per_iteration: int = 250  # gradient steps per train_iteration (PEARL: 2000)
    num_tasks_per_collect: int = 5  # training tasks collected from per iteration (PEARL: 5)
    num_initial_episodes: int = 4  # episodes with z ~ prior for every training task before the first update
    num_episodes_prior: int = 2  # per collection: episodes with z ~ prior (replay + context buffer)
    num_episodes_posterior: int = 0  # per collection: episodes with z ~ q(z|c) (replay + context buffer)
    num_extra_rl_episodes_posterior: int = 2  # per collection: episodes with z ~ q(z|c) (replay only)
    replay_capacity_per_task: int = 10_000  # transitions kept per training task (ring buffer)

    # --- meta-test ---
    # Actions drawn from softmax(logits / T) over the legal actions: 1 the trained policy, 0 the argmax.
    # A small T > 0 breaks the loops an argmax can fall into where a step leaves the state unchanged.
    eval_temperature: float = 0.1
    eval_posterior_mean: bool = False  # after the first context episode, act on the posterior mean of z
    eval_prior_mean: bool = False  # first episode on z = 0 rather than a prior sample (off: PEARL's protocol)
    # Re-infer z after every step from the context episodes plus the episode so far (online inference, as
    # variBAD's); off: PEARL's one z per episode. A sample, or the mean with eval_posterior_mean.
    eval_online_context: bool = False

    @property
    def z_dim(self) -> int:
        """Size of the task latent z: the flat part, then MAX_SUBGOALS slot parts (0 without an encoder)."""
        if self.latent_dim == 0:
            return 0
        from hhrc_suite.tasks.spec import MAX_SUBGOALS

        return self.latent_dim + MAX_SUBGOALS * self.slot_latent_dim

    def to_dict(self) -> dict:
        """Plain dict (tuples kept) for checkpoints and logs."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PearlConfig":
        if not isinstance(d, dict):
            raise ConfigError(f"pearl: expected an object of PearlConfig fields, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        d = dict(d)
        if "deterministic_eval" in d and "eval_temperature" not in d:  # configs written before eval_temperature
            d["eval_temperature"] = 0.0 if d.pop("deterministic_eval") else 1.0
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"unknown PearlConfig fields: {unknown}")
        return cls(**with_legacy_fields(d))

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Type, range and relation of every field; raises ConfigError naming the field (``pearl.<name>``)."""
        p = "pearl."
        integer(p + "seed", self.seed, 0, 2**31 - 1)
        device(p + "device", self.device, require_available=False)
        integer(p + "torch_num_threads", self.torch_num_threads, 0)
        choice(p + "architecture", self.architecture, ("color_equivariant", "mlp"))
        choice(p + "variant", self.variant, ("structured", "paper"))
        if self.variant == "paper" and (self.architecture != "mlp" or self.slot_latent_dim != 0):
            raise ConfigError("pearl.variant=paper is PEARL as published: it needs pearl.architecture=mlp and "
                              f"pearl.slot_latent_dim=0 (got {self.architecture!r}, {self.slot_latent_dim})")
        self.hidden_sizes = widths(p + "hidden_sizes", self.hidden_sizes,
                                   max_len=2 if self.architecture == "color_equivariant" else None)
        self.encoder_hidden_sizes = widths(p + "encoder_hidden_sizes", self.encoder_hidden_sizes)
        for name in ("film", "use_next_obs_in_context", "q_init_return", "terminal_on_truncation", "eval_posterior_mean",
                     "eval_prior_mean", "eval_online_context", "context_subsample", "privileged_latent",
                     "infer_flat_latent"):
            boolean(p + name, getattr(self, name))
        integer(p + "latent_dim", self.latent_dim, 0)
        integer(p + "slot_latent_dim", self.slot_latent_dim, 0)
        if self.slot_latent_dim > 0 and self.latent_dim > 0 and not self.use_next_obs_in_context:
            raise ConfigError("pearl.slot_latent_dim > 0 reads each slot's change from s to s': "
                              "it needs pearl.use_next_obs_in_context=true")
        if not self.infer_flat_latent and self.latent_dim > 0 and self.slot_latent_dim == 0:
            raise ConfigError("pearl.infer_flat_latent=false leaves the encoder nothing to infer: "
                              "it needs pearl.slot_latent_dim > 0")
        number(p + "gamma", self.gamma, 0.0, 1.0)
        integer(p + "n_step", self.n_step, 1)
        if self.n_step > 1 and not self.terminal_on_truncation:
            raise ConfigError("pearl.n_step > 1 discounts every bootstrapped target by gamma^n_step: it needs "
                              "pearl.terminal_on_truncation=true (an episode's end then never bootstraps)")
        if self.n_step > 1 and self.decoder_lambda > 0:
            raise ConfigError("pearl.decoder_lambda > 0 reads one-step transitions from the replay: it needs "
                              "pearl.n_step=1")
        number(p + "tau", self.tau, 0.0, 1.0, lo_open=True)
        for name in ("actor_lr", "critic_lr", "alpha_lr", "encoder_lr", "initial_alpha", "reward_scale"):
            number(p + name, getattr(self, name), 0.0, None, lo_open=True)
        number(p + "target_entropy_ratio", self.target_entropy_ratio, 0.0, 1.0, hi_open=True)
        number(p + "kl_lambda", self.kl_lambda, 0.0, None)
        number(p + "decoder_lambda", self.decoder_lambda, 0.0, None)
        if self.decoder_lambda > 0 and self.latent_dim > 0 and self.slot_latent_dim == 0:
            raise ConfigError("pearl.decoder_lambda > 0 decodes the slot latent: it needs pearl.slot_latent_dim > 0")
        for name in ("meta_batch_size", "batch_size", "context_batch_size", "num_tasks_per_collect",
                     "replay_capacity_per_task"):
            integer(p + name, getattr(self, name), 1)
        for name in ("num_grad_steps_per_iteration", "num_initial_episodes", "num_episodes_prior",
                     "num_episodes_posterior", "num_extra_rl_episodes_posterior"):
            integer(p + name, getattr(self, name), 0)
        if self.latent_dim > 0 and self.num_episodes_prior + self.num_episodes_posterior < 1:
            raise ConfigError("pearl.num_episodes_prior + pearl.num_episodes_posterior must be >= 1: "
                              "the encoder needs context episodes")
        number(p + "eval_temperature", self.eval_temperature, 0.0, None)


# Fields added after configs were written, with the value that reproduces what such a config ran.
LEGACY_VALUES = {"n_step": 1, "q_init_return": False, "eval_online_context": False, "context_subsample": False}


def with_legacy_fields(d: dict) -> dict:
    """``d`` with ``LEGACY_VALUES`` filled in where ``d`` holds every other PearlConfig field (a complete
    config written before those fields existed: a checkpoint's, a run's config.json) but not them; a partial
    dict keeps the defaults for what it leaves out."""
    names = {f.name for f in dataclasses.fields(PearlConfig)}
    missing = names - set(d)
    if not missing or not missing <= set(LEGACY_VALUES):
        return d
    return {**d, **{k: LEGACY_VALUES[k] for k in missing}}


# How a trained policy acts at meta-test (hhrc-eval may override these without retraining).
META_TEST_FIELDS = frozenset({"eval_temperature", "eval_posterior_mean", "eval_prior_mean", "eval_online_context"})


def check_meta_test_settings(settings: dict) -> None:
    """ConfigError naming any key of ``settings`` that is not one of ``META_TEST_FIELDS``."""
    if set(settings) - META_TEST_FIELDS:
        raise ConfigError(f"meta_test_settings: unknown {sorted(set(settings) - META_TEST_FIELDS)} "
                          f"(allowed: {sorted(META_TEST_FIELDS)})")


def with_meta_test_settings(cfg: PearlConfig, settings: dict) -> PearlConfig:
    """``cfg`` acting at meta-test with ``settings`` (checked; values validated by PearlConfig), trained as before."""
    check_meta_test_settings(settings)
    return dataclasses.replace(cfg, **settings) if settings else cfg


# Fields that may differ between a checkpoint and the config loading it: where and how fast it runs,
# and how it acts at meta-test (neither changes what was trained).
RUNTIME_FIELDS = frozenset({"device", "torch_num_threads"}) | META_TEST_FIELDS

__all__ = ["ConfigError", "LEGACY_VALUES", "PearlConfig", "META_TEST_FIELDS", "RUNTIME_FIELDS", "check_meta_test_settings",
           "with_legacy_fields", "with_meta_test_settings"]
