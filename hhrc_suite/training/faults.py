"""Fault injection for the crash tests: ``HHRC_FAULT=point:n:signal`` sends ``signal`` to this
process the n-th time ``point`` is reached (e.g. ``before_rename:3:KILL``; ``:INT2`` sends two SIGINTs).

Points: ``baselines``, ``pearl_iteration``, ``sac_iteration`` (after the iteration and its checkpoint),
``before_rename`` (a file's temp copy is written and synced, not yet renamed; ``before_rename/NAME``
for one file name only), ``before_state/CKPT`` (a resume checkpoint is on disk, state.json does not
name it yet), ``meta_test``. Unset: no effect.
"""

from __future__ import annotations

import os
import signal
import threading

_counts: dict[str, int] = {}
_lock = threading.Lock()


def fault_point(name: str, detail: str = "") -> None:
    """Signal this process here if HHRC_FAULT asks for it (tests only)."""
    spec = os.environ.get("HHRC_FAULT")
    if not spec:
        return
    point, n, sig = spec.split(":")
    if point not in (name, f"{name}/{detail}"):
        return
    with _lock:
        _counts[point] = _counts.get(point, 0) + 1
        hit = _counts[point] == int(n)
    if not hit:
        return
    repeat = 2 if sig.endswith("2") else 1
    for _ in range(repeat):
        os.kill(os.getpid(), getattr(signal, "SIG" + sig.rstrip("2")))
