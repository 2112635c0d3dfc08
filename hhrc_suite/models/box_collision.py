"""A guard around MuJoCo's analytic box-box collider that drops its phantom contacts (mujoco#3476).

For two boxes resting face to face, MuJoCo 3.9's ``mjc_BoxBox`` can return a contact about a box width deep
(docs/physics.md, sixteenth session: 42.89 mm between two stacked blocks, ``benchmarks/sleep_contact_probe.py``);
the solver then pushes the upper block off. No point of two boxes can be deeper along a contact's normal than
the overlap of the boxes' projections on that normal, so the guard drops exactly the contacts deeper than that
overlap (plus 0.1 mm; within-margin contacts closer than the boxes' separation along the normal are dropped
by the same rule, being no more possible) and passes every other contact unchanged: a pair that never meets the phantom collides
bit for bit as without the guard. With the guard, MuJoCo's sleeping islands are safe for the blocks and the
physics body turns them on by default (``environments.physics_sleep``).

The guard is a small C function built with the system's C compiler on first use (``native_build``) against the
installed MuJoCo's headers, and written into MuJoCo's public collision table ``mjCOLLISIONFUNC[box][box]``. That
table is a global of libmujoco, so once installed the guard serves every model of the process (it only removes
contacts no pair of boxes can have). ``HHRC_BOXBOX_GUARD=0`` never installs it; without a compiler, or with a
MuJoCo whose collision table differs, :func:`install` returns False and :func:`status` says why.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
from pathlib import Path

SOURCE = r"""
#include <math.h>
#include <stdio.h>
#include <mujoco/mujoco.h>

static mjfCollision box_box = 0;   /* the collider the guard wraps (the table's entry when installed) */
static long long dropped = 0;      /* statistics of this process: contacts dropped, those of them that */
static long long dropped_deep = 0; /* penetrate (dist < 0: the phantom), and the deepest of them */
static double deepest_dropped = 0;
static char deepest_pair[256] = "";  /* "geom1|geom2" of the deepest dropped contact (names, else ids) */

void guard_wrap(mjfCollision f) { box_box = f; }
long long guard_dropped(void) { return dropped; }
long long guard_dropped_penetrating(void) { return dropped_deep; }
double guard_deepest_dropped(void) { return deepest_dropped; }
const char* guard_deepest_pair(void) { return deepest_pair; }
void guard_reset_counts(void) { dropped = dropped_deep = 0; deepest_dropped = 0; deepest_pair[0] = 0; }

static const char* geom_name(const mjModel* m, int g, char* buf) {
  if (m->name_geomadr[g] >= 0 && m->names[m->name_geomadr[g]]) return m->names + m->name_geomadr[g];
  snprintf(buf, 16, "geom %d", g);
  return buf;
}

/* max over the points of box g of p . n (geom_xmat is row major: column k is the box's axis k) */
static double support(const mjModel* m, const mjData* d, int g, const double n[3]) {
  const double* p = d->geom_xpos + 3 * g;
  const double* R = d->geom_xmat + 9 * g;
  const double* s = m->geom_size + 3 * g;
  double r = p[0] * n[0] + p[1] * n[1] + p[2] * n[2];
  for (int k = 0; k < 3; k++) r += s[k] * fabs(R[k] * n[0] + R[3 + k] * n[1] + R[6 + k] * n[2]);
  return r;
}

/* box_box's contacts less those deeper than the boxes' overlap along their normal (from geom 1 to geom 2) */
int guard_box_box(const mjModel* m, mjData* d, mjPreContact* con, int g1, int g2, mjtNum margin) {
  int n = box_box(m, d, con, g1, g2, margin), kept = 0;
  for (int i = 0; i < n; i++) {
    const double* nr = con[i].normal;
    double back[3] = {-nr[0], -nr[1], -nr[2]};
    double overlap = support(m, d, g1, nr) + support(m, d, g2, back);
    double depth = -con[i].dist;
    if (depth > overlap + 1e-4) {
      dropped++;
      if (depth > 0) dropped_deep++;
      if (depth > deepest_dropped) {
        char b1[16], b2[16];
        deepest_dropped = depth;
        snprintf(deepest_pair, sizeof deepest_pair, "%s|%s", geom_name(m, g1, b1), geom_name(m, g2, b2));
      }
      continue;
    }
    if (kept != i) con[kept] = con[i];
    kept++;
  }
  return kept;
}
"""

ENABLED = os.environ.get("HHRC_BOXBOX_GUARD", "1") != "0"
_guard: ctypes.CDLL | None = None
_tried = False
_why_not: str | None = None
_box_box_address: int | None = None  # the collider the guard replaced, written back by uninstall()


def _collision_table():
    """MuJoCo's ``mjCOLLISIONFUNC`` (a flat array of function pointers), its row length, and the box type."""
    import mujoco

    lib = ctypes.CDLL(str(Path(mujoco.__file__).parent / f"libmujoco.so.{mujoco.__version__}"))
    n = int(mujoco.mjtGeom.mjNGEOMTYPES)
    return (ctypes.c_void_p * (n * n)).in_dll(lib, "mjCOLLISIONFUNC"), n, int(mujoco.mjtGeom.mjGEOM_BOX)


def _build() -> ctypes.CDLL:
    import mujoco

    from hhrc_suite.native_build import compile_shared_library

    include = Path(mujoco.__file__).parent / "include"
    guard = compile_shared_library(SOURCE, "box_box_guard", ["-O2", "-shared", "-fPIC", f"-I{include}"])
    guard.guard_wrap.argtypes = [ctypes.c_void_p]
    guard.guard_wrap.restype = guard.guard_reset_counts.restype = None
    guard.guard_dropped.restype = guard.guard_dropped_penetrating.restype = ctypes.c_longlong
    guard.guard_deepest_dropped.restype = ctypes.c_double
    guard.guard_deepest_pair.restype = ctypes.c_char_p
    return guard


def install() -> bool:
    """The guard in MuJoCo's box-box entry (built on the first call; later calls only report). False, with
    :func:`status` saying why, where it is switched off or cannot be built or installed."""
    global _guard, _tried, _why_not, _box_box_address
    if _tried:
        return _guard is not None
    _tried = True
    if not ENABLED:
        _why_not = "HHRC_BOXBOX_GUARD=0"
        return False
    try:
        guard = _build()
        table, n, box = _collision_table()
    except (OSError, ValueError, subprocess.SubprocessError) as exc:
        _why_not = f"not built: {getattr(exc, 'stderr', '') or exc}".strip()
        return False
    entry = ctypes.cast(guard.guard_box_box, ctypes.c_void_p).value
    current = table[box * n + box]
    if current is None or current == entry:
        _why_not = "MuJoCo's box-box entry is empty or already this guard"
        return False
    guard.guard_wrap(current)
    table[box * n + box] = entry
    _guard, _box_box_address = guard, current
    return True


def uninstall() -> None:
    """MuJoCo's own box-box collider written back (tests compare the two); a later :func:`install` re-installs."""
    global _guard, _tried, _box_box_address
    if _guard is not None:
        table, n, box = _collision_table()
        table[box * n + box] = _box_box_address
    _guard, _tried, _box_box_address = None, False, None


def installed() -> bool:
    """Whether the guard serves MuJoCo's box-box pairs in this process now."""
    return _guard is not None


def status() -> str:
    """``"installed"``, ``"not tried"``, or why it is not installed."""
    if _guard is not None:
        return "installed"
    return _why_not if _tried else "not tried"


def dropped_contacts() -> tuple[int, int, float]:
    """Since the guard was built or its counts last reset, in this process: the contacts it dropped, those of them
    that penetrate (the phantom; the others are within-margin contacts closer than the boxes' separation along the
    normal, which no pair of boxes can have either), and the deepest (m, 0 where none penetrates)."""
    if _guard is None:
        return 0, 0, 0.0
    return int(_guard.guard_dropped()), int(_guard.guard_dropped_penetrating()), float(_guard.guard_deepest_dropped())


def deepest_dropped_pair() -> str:
    """``"geom1|geom2"`` (names where the model has them) of the deepest contact dropped, or ``""``."""
    return _guard.guard_deepest_pair().decode() if _guard is not None else ""


def reset_counts() -> None:
    if _guard is not None:
        _guard.guard_reset_counts()
