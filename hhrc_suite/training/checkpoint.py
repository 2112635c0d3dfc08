"""PEARL/SAC checkpoints: write (atomically), read once, check against a trainer, restore.

A policy checkpoint holds config, spaces, networks, optimizers and counters. A resume checkpoint
(``resume=True``) adds what makes training continue bit for bit: replay and context buffers and
the states of the trainer's numpy and torch generators. Both load with ``weights_only=True``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import TYPE_CHECKING

import torch

from hhrc_suite.training.config import RUNTIME_FIELDS, PearlConfig
from hhrc_suite.training.files import atomic_write

if TYPE_CHECKING:
    from hhrc_suite.training.pearl import PearlTrainer

CHECKPOINT_FORMAT = "hhrc_suite.pearl.v1"
# Config fields that determine network shapes: these must match to load a checkpoint at all.
ARCHITECTURE_FIELDS = frozenset({"architecture", "film", "hidden_sizes", "encoder_hidden_sizes", "latent_dim",
                                 "slot_latent_dim", "use_next_obs_in_context"})


class CheckpointError(ValueError):
    """A checkpoint that cannot be read or does not fit the trainer loading it."""


def _modules(trainer: "PearlTrainer") -> dict[str, torch.nn.Module]:
    mods: dict[str, torch.nn.Module] = {"sac": trainer.sac}
    if trainer.encoder is not None:
        mods["encoder"] = trainer.encoder
    return mods


def _optimizers(trainer: "PearlTrainer") -> dict[str, torch.optim.Optimizer]:
    opts = dict(trainer.sac.optimizers())
    if trainer.encoder_opt is not None:
        opts["encoder"] = trainer.encoder_opt
    return opts


def trainer_state(trainer: "PearlTrainer", resume: bool = False) -> dict:
    state = {
        "format": CHECKPOINT_FORMAT,
        "config": trainer.cfg.to_dict(),
        "dims": {"obs_dim": trainer.obs_dim, "n_actions": trainer.n_actions},
        "networks": {k: m.state_dict() for k, m in _modules(trainer).items()},
        "optimizers": {k: o.state_dict() for k, o in _optimizers(trainer).items()},
        "iteration": trainer.iteration,
        "env_steps": trainer.env_steps,
    }
    if resume:
        state["resume"] = {
            "replay": trainer.replay.state_dict(),
            "context": trainer.context.state_dict(all_rows=True),
            "numpy_rng": json.dumps(trainer.rng.bit_generator.state),  # 128-bit ints: kept as JSON text
            "torch_generator": trainer.gen.get_state(),
        }
    return state


def save(trainer: "PearlTrainer", path: str | os.PathLike, resume: bool = False) -> None:
    state = trainer_state(trainer, resume)
    atomic_write(path, lambda f: torch.save(state, f))


def read(path: str | os.PathLike) -> dict:
    """Load a checkpoint file and check its outer structure."""
    name = os.fspath(path)
    if not os.path.exists(name):
        raise FileNotFoundError(f"checkpoint {name!r}: no such file")
    if os.path.getsize(name) == 0:
        raise CheckpointError(f"checkpoint {name!r} is empty (0 bytes): a write that was interrupted?")
    with open(name, "rb") as f:
        head = f.read(4)
    if head != b"PK\x03\x04":  # torch.save writes a zip archive
        raise CheckpointError(f"checkpoint {name!r} is corrupt or not a torch file: not a zip archive "
                              f"(starts with {head!r})")
    try:
        ckpt = torch.load(name, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises pickle/zip/Runtime errors on corrupt files
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise CheckpointError(f"checkpoint {name!r} is corrupt or not a torch file: {reason}") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        fmt = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointError(f"checkpoint {name!r} has format {fmt!r}, expected {CHECKPOINT_FORMAT!r}")
    for key in ("config", "dims", "networks", "optimizers", "iteration"):
        if key not in ckpt:
            raise CheckpointError(f"checkpoint {name!r} lacks {key!r}")
    return ckpt


def config_of(ckpt: dict, path: str | os.PathLike) -> PearlConfig:
    try:
        return PearlConfig.from_dict(ckpt["config"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"checkpoint {os.fspath(path)!r} has an invalid config: {e}") from e


def check_fits(trainer: "PearlTrainer", ckpt: dict, path: str | os.PathLike, strict: bool = True) -> None:
    """``strict``: every config field but the runtime ones must match; else only the architecture."""
    name = os.fspath(path)
    saved = config_of(ckpt, path)
    checked = [f.name for f in dataclasses.fields(PearlConfig) if f.name not in RUNTIME_FIELDS]
    if not strict:
        checked = [n for n in checked if n in ARCHITECTURE_FIELDS]
    diffs = [f"{n}: checkpoint {getattr(saved, n)!r} != trainer {getattr(trainer.cfg, n)!r}"
             for n in checked if getattr(saved, n) != getattr(trainer.cfg, n)]
    if diffs:
        raise CheckpointError(f"checkpoint {name!r} config mismatch: " + "; ".join(diffs))
    dims = {"obs_dim": trainer.obs_dim, "n_actions": trainer.n_actions}
    if ckpt["dims"] != dims:
        raise CheckpointError(f"checkpoint {name!r} is for spaces {ckpt['dims']}, trainer has {dims}")
    mods, opts = _modules(trainer), _optimizers(trainer)
    if set(ckpt["networks"]) != set(mods) or set(ckpt["optimizers"]) != set(opts):
        raise CheckpointError(f"checkpoint {name!r} holds networks {sorted(ckpt['networks'])} and "
                              f"optimizers {sorted(ckpt['optimizers'])}, expected {sorted(mods)} / {sorted(opts)}")


def restore(trainer: "PearlTrainer", ckpt: dict, path: str | os.PathLike, strict: bool = True) -> None:
    """Load a checkpoint already read (``read``) into ``trainer``, resume state included if present."""
    check_fits(trainer, ckpt, path, strict)
    try:
        for k, m in _modules(trainer).items():
            m.load_state_dict(ckpt["networks"][k])
        for k, o in _optimizers(trainer).items():
            o.load_state_dict(ckpt["optimizers"][k])
        if "resume" in ckpt:
            extra = ckpt["resume"]
            trainer.replay.load_state_dict(extra["replay"])
            trainer.context.load_state_dict(extra["context"])
            trainer.rng.bit_generator.state = json.loads(extra["numpy_rng"])
            trainer.gen.set_state(extra["torch_generator"])
            trainer.reset_envs()  # environments are rebuilt from the restored generator
    except (RuntimeError, KeyError, ValueError, TypeError) as e:
        raise CheckpointError(f"checkpoint {os.fspath(path)!r} does not fit the trainer: {e}") from e
    trainer.iteration = int(ckpt["iteration"])
    trainer.env_steps = int(ckpt.get("env_steps", 0))


def has_resume_state(ckpt: dict) -> bool:
    return "resume" in ckpt


__all__ = ["ARCHITECTURE_FIELDS", "CHECKPOINT_FORMAT", "CheckpointError", "check_fits", "config_of",
           "has_resume_state", "read", "restore", "save", "trainer_state"]
