"""The run folder's files, each written atomically (temp file, flush, fsync, rename, fsync of the folder)."""

from __future__ import annotations

import csv
import io
import json
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

from hhrc_suite.training.faults import fault_point

TMP_PREFIX = ".tmp-"  # temp files of interrupted writes; RunFolder.clean_temp removes them


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` through ``write(f)`` so that a crash leaves either the old file or the new one."""
    path = Path(path)
    # process and thread in the name: two writers of one path never share a temp file
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}-{os.getpid()}-{threading.get_ident()}")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    fault_point("before_rename", path.name)
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)  # the rename itself reaches the disk
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write(path, lambda f: f.write(text.encode()))


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def to_json(data: Any) -> str:
    return json.dumps(data, indent=1, default=_jsonable)


METRIC_FIELDS = ("phase", "iteration", "env_steps", "wall_s", "train_return", "heldout_return", "train_score",
                 "heldout_score", "collect_return", "critic_loss", "actor_loss", "alpha", "entropy", "q_mean", "kl",
                 "validation_return", "validation_score")


class RunFolderError(ValueError):
    """A run folder's file that cannot be read."""


class RunFolder:
    """Files of one run; knows nothing of training."""

    def __init__(self, path: str | os.PathLike, create: bool = True):
        self.path = Path(path)
        if create:
            self.path.mkdir(parents=True, exist_ok=True)

    def file(self, name: str) -> Path:
        return self.path / name

    def write_json(self, name: str, data: Any) -> None:
        atomic_write_text(self.file(name), to_json(data))

    def read_json(self, name: str) -> Any:
        path = self.file(name)
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise RunFolderError(f"{path}: not valid JSON ({e}); a file of this run was damaged") from e

    def write_metrics(self, rows: list[dict]) -> None:
        """metrics.csv from scratch: one row per evaluation, never a duplicate after a resume."""
        buf = io.StringIO()
        # one fixed schema: the SAC phase has no kl column of its own, PEARL rows must still line up
        writer = csv.DictWriter(buf, fieldnames=METRIC_FIELDS, restval="", extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.file("metrics.csv"), buf.getvalue())

    def clean_temp(self) -> None:
        """Remove temp files left by writes a crash interrupted."""
        for sub in (self.path, self.path / "checkpoints"):
            if sub.is_dir():
                for p in sub.glob(TMP_PREFIX + "*"):
                    p.unlink(missing_ok=True)
