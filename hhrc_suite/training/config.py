"""Every hyperparameter of discrete SAC and PEARL, in one dataclass (CleanRL style).

Defaults follow PEARL (Rakelly et al. 2019, katerakelly/oyster) and discrete SAC
(Christodoulou 2019), scaled down for a 2-core CPU where the paper's values are
expensive (network width, gradient steps per iteration).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass
class PearlConfig:
    # --- run ---
    seed: int = 0  # seeds numpy (task/batch sampling), torch (z, actions) and the environments
    device: str = "cpu"  # torch device for all networks ("cuda" where torch sees a GPU)
    # torch.set_num_threads at trainer start (0 leaves torch's default). 1: on the shared 2-core box a
    # PEARL-size gradient step took 70 ms on 1 thread and 197 ms on 2 (oversubscribed under load).
    torch_num_threads: int = 1

    # --- networks ---
    # "color_equivariant": actor and critics share weights over colors (networks.ColorEquivariantNet),
    # since colors are exchangeable across tasks; "mlp": a plain MLP over the whole observation.
    architecture: str = "color_equivariant"
    # color_equivariant only: FiLM gains from the global features and z on the per-color features
    # (one seed each: held-out 0.928 with, 0.922 without; gap to the oracle closed 0.35 vs 0.25)
    film: bool = True
    hidden_sizes: tuple[int, ...] = (128, 128)  # actor and each critic: ReLU MLP widths (PEARL: 300x3)
    encoder_hidden_sizes: tuple[int, ...] = (128, 128)  # context encoder MLP widths (PEARL: 200x3)
    latent_dim: int = 5  # task latent z (PEARL: 5); 0 = no encoder, z=None: the non-adaptive SAC baseline
    # Slot-structured latent (needs latent_dim > 0): slot_latent_dim more dimensions of z per sub-goal slot,
    # each slot's Gaussian factors read from that slot's part of a transition by one network shared over
    # slots (encoder.SlotFactors). h2's order is a permutation of the slots: the policy attends over the
    # open slots with their latents to predict which one h2 works on next (networks.SlotAttention).
    # 0: PEARL's flat latent only.
    slot_latent_dim: int = 0
    use_next_obs_in_context: bool = True  # context transition is (s, one-hot a, r, s') rather than (s, a, r)

    # --- discrete SAC ---
    gamma: float = 0.99  # discount
    tau: float = 0.005  # Polyak rate of the target critics, updated every gradient step
    actor_lr: float = 3e-4  # Adam learning rate of the policy
    critic_lr: float = 3e-4  # Adam learning rate of the twin Q networks
    alpha_lr: float = 3e-4  # Adam learning rate of log(alpha)
    encoder_lr: float = 3e-4  # Adam learning rate of the context encoder (PEARL's context_lr)
    initial_alpha: float = 0.2  # starting temperature
    # Per-state target entropy = ratio * log(n_legal(s)). 0.98 (Christodoulou) asks for a nearly uniform
    # policy, which on 2-4 legal actions drives alpha up without bound; CleanRL's 0.89 is still ~uniform
    # on 2 actions (p~0.3/0.7). Scaling log(n_legal) per state keeps the target reachable when the mask
    # shrinks the choice (1 legal action: target 0, the state carries no temperature signal). 0.6 (2
    # actions: p~0.14/0.86) was the default until the slot latent made the right color knowable: then
    # alpha climbed from 0.4 to 1.5 while the held-out return fell from -11.8 to -15.3 (seed 0); at 0.3
    # (p~0.05/0.95) alpha stayed below 0.5 and the run ended at -12.4, the oracle -11.7.
    target_entropy_ratio: float = 0.3
    reward_scale: float = 1.0  # rewards are multiplied by this in the critic target (PEARL: 5, tuned for fixed alpha)
    # The observation holds the time fraction, so the end of the horizon is visible to the agent:
    # treat truncation as terminal (no bootstrap) like termination.
    terminal_on_truncation: bool = True

    # --- PEARL ---
    kl_lambda: float = 0.1  # weight of the per-task KL(q(z|c) || N(0,I)), meta-batch mean (oyster sums over tasks)
    meta_batch_size: int = 8  # tasks per gradient step (PEARL: 16; 8 x 128 is ~3x cheaper on CPU)
    batch_size: int = 128  # RL transitions per task per gradient step (PEARL: 256)
    context_batch_size: int = 64  # context transitions per task per gradient step (PEARL: 64)
    num_grad_steps_per_iteration: int = 250  # gradient steps per train_iteration (PEARL: 2000)
    num_tasks_per_collect: int = 5  # training tasks collected from per iteration (PEARL: 5)
    num_initial_episodes: int = 4  # episodes with z ~ prior for every training task before the first update
    num_episodes_prior: int = 2  # per collection: episodes with z ~ prior (replay + context buffer)
    num_episodes_posterior: int = 0  # per collection: episodes with z ~ q(z|c) (replay + context buffer)
    num_extra_rl_episodes_posterior: int = 2  # per collection: episodes with z ~ q(z|c) (replay only)
    replay_capacity_per_task: int = 10_000  # transitions kept per training task (ring buffer)

    # --- meta-test ---
    # Actions at meta-test are drawn from softmax(logits / eval_temperature) over the legal actions:
    # 1 is the trained (stochastic) policy, 0 the argmax (oyster's choice). Held-out score of the three
    # default runs at T = 1 / 0.3 / 0.1 / 0: PEARL 0.976 / 0.986 / 0.987 / 0.985, the non-adaptive SAC
    # 0.892 / 0.895 / 0.902 / 0.902 (benchmarks/eval_temperature.py); at target entropy 0.6 (flat latent)
    # PEARL scored 0.82 / 0.90 / 0.91 / 0.92: a policy trained to keep more entropy needs a low T. A small T > 0 rather
    # than 0 breaks the loops an argmax can fall into where a step leaves the state unchanged (a failed
    # pick in hhrc/Build-v0).
    eval_temperature: float = 0.1
    # After the first context episode, act on the posterior mean of z rather than a sample of it.
    eval_posterior_mean: bool = False
    # In the first meta-test episode (empty context), act on the prior mean z = 0 rather than a prior
    # sample (PEARL's protocol, kept as the default so that the adaptation curve is PEARL's). With the
    # slot latent a prior sample is a random guess of h2's order: on the three default runs the first
    # episode returned -32.5 sampled and -20.6 at z = 0 (the non-adaptive SAC: -20.9), the return after
    # 3 context episodes -14.1 and -14.3 (benchmarks/eval_temperature.py --temperatures 0.1
    # [--prior-mean]).
    eval_prior_mean: bool = False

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
        names = {f.name for f in dataclasses.fields(cls)}
        d = dict(d)
        if "deterministic_eval" in d and "eval_temperature" not in d:  # configs written before eval_temperature
            d["eval_temperature"] = 0.0 if d.pop("deterministic_eval") else 1.0
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown PearlConfig fields: {unknown}")
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        return cls(**kw)

    def __post_init__(self) -> None:
        self.hidden_sizes = tuple(int(h) for h in self.hidden_sizes)
        self.encoder_hidden_sizes = tuple(int(h) for h in self.encoder_hidden_sizes)
        if self.architecture not in ("color_equivariant", "mlp"):
            raise ValueError(f"architecture must be 'color_equivariant' or 'mlp', got {self.architecture!r}")
        if not 0.0 <= self.target_entropy_ratio < 1.0:
            raise ValueError(f"target_entropy_ratio must be in [0, 1), got {self.target_entropy_ratio}")
        if self.latent_dim < 0:
            raise ValueError(f"latent_dim must be >= 0, got {self.latent_dim}")
        if self.slot_latent_dim < 0:
            raise ValueError(f"slot_latent_dim must be >= 0, got {self.slot_latent_dim}")
        if self.slot_latent_dim > 0 and not self.use_next_obs_in_context:
            raise ValueError("slot_latent_dim > 0 reads each slot's change from s to s': "
                             "it needs use_next_obs_in_context=True")
        for name in ("meta_batch_size", "batch_size", "context_batch_size", "num_tasks_per_collect",
                     "replay_capacity_per_task"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.eval_temperature >= 0:
            raise ValueError(f"eval_temperature must be >= 0 (0 = argmax), got {self.eval_temperature}")
        if self.initial_alpha <= 0:
            raise ValueError(f"initial_alpha must be > 0, got {self.initial_alpha}")


# How a trained policy acts at meta-test (hhrc-eval may override these without retraining).
META_TEST_FIELDS = frozenset({"eval_temperature", "eval_posterior_mean", "eval_prior_mean"})
# Fields that may differ between a checkpoint and the config loading it: where and how fast it runs,
# and how it acts at meta-test (neither changes what was trained).
RUNTIME_FIELDS = frozenset({"device", "torch_num_threads"}) | META_TEST_FIELDS

__all__ = ["PearlConfig", "META_TEST_FIELDS", "RUNTIME_FIELDS"]
