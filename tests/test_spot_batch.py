"""spot_batch.free_spot gives layout.free_spot's spot bit for bit and leaves the generator as it does; its batched
finger rooms equal grasp_room.best_grasp_room's; rect_gaps' rows do not depend on the other rows."""

import numpy as np
import pytest

from hhrc_suite.environments import layout, spot_batch
from hhrc_suite.environments.grasp_room import best_grasp_room, block_square, block_square_at, rect_corners, rect_gaps
from hhrc_suite.models.arenas import H1_YAW, ROBOT_BLOCK_AREA_CENTER


def _scene(rng, n):
    c = np.array(ROBOT_BLOCK_AREA_CENTER, float)
    pts = [c + rng.uniform(-1.0, 1.0, 2) * np.array([0.14, 0.30]) for _ in range(n)]
    squares = [block_square(np.r_[p, 0.8], _yaw_mat(rng.uniform(0, 2 * np.pi))) for p in pts]
    return pts, squares


def _yaw_mat(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _spot(batched, monkeypatch, seed, *args, **kw):
    monkeypatch.setattr(layout, "SPOT_BATCH", batched)
    rng = np.random.default_rng(seed)
    xy = layout.free_spot(rng, *args, **kw)
    return np.asarray(xy).tobytes(), rng.uniform(size=4).tobytes()  # (the generator's next numbers: its state)


@pytest.mark.parametrize("n", [0, 2, 6, 12, 18, 24])
def test_free_spot_same_spot_and_generator(monkeypatch, n):
    rng = np.random.default_rng(100 + n)
    for trial in range(6):
        pts, squares = _scene(rng, n)
        home = (np.array([-0.25, 0.0]), 0.12)
        avoid = [home, (pts[0] + 0.02, 0.08)] if n and trial % 2 else home
        kw = dict(avoid=avoid, half=np.array([0.13, 0.28]), prefer=[(np.array([0.05, 0.2]), 0.1)],
                  room=(H1_YAW, squares), wide=layout.WIDE_HALF, tips=layout.TIPS_CLEAR)
        if trial == 5:
            kw = {}  # the plain search (no room, no avoid): an early stop
        seed = 1000 * n + trial
        assert _spot(True, monkeypatch, seed, pts, **kw) == _spot(False, monkeypatch, seed, pts, **kw), (n, trial)


def test_free_spot_early_stop_rewinds_the_generator(monkeypatch):
    monkeypatch.setattr(spot_batch, "CHUNK", 7)  # stops inside a chunk, and after several chunks
    for seed in range(20):
        pts, squares = _scene(np.random.default_rng(seed), 8)
        for kw in ({}, {"room": (H1_YAW, squares)}):
            assert _spot(True, monkeypatch, seed, pts, **kw) == _spot(False, monkeypatch, seed, pts, **kw), seed


def test_grasp_rooms_are_best_grasp_rooms():
    rng = np.random.default_rng(5)
    for n in (0, 1, 5, 15):
        _, squares = _scene(rng, n)
        centers = np.array(ROBOT_BLOCK_AREA_CENTER) + rng.uniform(-1, 1, (80, 2)) * np.array([0.15, 0.3])
        for yaw in (H1_YAW, rng.uniform(0, 3)):
            got = spot_batch.grasp_rooms(centers, yaw, squares)
            want = np.array([best_grasp_room(c, yaw, squares) for c in centers])
            assert got.tobytes() == want.tobytes(), n


def test_rect_gaps_rows_do_not_depend_on_the_batch():
    rng = np.random.default_rng(0)
    for _ in range(100):
        m = 4 * int(rng.integers(1, 12))
        pa = np.array([rect_corners(rng.uniform(-.3, .3, 2), rng.normal(size=2), rng.uniform(.005, .02), .011)
                       for _ in range(m)])
        pb = np.array([block_square_at(rng.uniform(-.3, .3, 2), rng.uniform(0, 6)) for _ in range(m)])
        k = int(rng.integers(0, 400))
        fill_a = np.repeat(pa[:1], k, axis=0) + rng.normal(scale=0.05, size=(k, 1, 2))
        fill_b = np.repeat(pb[:1], k, axis=0)
        batch = rect_gaps(np.concatenate([fill_a, pa]), np.concatenate([fill_b, pb]))[k:]
        assert batch.tobytes() == rect_gaps(pa, pb).tobytes()


def test_chunked_draws_are_the_single_draws():
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    chunk = a.uniform(-1.0, 1.0, (37, 2))
    single = np.array([b.uniform(-1.0, 1.0, 2) for _ in range(37)])
    assert chunk.tobytes() == single.tobytes() and a.uniform() == b.uniform()
