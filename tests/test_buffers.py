"""Per-task ring buffers: ring semantics, clearing, sampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hhrc_suite.training.buffers import FIELDS, MultiTaskBuffer, random_prefix, with_episode_so_far

OBS_DIM, N_ACTIONS = 3, 4


def transitions(start: int, n: int) -> dict[str, np.ndarray]:
    """n transitions tagged by id = start..start+n-1 in every field."""
    ids = np.arange(start, start + n)
    mask = np.zeros((n, N_ACTIONS), bool)
    mask[np.arange(n), ids % N_ACTIONS] = True
    return {
        "obs": np.repeat(ids[:, None], OBS_DIM, 1).astype(np.float32),
        "action": ids.astype(np.int64),
        "reward": ids.astype(np.float32),
        "next_obs": np.repeat(ids[:, None] + 0.5, OBS_DIM, 1).astype(np.float32),
        "done": ids % 2 == 0,
        "mask": mask,
        "next_mask": ~mask,
    }


def stored_ids(buf: MultiTaskBuffer, task: int) -> list[int]:
    data, valid = buf.all([task])
    return sorted(data["action"][0][valid[0]].tolist())


def test_ring_overwrites_oldest_first():
    buf = MultiTaskBuffer(2, 5, OBS_DIM, N_ACTIONS)
    buf.add(0, **transitions(0, 3))
    assert buf.size.tolist() == [3, 0] and stored_ids(buf, 0) == [0, 1, 2]
    buf.add(0, **transitions(3, 4))  # 7 added into capacity 5: ids 0, 1 are gone
    assert buf.size[0] == 5 and stored_ids(buf, 0) == [2, 3, 4, 5, 6]
    assert buf.size[1] == 0 and len(buf) == 5  # other task untouched


def test_adding_more_than_capacity_keeps_the_last():
    buf = MultiTaskBuffer(1, 4, OBS_DIM, N_ACTIONS)
    buf.add(0, **transitions(10, 9))
    assert stored_ids(buf, 0) == [15, 16, 17, 18]


def test_fields_stay_aligned_after_wrap():
    buf = MultiTaskBuffer(1, 4, OBS_DIM, N_ACTIONS)
    buf.add(0, **transitions(0, 3))
    buf.add(0, **transitions(3, 3))
    data, valid = buf.all([0])
    ids = data["action"][0]
    assert np.all(data["reward"][0] == ids)
    assert np.all(data["obs"][0] == ids[:, None])
    assert np.all(data["next_obs"][0] == ids[:, None] + 0.5)
    assert np.all(data["done"][0] == (ids % 2 == 0))
    assert np.all(data["mask"][0].argmax(1) == ids % N_ACTIONS)
    assert np.all(data["next_mask"][0] == ~data["mask"][0])


def test_clear_empties_only_that_task():
    buf = MultiTaskBuffer(2, 6, OBS_DIM, N_ACTIONS)
    buf.add(0, **transitions(0, 4))
    buf.add(1, **transitions(100, 4))
    buf.clear(0)
    assert buf.size.tolist() == [0, 4]
    assert stored_ids(buf, 0) == [] and stored_ids(buf, 1) == [100, 101, 102, 103]
    buf.add(0, **transitions(50, 2))
    assert stored_ids(buf, 0) == [50, 51]
    buf.clear(1)
    with pytest.raises(ValueError, match="empty"):
        buf.sample([0, 1], 3, np.random.default_rng(0))


def test_sample_draws_only_stored_transitions_of_each_task():
    buf = MultiTaskBuffer(3, 10, OBS_DIM, N_ACTIONS)
    buf.add(0, **transitions(0, 3))
    buf.add(1, **transitions(100, 10))
    buf.add(2, **transitions(200, 1))
    batch = buf.sample(np.array([2, 0, 1, 0]), 50, np.random.default_rng(0))
    assert batch["obs"].shape == (4, 50, OBS_DIM) and batch["mask"].shape == (4, 50, N_ACTIONS)
    assert set(batch["action"][0].tolist()) == {200}
    assert set(batch["action"][1].tolist()) == {0, 1, 2}
    assert set(batch["action"][2].tolist()) <= set(range(100, 110))
    assert np.all(batch["reward"] == batch["action"])


def test_sample_without_replacement_is_distinct_and_padded():
    buf = MultiTaskBuffer(2, 8, OBS_DIM, N_ACTIONS)
    buf.add(0, **transitions(0, 8))
    buf.add(1, **transitions(100, 3))
    data, valid = buf.sample_without_replacement([0, 1], 5, np.random.default_rng(1))
    assert valid.tolist() == [[True] * 5, [True] * 3 + [False] * 2]
    assert len(set(data["action"][0].tolist())) == 5
    assert sorted(data["action"][1][valid[1]].tolist()) == [100, 101, 102]


def test_add_rejects_missing_or_ragged_fields():
    buf = MultiTaskBuffer(1, 4, OBS_DIM, N_ACTIONS)
    tr = transitions(0, 2)
    with pytest.raises(ValueError, match="missing"):
        buf.add(0, **{k: v for k, v in tr.items() if k != "next_mask"})
    tr["reward"] = tr["reward"][:1]
    with pytest.raises(ValueError, match="reward"):
        buf.add(0, **tr)


@settings(max_examples=40, deadline=None)
@given(capacity=st.integers(1, 7), chunks=st.lists(st.integers(0, 9), max_size=8))
def test_ring_matches_a_reference_model(capacity, chunks):
    buf = MultiTaskBuffer(1, capacity, OBS_DIM, N_ACTIONS)
    model: list[int] = []
    next_id = 0
    for n in chunks:
        buf.add(0, **transitions(next_id, n))
        model = (model + list(range(next_id, next_id + n)))[-capacity:]
        next_id += n
    assert stored_ids(buf, 0) == sorted(model)
    assert set(FIELDS) == set(buf.data)


def test_with_episode_so_far_appends_the_first_t_steps_of_each_slot():
    buf = MultiTaskBuffer(2, 3, obs_dim=1, n_actions=2)
    buf.add(0, obs=np.zeros((2, 1)), action=np.array([1, 1]), reward=np.array([5.0, 5.0]), next_obs=np.zeros((2, 1)),
            done=np.zeros(2, bool), mask=np.ones((2, 2), bool), next_mask=np.ones((2, 2), bool))
    H = 4
    tr = {k: np.zeros((2, H, *buf.data[k].shape[2:]), buf.data[k].dtype) for k in FIELDS}
    tr["reward"][:] = np.arange(H)[None, :] + np.array([[10.0], [20.0]])
    valid = np.array([[True, True, True, False], [True, False, False, False]])  # slot 1 ended after one step
    data, ok = with_episode_so_far(buf.all(np.array([0, 1])), tr, valid, 3)
    assert data["reward"].shape == (2, 3 + 3) and ok.shape == (2, 6)
    assert ok.tolist() == [[True, True, False, True, True, True], [False, False, False, True, False, False]]
    assert data["reward"][0][ok[0]].tolist() == [5.0, 5.0, 10.0, 11.0, 12.0]
    assert data["reward"][1][ok[1]].tolist() == [20.0]


def test_random_prefix_keeps_a_uniform_one_to_n_of_each_rows_valid_entries():
    valid = np.arange(8)[None, :] < np.array([8, 3, 1, 0])[:, None]
    rng = np.random.default_rng(0)
    kept = np.array([random_prefix(valid, rng).sum(axis=1) for _ in range(2000)])
    assert kept.min(axis=0).tolist() == [1, 1, 1, 0] and kept.max(axis=0).tolist() == [8, 3, 1, 0]
    assert abs(kept[:, 0].mean() - 4.5) < 0.2  # uniform on 1..8
    cut = random_prefix(valid, rng)
    assert not (cut & ~valid).any()  # never marks padding valid
    assert all(row[: row.sum()].all() for row in cut)  # a prefix of the row
