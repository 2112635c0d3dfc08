"""Fault injection for the crash tests: ``HHRC_FAULT=point:n:signal`` sends ``signal`` to this
process the n-th time ``point`` is reached (e.g. ``before_rename:3:KILL``; ``:INT2`` sends two SIGINTs).

Points: ``baselines``, ``pearl_iteration``, ``sac_iteration``, ``before_rename`` (a checkpoint's or
state file's temp file is written and synced, not yet renamed), ``meta_test``. Unset: no effect.
"""

from __future__ import annotations

import os
import signal
import threading

_counts: dict[str, int] = {}
_lock = threading.Lock()


def fault_point(name: str) -> None:
    """Signal this process here if HHRC_FAULT asks for it (tests only)."""
    spec = os.environ.get("HHRC_FAULT")
    if not spec:
        return
    point, n, sig = spec.split(":")
    if point != name:
        return
    with _lock:
        _counts[name] = _counts.get(name, 0) + 1
        hit = _counts[name] == int(n)
    if not hit:
        return
    repeat = 2 if sig.endswith("2") else 1
    for _ in range(repeat):
        os.kill(os.getpid(), getattr(signal, "SIG" + sig.rstrip("2")))
