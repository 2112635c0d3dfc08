"""hhrc/BuildSymbolic-v0 and the batched body, and their step-by-step agreement."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.batched import BatchedBuildEnv
from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks import COLOR_NAMES, Game, IllegalActionError, TaskDistribution, TaskSpec
from hhrc_suite.tasks import observation as ob


def test_passes_gymnasium_checker():
    check_env(gym.make("hhrc/BuildSymbolic-v0").unwrapped, skip_render_check=True)
    check_env(BuildSymbolicEnv(task="two-towers"), skip_render_check=True)


def test_task_from_path_spec_or_distribution(tmp_path):
    spec = TaskDistribution.default().sample(np.random.default_rng(0))
    path = tmp_path / "t.json"
    spec.to_file(path)
    for task in (spec, path, str(path)):
        env = gym.make("hhrc/BuildSymbolic-v0", task=task)
        env.reset(seed=0)
        assert env.unwrapped.task == spec
    env = gym.make("hhrc/BuildSymbolic-v0")
    env.reset(seed=1)
    first = env.unwrapped.task
    env.reset()
    assert env.unwrapped.task != first  # a fresh task each episode when none is fixed


def test_set_task_switches_without_a_new_env():
    env = BuildSymbolicEnv(task="two-towers")
    env.reset(seed=0)
    other = TaskDistribution.default().sample(np.random.default_rng(5))
    env.set_task(other)
    obs, info = env.reset()
    assert env.task == other and info["task"] == other.name
    assert obs.shape == (ob.OBS_DIM,)


def test_illegal_actions_are_refused_or_raise():
    env = BuildSymbolicEnv(task="two-towers")
    _, info = env.reset(seed=0)
    purple = COLOR_NAMES.index("purple")
    assert not info["action_mask"][purple]
    obs, reward, term, trunc, info = env.step(purple)
    assert info["illegal_action"] and reward == -1.0 and obs[ob.TIME] == pytest.approx(1 / 40)
    strict = BuildSymbolicEnv(task="two-towers", strict=True)
    strict.reset(seed=0)
    with pytest.raises(IllegalActionError, match="purple"):
        strict.step(purple)


def test_observation_hides_the_order_and_profile():
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    reordered = TaskSpec.from_dict({**spec.to_dict(), "order": ["top", "left", "base"], "h1": {"drop_repeat": 0.5, "drop_switch": 0.01}})
    a = BuildSymbolicEnv(task=spec.with_h1(reordered.h1.__class__(0.01, 0.5)))
    b = BuildSymbolicEnv(task=reordered)
    assert np.array_equal(a.reset(seed=0)[0], b.reset(seed=0)[0])


def random_actions(mask, rng):
    return np.array([rng.choice(np.flatnonzero(m)) for m in mask])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batched_equals_single_for_same_seeds_and_actions(seed):
    rng = np.random.default_rng(seed)
    tasks = TaskDistribution.default().sample_many(rng, 24) + [
        TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    ]  # the last one has no h1: both bodies must sample the same profile
    seeds = [int(s) for s in rng.integers(0, 2**31, len(tasks))]
    batch = BatchedBuildEnv(tasks, seeds=seeds)
    singles = [BuildSymbolicEnv(task=t) for t in tasks]
    for episode in range(2):  # the second episode continues each slot's generators
        obs, mask = batch.reset()
        if episode == 0:
            single_obs = [env.reset(seed=s)[0] for env, s in zip(singles, seeds)]
        else:
            single_obs = [env.reset()[0] for env in singles]
        assert np.array_equal(np.stack(single_obs), obs)
        ended = np.zeros(len(tasks), dtype=bool)
        while not ended.all():
            actions = random_actions(mask, rng)
            obs, reward, term, trunc, mask = batch.step(actions)
            assert np.array_equal(obs, batch.observe())  # the incremental update equals a full encoding
            for b, env in enumerate(singles):
                if ended[b]:
                    assert reward[b] == 0 and (term[b] or trunc[b]) and mask[b].all()
                    continue
                o, r, t1, t2, info = env.step(int(actions[b]))
                assert np.array_equal(o, obs[b])
                assert np.float32(r) == reward[b]
                assert (t1, t2) == (term[b], trunc[b])
                if not (t1 or t2):
                    assert np.array_equal(info["action_mask"], mask[b])
            ended |= term | trunc


def test_batched_rejects_bad_input():
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    batch = BatchedBuildEnv([spec, spec], seed=0)
    batch.reset()
    with pytest.raises(IllegalActionError, match=r"actions\[1\]"):
        batch.step(np.array([0, COLOR_NAMES.index("purple")]))
    with pytest.raises(ValueError, match="slots"):
        batch.set_tasks([spec])


def test_incremental_observation_equals_full_encoding():
    from hhrc_suite.tasks.observation import encode

    for seed in range(5):
        env = BuildSymbolicEnv()
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
            np.testing.assert_array_equal(obs, encode(env.game))
            done = term or trunc


def test_gym_adapter_replays_the_batched_body():
    """GymEnvsAsBatch over BuildSymbolicEnv gives exactly what BatchedBuildEnv gives."""
    from hhrc_suite.environments.adapters import GymEnvsAsBatch

    tasks = TaskDistribution.default().sample_many(np.random.default_rng(9), 6)
    batch = BatchedBuildEnv(tasks, seed=0)
    adapter = GymEnvsAsBatch(lambda t: BuildSymbolicEnv(task=t), tasks, seed=0)
    obs_b, mask_b = batch.reset(seed=4)
    obs_a, mask_a = adapter.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(max(t.horizon for t in tasks)):
        assert np.array_equal(obs_a, obs_b) and np.array_equal(mask_a, mask_b)
        actions = random_actions(mask_b, rng)
        obs_b, r_b, te_b, tr_b, mask_b = batch.step(actions)
        obs_a, r_a, te_a, tr_a, mask_a = adapter.step(actions)
        assert np.array_equal(r_a, r_b) and np.array_equal(te_a, te_b) and np.array_equal(tr_a, tr_b)
    assert adapter.physical_failures == [] and adapter.steps_taken > 0


def test_episode_numbers_are_those_drawn_one_episode_at_a_time():
    """The env draws the humans' numbers in blocks (`humans.EpisodeNumbers`): each episode still gets
    `draw_episode_uniforms`'s numbers from the same generator, and the mistakes' numbers derived from them."""
    from hhrc_suite.tasks import humans
    from hhrc_suite.tasks.rng import make_rngs

    env = BuildSymbolicEnv()
    for seed in (0, 1):
        env.reset(seed=seed)
        twin = make_rngs(seed).humans
        for episode in range(300):  # past several blocks
            if episode:
                env.reset()
            game = env.unwrapped.game
            expected = humans.draw_episode_uniforms(twin, game.spec.horizon)
            assert game._uniforms == expected.tolist()
            assert game._extra == humans.extra_uniforms(expected).tolist()
    spec = TaskDistribution.default().sample(np.random.default_rng(0))
    uniforms, extra = humans.EpisodeNumbers(np.random.default_rng(4)).take(spec.horizon)
    with pytest.raises(ValueError, match="extra"):
        Game(spec, spec.h1, uniforms, extra=[row[:-1] for row in extra])


def test_batched_humans_numbers_drawn_ahead_equal_one_draw_per_episode():
    """The batched body draws each slot's numbers several episodes ahead; every episode must still get
    exactly draw_episode_uniforms(slot generator, horizon), across refills, set_tasks and a reseed."""
    from hhrc_suite.tasks import humans
    from hhrc_suite.tasks.rng import make_rngs

    rng, dist, n = np.random.default_rng(5), TaskDistribution.default(), 16
    env = BatchedBuildEnv(dist.sample_many(rng, n), seed=3)
    ref = [make_rngs(int(s)).humans for s in np.random.SeedSequence(3).generate_state(n)]
    for episode in range(40):  # more episodes than are drawn ahead, so slots refill
        if episode == 15:
            env.set_tasks(dist.sample_many(rng, n))
        if episode == 30:
            env.reset(seed=9)
            ref = [make_rngs(int(s)).humans for s in np.random.SeedSequence(9).generate_state(n)]
        else:
            env.reset()
        for b in range(n):
            h = int(env.horizon[b])
            want = np.ones(env.max_horizon)
            want[:h] = humans.draw_episode_uniforms(ref[b], h)
            assert np.array_equal(env.uniforms[b], want), (episode, b)
