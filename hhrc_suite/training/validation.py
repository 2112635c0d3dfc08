"""Checks of config values: each raises ConfigError naming the field, its constraint and the value."""

from __future__ import annotations

import math


class ConfigError(ValueError):
    """A config field with a wrong type, out of range, or inconsistent with another field."""


def _fail(name: str, what: str, value) -> None:
    raise ConfigError(f"{name}: must be {what}, got {value!r}")


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        _fail(name, "an integer", value)
    if lo is not None and value < lo:
        _fail(name, f"an integer >= {lo}", value)
    if hi is not None and value > hi:
        _fail(name, f"an integer <= {hi}", value)


def number(name: str, value, lo: float, hi: float | None, lo_open: bool = False, hi_open: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(name, "a finite number", value)
    if hi is None:
        what = f"{'>' if lo_open else '>='} {lo}"
    else:
        what = f"in {'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    if (value < lo or (lo_open and value == lo)):
        _fail(name, what, value)
    if hi is not None and (value > hi or (hi_open and value == hi)):
        _fail(name, what, value)


def boolean(name: str, value) -> None:
    if not isinstance(value, bool):
        _fail(name, "true or false", value)


def choice(name: str, value, options) -> None:
    if value not in options:
        _fail(name, "one of " + ", ".join(repr(o) for o in options), value)


def widths(name: str, value, max_len: int | None = None) -> tuple[int, ...]:
    """A non-empty list of layer widths, each an integer >= 1; returned as a tuple."""
    if not isinstance(value, (list, tuple)) or len(value) == 0:
        _fail(name, "a non-empty list of layer widths", value)
    if any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in value):
        _fail(name, "a list of integer widths >= 1", value)
    if max_len is not None and len(value) > max_len:
        _fail(name, f"at most {max_len} widths for this architecture", value)
    return tuple(value)


def device(name: str, value, require_available: bool = True) -> None:
    """'cpu', 'cuda' or 'cuda:N' (and, with ``require_available``, one torch can use now)."""
    if not isinstance(value, str):
        _fail(name, "a torch device name such as 'cpu' or 'cuda'", value)
    kind, _, index = value.partition(":")
    if kind not in ("cpu", "cuda") or (index and not index.isdigit()) or (kind == "cpu" and index):
        _fail(name, "'cpu', 'cuda' or 'cuda:N'", value)
    if require_available and kind == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ConfigError(f"{name}: {value!r} requested but torch sees no CUDA device")
        if index and int(index) >= torch.cuda.device_count():
            raise ConfigError(f"{name}: {value!r} requested but torch sees {torch.cuda.device_count()} CUDA devices")
