"""HHRCBuild (robosuite) and hhrc/Build-v0 (gymnasium): build, reset, primitives, parity with the
symbolic body (same task, seed and actions -> same observations and rewards), failures reported.

Parity through physical failures: a step whose pick or hand-over failed is an idle step of the
core (``Game.idle``); the symbolic body plays the same idle step when given a color it lacks, so
the comparison maps such a step to an illegal action in the symbolic env and goes on.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest
import robosuite

import gymnasium as gym
import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.controllers import hand_over, pick
from hhrc_suite.environments.block_state import IN_H1, PLACED_STATE, ROBOT_SIDE
from hhrc_suite.environments.build_physics import HHRCBuild
from hhrc_suite.tasks.game import WAIT
from hhrc_suite.tasks.observation import OBS_DIM
from hhrc_suite.tasks.policies import OraclePolicy, RandomPolicy
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec

RED, BLUE = COLOR_INDEX["red"], COLOR_INDEX["blue"]


def tiny_task(h1=H1Profile(0.0, 0.0)) -> TaskSpec:
    """2 blocks; h2 wants blue first, so red first is refused."""
    return TaskSpec(
        "tiny", {"red": 1, "blue": 1},
        (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue",), 1),))),
        ("top", "base"), 6, h1,
    )


def switch_task(h1=H1Profile(0.0, 0.6)) -> TaskSpec:
    """Every finished structure needs a color switch; h1 drops 60% of switched blocks."""
    return TaskSpec(
        "switchy", {"red": 2, "blue": 1},
        (Subgoal("pair", (Need(("red",), 1), Need(("blue",), 1))), Subgoal("cap", (Need(("red",), 1),))),
        ("pair", "cap"), 10, h1,
    )


def lacking_color(env) -> int:
    return int(np.flatnonzero(~env.unwrapped.game.legal_mask())[0])


def run_parity(task, seed, policy, max_steps=None, rng_seed=0):
    """Play Build-v0 and BuildSymbolic-v0 side by side; return (compared steps, failures, physics env).

    The physics env stays open for the caller to inspect (the `parity` fixture closes it).
    """
    phys = gym.make("hhrc/Build-v0", task=task)
    sym = gym.make("hhrc/BuildSymbolic-v0", task=task)
    try:
        o, info = phys.reset(seed=seed)
        o2, info2 = sym.reset(seed=seed)
        assert np.array_equal(o, o2)
        assert np.array_equal(info["action_mask"], info2["action_mask"])
        rng = np.random.default_rng(rng_seed)
        policy.reset()
        n, failures = 0, []
        while True:
            a = policy.act(o, info["action_mask"], rng, game=phys.unwrapped.game)
            o, r, term, trunc, info = phys.step(a)
            failure = info["physical_failure"]
            if info["physics"]["failures"] and failure is None:
                failure = info["physics"]["failures"][0]
            if failure is not None:
                failures.append(failure)
            if info["outcome"] == "none" and not info["illegal_action"] and a != WAIT:
                assert failure is not None, "an idle physics step must say why"
                sym_a = lacking_color(sym)  # the same idle step in the symbolic body
            else:
                sym_a = a
            if trunc and failure is not None and failure.startswith(("block_out_of_reach", "unstable")):
                break  # the physics ended the episode: reported, nothing more to compare
            o2, r2, term2, trunc2, info2 = sym.step(sym_a)
            assert np.array_equal(o, o2), (n, a, info["outcome"], info2["outcome"])
            assert r == r2 and term == term2 and trunc == trunc2
            assert np.array_equal(info["action_mask"], info2["action_mask"])
            if not failures:  # sub-goal state read from the physics (stacked blocks at rest) == the core's
                g = phys.unwrapped.game
                core = [sg.size - sum(r) for sg, r in zip(g.spec.subgoals, g.remaining)]
                assert info["physics"]["subgoals_built"] == core, (n, info["physics"]["subgoals_built"], core)
            n += 1
            if term or trunc or (max_steps and n >= max_steps):
                break
        OPEN_ENVS.append(phys)
        return n, failures, phys.unwrapped
    except BaseException:
        phys.close()
        raise
    finally:
        sym.close()


OPEN_ENVS: list = []


@pytest.fixture(autouse=True)
def _close_parity_envs():
    yield
    while OPEN_ENVS:
        OPEN_ENVS.pop().close()


# ---- fast subset ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def build_env():
    e = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=3)
    yield e
    e.close()


def test_build_reset_observables(build_env):
    env = build_env
    assert isinstance(env, HHRCBuild)
    obs = env.reset()
    n = len(env.blocks)
    assert n == 2 and env.block_colors == ["red", "blue"]
    assert obs["blocks_pos"].shape == (3 * n,) and obs["blocks_quat"].shape == (4 * n,)
    assert obs["blocks_color"].reshape(n, -1).argmax(1).tolist() == [RED, BLUE]
    assert obs["blocks_state"].reshape(n, -1).argmax(1).tolist() == [ROBOT_SIDE, ROBOT_SIDE]
    assert obs["game_state"].shape == (OBS_DIM,)
    pos = obs["blocks_pos"].reshape(n, 3)
    assert np.allclose(pos[:, 2], 0.8 + 0.0225, atol=0.005)
    assert all(env.in_reach(p) for p in pos)
    obs, reward, done, info = env.step(np.zeros(env.action_dim))
    assert reward == 0.0 and not done and info["physical_failures"] == []
    assert not env._check_success()


def test_layout_is_seeded_by_the_layout_rng():
    a = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=11)
    b = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=11)
    pa, pb = a.reset()["blocks_pos"], b.reset()["blocks_pos"]
    assert np.allclose(pa, pb)
    assert a.game._uniforms == b.game._uniforms
    assert not np.allclose(a.reset()["blocks_pos"], pa)
    a.close()
    b.close()


def test_task_from_name_and_rebuild():
    env = robosuite.make("HHRCBuild", robots="Panda", task="two-towers", seed=0)
    env.reset()
    assert len(env.blocks) == 8 and env.n_slots == 3  # one place (a tower) per sub-goal
    env.set_task(tiny_task())
    obs = env.reset()
    assert len(env.blocks) == 2 and obs["blocks_pos"].shape == (6,)
    env.close()


def test_delivered_block_is_refused_and_put_back(build_env):
    """Red first: h2 wants blue, so h1 puts the red block back on the robot's side."""
    env = build_env
    env.reset()
    i = env.block_colors.index("red")
    r1 = pick(env, env.scene.block_pos(i), obj=env.blocks[i])
    assert r1.success, r1
    r2 = hand_over(env, env.handover_target(), obj=env.blocks[i], yaw=env.handover_yaw(),
                   received=lambda: len(env.game_log) > 0)
    assert r2.success, r2
    assert len(env.game_log) == 1 and env.game_log[0][1].outcome_name == "refused"
    assert env.block_state[i] == IN_H1 and env.humans_busy
    hold = np.zeros(env.action_dim)
    hold[-1] = -1.0
    for _ in range(400):  # budgeted: the script ends well before (h1 waits up to 2 x 60 steps for the arm to go home, which it does not here)
        env.step(hold)
        if not env.humans_busy:
            break
    assert not env.humans_busy
    assert env.block_state[i] == ROBOT_SIDE and env.in_reach(env.scene.block_pos(i))
    assert env.physical_failures == []


def test_parity_tiny_task_oracle():
    n, failures, env = run_parity(tiny_task(), seed=0, policy=OraclePolicy())
    assert n >= 2
    if not failures:
        assert env.game.finished and env.sim_env._check_success()
        placed = env.sim_env.block_state == PLACED_STATE
        assert placed.all()
        # each block on its sub-goal's part, at the place of the sub-goal's rank in h2's order
        e = env.sim_env
        for _, event, blk in e.game_log:
            place = env.game.order.index(event.subgoal)
            assert np.linalg.norm(e.scene.block_pos(blk)[:2] - e.slot_positions[place][:2]) < 0.015
        assert e.subgoals_built() == [1, 1] and all(e.parts_standing())


def test_illegal_action_semantics_match():
    task = tiny_task()
    phys = gym.make("hhrc/Build-v0", task=task)
    sym = gym.make("hhrc/BuildSymbolic-v0", task=task)
    o, _ = phys.reset(seed=5)
    sym.reset(seed=5)
    bad = COLOR_INDEX["white"]
    o, r, term, trunc, info = phys.step(bad)
    o2, r2, term2, trunc2, info2 = sym.step(bad)
    assert np.array_equal(o, o2) and r == r2 and info["illegal_action"] and info2["illegal_action"]
    assert info["physical_failure"] is None and info["physics"]["primitives"] == {}
    phys.close()
    sym.close()
    strict = gym.make("hhrc/Build-v0", task=task, strict=True)
    strict.reset(seed=1)
    with pytest.raises(ValueError, match="no white block"):
        strict.step(bad)
    strict.close()


def test_wait_moves_nothing_and_matches_symbolic():
    task = tiny_task()
    phys = gym.make("hhrc/Build-v0", task=task)
    sym = gym.make("hhrc/BuildSymbolic-v0", task=task)
    try:
        phys.reset(seed=2)
        sym.reset(seed=2)
        pos0 = phys.unwrapped.sim_env.blocks_pos()
        o, r, term, trunc, info = phys.step(WAIT)
        o2, r2, term2, trunc2, info2 = sym.step(WAIT)
        assert np.array_equal(o, o2) and r == r2 and not info["illegal_action"]
        assert info["physics"]["primitives"] == {} and info["physical_failure"] is None
        assert np.allclose(phys.unwrapped.sim_env.blocks_pos(), pos0)
    finally:
        phys.close()
        sym.close()


def test_spaces_match_symbolic():
    phys = gym.make("hhrc/Build-v0", task="two-towers")
    sym = gym.make("hhrc/BuildSymbolic-v0", task="two-towers")
    assert phys.observation_space == sym.observation_space and phys.action_space == sym.action_space
    phys.close()
    sym.close()


def test_layout_sampler_spreads_crowded_blocks_and_keeps_clear_of_h1():
    """Crowded tasks: best-of-N sampling alone left half the blocks < 6.5 cm from a neighbour (picks
    then often failed); h1's waiting fingers make a spot unpickable."""
    from types import SimpleNamespace

    from hhrc_suite.environments.layout import (
        H1_KEEP_OUT, BlockLayoutSampler, away_from_h1_hand, h1_fingertip_distance, near_h1_hand,
    )
    from hhrc_suite.models.arenas import ROBOT_BLOCK_AREA_CENTER

    assert near_h1_hand((-0.063, -0.181))  # where picks failed 11 times in a row
    assert h1_fingertip_distance(away_from_h1_hand((-0.063, -0.181))) > H1_KEEP_OUT - 1e-9
    objs = [SimpleNamespace(name=f"b{k}") for k in range(19)]
    half = np.array([0.093, 0.209])  # the widened area of a 19-block task
    sampler = BlockLayoutSampler("t", objs, ROBOT_BLOCK_AREA_CENTER, half, z=0.823, spacing=0.075,
                                 rng=np.random.default_rng(0), keep_out=away_from_h1_hand)
    xy = np.array([p[:2] for p, _, _ in sampler.sample().values()])
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    np.fill_diagonal(d, np.inf)
    assert d.min() > 0.07
    assert not any(near_h1_hand(p) for p in xy)
    assert np.all(np.abs(xy - ROBOT_BLOCK_AREA_CENTER) <= half + 0.01)


def test_failed_block_is_not_picked_again_while_another_of_its_color_lies_ready(monkeypatch):
    """A greedy policy asks for the same color after a failed pick: the env then takes another block
    of that color (the failed one, left where it was, would most likely fail again)."""
    import hhrc_suite.controllers as controllers
    from hhrc_suite.controllers import PrimitiveResult

    env = gym.make("hhrc/Build-v0", task=switch_task(H1Profile(0.0, 0.0)))
    try:
        env.reset(seed=0)
        u = env.unwrapped
        reds = np.flatnonzero(u.sim_env.block_color_ids == RED)
        assert len(reds) == 2
        first = u.block_choice.choose(RED)
        real_pick = controllers.pick
        monkeypatch.setattr(controllers, "pick", lambda *a, **k: PrimitiveResult(False, 1, "grasp_failed"))
        o, r, term, trunc, info = env.step(RED)
        assert info["physical_failure"] == "pick:grasp_failed" and info["outcome"] == "none"
        assert info["physics"]["primitives"]["block"]["index"] == first
        monkeypatch.setattr(controllers, "pick", real_pick)
        other = u.block_choice.choose(RED)
        assert other != first and other in reds
        # forgotten once the block moved (e.g. h1 put another block down and pushed it)
        e = u.sim_env
        qpos = e.sim.data.get_joint_qpos(e.blocks[first].joints[0]).copy()
        qpos[0] += 0.03
        e.sim.data.set_joint_qpos(e.blocks[first].joints[0], qpos)
        e.sim.forward()
        assert u.block_choice.failed_tries(first, e.blocks_pos()[first]) == 0
    finally:
        env.close()


def test_block_pushed_next_to_h1s_hand_is_still_picked():
    """At the usual 6 cm approach height the gripper swept into h1's waiting fingers (pick:timeout
    every try) for blocks near them; near h1 it now comes from above h1's hand, with a grasp yaw that
    keeps the hand clear of h1's fingers."""
    env = gym.make("hhrc/Build-v0", task=tiny_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        i, j = e.block_colors.index("red"), e.block_colors.index("blue")
        yaw = np.pi / 4
        e.sim.data.set_joint_qpos(e.blocks[i].joints[0], np.r_[-0.10, -0.18, 0.8226, np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        e.sim.data.set_joint_qpos(e.blocks[j].joints[0], np.r_[-0.20, 0.15, 0.8226, 1.0, 0, 0, 0])
        e.sim.forward()
        o, r, term, trunc, info = env.step(RED)
        assert info["physics"]["primitives"]["block"]["index"] == i
        assert info["physics"]["primitives"]["pick"]["reason"] == "ok", info["physics"]["primitives"]
        assert info["outcome"] != "none" and info["physical_failure"] is None
    finally:
        env.close()


def test_gripper_gets_time_to_close_on_an_off_center_block(monkeypatch):
    """From fully open, the fingers reach a centered block only at the 7th-8th control step; a block
    lying 1.6 cm off-center along the closing axis (the descent overshot, or a finger nudged it) is
    pushed by the first pad toward the other and needs a step or two more. With the primitive's
    default budget of 8 close steps that was a pick:grasp_failed; Build-v0 gives the gripper more."""
    import hhrc_suite.controllers as controllers
    from hhrc_suite.controllers import ArmHandle

    env = gym.make("hhrc/Build-v0", task=tiny_task())
    try:
        env.reset(seed=0)
        u = env.unwrapped
        e = u.sim_env
        i = e.block_colors.index("red")
        e.sim.data.set_joint_qpos(e.blocks[i].joints[0], np.r_[-0.20, 0.0, 0.8226, 1.0, 0, 0, 0])
        e.sim.forward()
        h = ArmHandle(e)
        g, m, d = h.gripper.important_geoms, e.sim.model, e.sim.data
        pl, pr = (d.geom_xpos[m.geom_name2id(g[k][0])] for k in ("left_fingerpad", "right_fingerpad"))
        off = float(np.arctan2(pl[1] - pr[1], pl[0] - pr[0])) - h.yaw()  # closing axis vs the grip yaw
        real_pick, seen = controllers.pick, {}

        def off_center_pick(env_, target_pos, yaw=None, **kw):
            a = yaw + off
            seen.update(kw)
            return real_pick(env_, np.asarray(target_pos) + 0.016 * np.array([np.cos(a), np.sin(a), 0.0]), yaw=yaw, **kw)

        monkeypatch.setattr(controllers, "pick", off_center_pick)
        o, r, term, trunc, info = env.step(RED)
        prims = info["physics"]["primitives"]
        assert prims["block"]["index"] == i
        assert prims["pick"]["reason"] == "ok", prims
        assert seen["close_steps"] > 8
    finally:
        env.close()


# ---- slow -------------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_parity_switch_task_with_drops(seed):
    """h1 drops 60% of switched colors: dropped blocks fall and are picked again from where they lie."""
    n, failures, env = run_parity(switch_task(), seed=seed, policy=RandomPolicy(), rng_seed=seed)
    assert n >= 3
    outcomes = [ev.outcome_name for ev in env.game.events]
    assert outcomes, outcomes


@pytest.mark.slow
def test_parity_drops_happen_and_are_acted_out():
    seen = set()
    for seed in range(4):
        n, failures, env = run_parity(switch_task(H1Profile(0.0, 0.9)), seed=seed, policy=RandomPolicy(), rng_seed=seed)
        seen |= {ev.outcome_name for ev in env.game.events}
        if "dropped" in seen:
            break
    assert "dropped" in seen


@pytest.mark.slow
def test_parity_two_towers_oracle():
    n, failures, env = run_parity("two-towers", seed=0, policy=OraclePolicy())
    assert n >= 5


@pytest.mark.slow
def test_default_distribution_task():
    env = gym.make("hhrc/Build-v0")
    o, info = env.reset(seed=4)
    o, r, term, trunc, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert np.isfinite(o).all() and "physics" in info
    env.close()


def test_async_vector_env_two_processes():  # ~5 s
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("hhrc/Build-v0", task=tiny_task())] * 2)
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs.shape == (2, OBS_DIM)
        obs, r, term, trunc, info = envs.step(np.array([BLUE, BLUE]))
        assert obs.shape == (2, OBS_DIM) and np.isfinite(r).all()
    finally:
        envs.close()


# ---- golden physics trace: the same seeds and actions give the same episodes across refactors ----------
# Recorded with `python tests/test_build_physics.py --record` before the environment refactor (23e43aa),
# then re-recorded with --rerecord by the pre-refactor environment code on the other areas' code of
# 31d1733 (the controllers' split changed control steps); the refactored code reproduced it exactly.
# Re-recorded (--rerecord) for issue 10: forearms collide, the humans wait for the gripper to leave,
# h2 takes the block touching it, turned to its faces, and the robot releases it 9 mm above the palm.
# Re-recorded for issue 10 (second session): blocks turned for finger room at layout, put-backs with
# room for the fingers, h1 turns its hand over only over its own side (see docs/physics.md).
# Re-recorded for issue 10 (third session): the robot lifts the block straight up before the hand-over,
# hands stop when the palm touches the block, h2 clears the towers, put-backs keep h1's hand clear of
# neighbours (same actions, outcomes, rewards and failures; control steps and positions changed).
# Re-recorded for issue 10 (fourth session): stiff contacts (8 ms) of the table and hands with anything
# (block|robot pairs as before), hold welds pressing the block onto the palm, drops let go low, put-backs
# beyond the block area where it is full, h2 lifts its hand while h1 reaches over the robot's area, h2's
# mis-pass take turned like the pass (same actions, outcomes, rewards and failures; control steps +2-5%).
# Re-recorded for issue 10 (fifth session): h2's way back to rest after setting a block down runs while the
# robot goes on, put-backs keep 13 cm from h1's fingertips where they can and within +-10 cm in x of the
# area's centre in the wider area (same actions, outcomes, rewards and failures; control steps -3 to -10%).
# Re-recorded for issue 10 (seventh session): HUMAN_PACE 0.6, put-down tails while the robot goes on.
# Re-recorded for issue 10 (eighth session): a drop is a fumble (human_fumble.py), the block slides off h1's
# turned palm and lies where it lands (same actions, outcomes, rewards and failures; control steps by the last
# step: two-towers-s1 1296 -> 1299, switch-drops-s0 752 -> 749, sampled-s2 1511 -> 1507; the others unchanged).
# Re-recorded for issue 10 (tenth session): hold welds keep the block flush on the palm (hands.flush_on_palm) and
# h2 carries palm up again by default (same actions, outcomes, rewards, failures and control steps; positions).
# Re-recorded for issue 10 (eleventh session): a control step that starts with a block in free flight runs at half
# the timestep and block|block contacts are 8 ms (scene.fine_substeps; same actions, outcomes, rewards and failures;
# control steps by the last step: tiny-fast 420 -> 419, two-towers-s0 983 -> 978, two-towers-s1 1297 -> 1296,
# switch-drops-s0 753 -> 750, sampled-s2 1741 -> 1735; fumbled blocks lie up to 16 mm elsewhere). Re-recorded again when
# the blocks' solref went back to MuJoCo's default (aa846dd; the fine flight substeps stay): same actions, outcomes,
# rewards and failures as before both; last control steps 420, 983, 1304, 755, 1741 (before d03645a 420, 983, 1297, 753, 1741).
# Re-recorded for issue 10 (fourteenth session, passdrop): a drop is a fumble at the pass point by default
# (human_pass_fumble.py: the block falls from h1's hand at the pass point and h1 puts it back on the robot's side);
# same actions, outcomes, rewards and failures; last control steps two-towers-s1 1382 -> 1481, switch-drops-s0
# 763 -> 807, sampled-s2 1829 -> 1883 (the cases with drops), tiny-fast 417 and two-towers-s0 1038 bit for bit as before.
# (Put back to 29aba6b's trace in 185105c, when the pass-point drop went opt-in on a noisy timing; this trace again since.)
# Re-recorded for issue 10 (eighteenth session): MuJoCo's sleeping islands on by default, with the box-box guard
# (models/box_collision.py, environments/physics_sleep.py); see docs/log.md for what changed.
GOLDEN = Path(__file__).resolve().parent / "data" / "physics_golden.json"


def golden_cases() -> list[dict]:
    """Tasks with legacy h1 profiles (drop_repeat / drop_switch only) and the seeds the trace was made with."""
    from hhrc_suite.tasks.distribution import TaskDistribution
    from hhrc_suite.environments.symbolic import as_spec

    sampled = TaskDistribution.named("hhrc-v1").sample(np.random.default_rng(3)).with_h1(H1Profile(0.1, 0.3))
    towers = as_spec("two-towers").with_h1(H1Profile(0.2, 0.4))
    return [
        {"name": "tiny-fast", "task": tiny_task(), "seed": 0, "policy": "oracle", "max_steps": 6, "fast": True},
        {"name": "two-towers-s0", "task": towers, "seed": 0, "policy": "oracle", "max_steps": 14},
        {"name": "two-towers-s1", "task": towers, "seed": 1, "policy": "oracle", "max_steps": 14},
        {"name": "switch-drops-s0", "task": switch_task(), "seed": 0, "policy": "random", "max_steps": 10},
        {"name": "sampled-s2", "task": sampled, "seed": 2, "policy": "oracle", "max_steps": 10},
    ]


def play_golden(task, seed, actions=None, policy=None, max_steps=10) -> list[dict]:
    """Play hhrc/Build-v0: the given actions, or a policy's (recorded); one dict per step. (The
    observation is the core's encoding, held to the symbolic body's by the parity tests, not here.)"""
    env = gym.make("hhrc/Build-v0", task=task)
    try:
        o, info = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        if policy is not None:
            policy.reset()
        steps = []
        for n in range(len(actions) if actions is not None else max_steps):
            a = int(actions[n]) if actions is not None else int(policy.act(o, info["action_mask"], rng, game=env.unwrapped.game))
            o, r, term, trunc, info = env.step(a)
            phys = info["physics"]
            steps.append({
                "action": a, "reward": float(r), "outcome": info["outcome"],
                "physical_failure": info["physical_failure"], "terminated": bool(term), "truncated": bool(trunc),
                "control_steps": phys["control_steps"], "failures": list(phys["failures"]),
                "blocks_pos": [round(float(x), 9) for x in env.unwrapped.sim_env.blocks_pos().ravel()],
            })
            if term or trunc:
                break
        return steps
    finally:
        env.close()


def record_golden(replay: bool = False, only=()) -> None:
    """Write the trace: the policies' actions (``--record``), or the stored actions replayed on the
    current code (``--rerecord``, after a deliberate change of behaviour elsewhere); ``only``: the
    names of the cases to re-record (the others are kept as stored)."""
    stored = json.loads(GOLDEN.read_text()) if replay or only else {}
    out = {}
    for case in golden_cases():
        if only and case["name"] not in only:
            out[case["name"]] = stored[case["name"]]
            continue
        if replay:
            actions = [s["action"] for s in stored[case["name"]]["steps"]]
            steps = play_golden(case["task"], case["seed"], actions=actions)
        else:
            policy = OraclePolicy() if case["policy"] == "oracle" else RandomPolicy()
            steps = play_golden(case["task"], case["seed"], policy=policy, max_steps=case["max_steps"])
        out[case["name"]] = {"task": case["task"].to_dict(), "seed": case["seed"], "steps": steps}
        print(case["name"], [(s["action"], s["outcome"], s["reward"], s["physical_failure"]) for s in steps], flush=True)
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(json.dumps(out, indent=1) + "\n")


# MuJoCo's floating point differs between CPUs (the trace recorded on an Intel box replays on an AMD EPYC
# with every action, outcome, reward, failure and control step equal and block positions up to 0.07 mm
# off): positions are held to GOLDEN_POS_TOL_M, everything else exactly. HHRC_GOLDEN_EXACT=1 holds the
# positions bit for bit too, for refactors checked against a trace recorded on the same machine.
GOLDEN_POS_TOL_M = 2e-4


def _check_golden(name):
    from hhrc_suite.models import box_collision

    if not box_collision.install():  # the trace is the default physics': sleeping on, guarded (physics_sleep.py)
        pytest.skip(f"the box-box guard is not installed ({box_collision.status()}): sleeping stays off")
    want = json.loads(GOLDEN.read_text())[name]
    task = TaskSpec.from_dict(want["task"])
    got = play_golden(task, want["seed"], actions=[s["action"] for s in want["steps"]])
    exact = os.environ.get("HHRC_GOLDEN_EXACT") == "1"
    for k, (g, w) in enumerate(zip(got, want["steps"])):
        if exact:
            assert g == w, (name, k, {key: (g[key], w[key]) for key in w if g[key] != w[key]})
            continue
        discrete = {key: (g[key], w[key]) for key in w if key != "blocks_pos" and g[key] != w[key]}
        assert not discrete, (name, k, discrete)
        off = float(np.max(np.abs(np.subtract(g["blocks_pos"], w["blocks_pos"]))))
        assert off <= GOLDEN_POS_TOL_M, (name, k, f"block positions {1000 * off:.3f} mm off the trace")
    assert len(got) == len(want["steps"])


def test_golden_physics_trace_fast():
    _check_golden("tiny-fast")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["two-towers-s0", "two-towers-s1", "switch-drops-s0", "sampled-s2"])
def test_golden_physics_trace(name):
    _check_golden(name)


if __name__ == "__main__":
    import sys

    if "--record" in sys.argv or "--rerecord" in sys.argv:  # optional case names after the flag
        record_golden(replay="--rerecord" in sys.argv, only=[a for a in sys.argv[1:] if not a.startswith("--")])
