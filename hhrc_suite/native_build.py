"""Small C sources built once with the system's C compiler and loaded through ctypes: the training's loops
(`training.color_kernels`, `training.slot_kernels`) and the physics' box-box contact guard
(`models.box_collision`). Built libraries are cached under ~/.cache/hhrc_suite/kernels (or HHRC_KERNEL_CACHE),
keyed on the source, the flags, the compiler's version and the CPU, so a change of any of them rebuilds.
Standard library only: importing it loads nothing heavy.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import tempfile
from pathlib import Path


def cpu_flags() -> str:
    """The CPU's feature flags (``/proc/cpuinfo``), or the processor's name where there is no such file."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return line
    except OSError:
        pass
    return platform.processor()


def compile_shared_library(source: str, stem: str, flags: list[str]) -> ctypes.CDLL:
    """``source`` built with ``$CC`` (default ``cc``) and ``flags`` (which must make a shared library) and loaded;
    raises OSError / subprocess.SubprocessError where it cannot be built (no compiler, a compile error)."""
    cc = os.environ.get("CC", "cc")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30, check=True).stdout
    key = hashlib.sha256("\0".join([source, *flags, version, platform.machine(), cpu_flags()]).encode()).hexdigest()
    cache = Path(os.environ.get("HHRC_KERNEL_CACHE", Path.home() / ".cache" / "hhrc_suite" / "kernels"))
    lib_path = cache / f"{stem}_{key[:16]}.so"
    if not lib_path.exists():
        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache) as tmp:  # built aside, then renamed: concurrent runs are safe
            src, out = Path(tmp) / "k.c", Path(tmp) / "k.so"
            src.write_text(source)
            subprocess.run([cc, *flags, str(src), "-o", str(out), "-lm"], capture_output=True, text=True,
                           timeout=120, check=True)
            os.replace(out, lib_path)
    return ctypes.CDLL(str(lib_path))
