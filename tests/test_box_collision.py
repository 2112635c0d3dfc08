"""models.box_collision: the guard around MuJoCo's box-box collider drops the phantom contact (mujoco#3476) of a
block landing on a sleeping block, and changes nothing where there is no phantom."""

import contextlib
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments import physics_sleep
from hhrc_suite.environments.flags import physics_flags
from hhrc_suite.environments.symbolic import as_spec
from hhrc_suite.models import box_collision
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

needs_cc = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None, reason="no C compiler")


def _stack_and_hold(sleep: bool, monkeypatch, block_falls_onto_block, offset: float = 0.0):
    """Block 1 let fall from 6 cm onto block 0 resting on the table (``offset`` off its centre), sleeping as
    ``sleep`` says; the deepest contact (m) over 10 held control steps and the blocks' final poses."""
    monkeypatch.setattr(physics_sleep, "SLEEP", sleep)
    env = robosuite.make("HHRCBuild", robots="Panda", task=as_spec("two-towers"), seed=0)
    try:
        deepest = block_falls_onto_block(env, offset, 0.06)
        return deepest, env.blocks_pos().copy()
    finally:
        env.close()


@contextlib.contextmanager
def mujoco_box_box(monkeypatch):
    """MuJoCo's own box-box collider inside, the guard back after."""
    monkeypatch.setattr(box_collision, "ENABLED", False)
    box_collision.uninstall()
    try:
        yield
    finally:
        monkeypatch.setattr(box_collision, "ENABLED", True)
        box_collision.uninstall()
        assert box_collision.install()


@pytest.fixture
def guard_off(monkeypatch):
    """MuJoCo's own box-box collider for the test, the guard back after it."""
    with mujoco_box_box(monkeypatch):
        yield


@needs_cc
def test_the_guard_is_installed_by_default_and_recorded():
    flags = physics_flags()
    assert box_collision.installed() and box_collision.status() == "installed"
    assert flags["BOXBOX_GUARD"] is True and flags["SLEEP"] is (physics_sleep.SLEEP is not False)


@needs_cc
def test_the_guard_drops_the_phantom_of_a_block_landing_on_a_sleeping_one(monkeypatch, block_falls_onto_block):
    box_collision.install()
    box_collision.reset_counts()
    deepest, _ = _stack_and_hold(True, monkeypatch, block_falls_onto_block)
    dropped, penetrating, deepest_dropped = box_collision.dropped_contacts()
    assert deepest <= 0.003, deepest
    assert dropped >= penetrating > 0 and deepest_dropped > 0.02  # the phantom was there, about a block deep
    assert box_collision.deepest_dropped_pair() == "block0_box|block1_box"


@needs_cc
def test_without_the_guard_the_phantom_is_there(monkeypatch, block_falls_onto_block, guard_off):
    """The same stack with MuJoCo's own collider: the contact the guard drops (so the test above can fail)."""
    assert not box_collision.installed() and physics_flags()["BOXBOX_GUARD"] is False
    deepest, _ = _stack_and_hold(True, monkeypatch, block_falls_onto_block)
    assert deepest > 0.02, deepest


@needs_cc
def test_with_sleeping_off_the_guard_changes_nothing(monkeypatch, block_falls_onto_block):
    """No phantom with sleeping off: the same poses bit for bit with the guard as with MuJoCo's own collider."""
    box_collision.install()
    box_collision.reset_counts()
    guarded = _stack_and_hold(False, monkeypatch, block_falls_onto_block, offset=0.6 * BLOCK_HALF_SIZE)
    assert box_collision.dropped_contacts() == (0, 0, 0.0)
    with mujoco_box_box(monkeypatch):
        plain = _stack_and_hold(False, monkeypatch, block_falls_onto_block, offset=0.6 * BLOCK_HALF_SIZE)
    assert guarded[0] == plain[0] and np.array_equal(guarded[1], plain[1])


@needs_cc
def test_default_sleep_follows_the_guard(monkeypatch, guard_off):
    """HHRC_SLEEP unset: sleeping only where the guard is installed; HHRC_SLEEP=1 sleeps without it too."""
    monkeypatch.setattr(physics_sleep, "SLEEP", None)
    assert physics_sleep.sleep_on() is False
    monkeypatch.setattr(physics_sleep, "SLEEP", True)
    assert physics_sleep.sleep_on() is True


NO_COMPILER = """
import warnings, robosuite, hhrc_suite
from hhrc_suite.environments.flags import physics_flags
from hhrc_suite.models import box_collision
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = robosuite.make("HHRCBuild", robots="Panda", task="two-towers", seed=0)
    env.reset()
flags = physics_flags()
print(flags["SLEEP"], flags["BOXBOX_GUARD"], box_collision.status().startswith("not built"),
      any("sleeping islands stay off" in str(w.message) for w in caught))
"""


def test_without_a_compiler_sleep_stays_off_with_a_warning(tmp_path):
    """No compiler (CC names none, an empty kernel cache): no guard, no sleep, the env runs, a warning says why."""
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc"), "HHRC_KERNEL_CACHE": str(tmp_path / "cache")}
    env.pop("HHRC_SLEEP", None)
    env.pop("HHRC_BOXBOX_GUARD", None)
    out = subprocess.run([sys.executable, "-c", NO_COMPILER], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1].split() == ["False", "False", "True", "True"], out.stdout
