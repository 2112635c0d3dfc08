"""Room for the robot's fingers (layout, put-back spots, grasp yaw) and the humans' acts of the new
mistakes (hesitation, mis-pass) and of the drop (a fumble) in hhrc/Build-v0."""

import numpy as np
import pytest

import gymnasium as gym
import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments import layout
from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.grasp_room import best_grasp_room, block_square_at, finger_room, rect_corners, rect_gaps
from hhrc_suite.models.arenas import ROBOT_BLOCK_AREA_CENTER
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec


def square(xy, yaw=0.0, half=0.0225):
    return rect_corners(xy, [np.cos(yaw), np.sin(yaw)], half, half)


def test_rect_gaps_apart_touching_and_overlapping():
    a = square([0.0, 0.0])
    got = rect_gaps(np.array([a, a, a, a]), np.array([square([0.05, 0]), square([0.045, 0]), square([0.04, 0]),
                                                       square([0.06, 0.06], np.pi / 4)]))
    assert got[0] == pytest.approx(0.005)
    assert got[1] == pytest.approx(0.0, abs=1e-12)
    assert got[2] == pytest.approx(-0.005)
    # a diamond's edge x + y = 0.12 - 0.0225 sqrt(2) faces the square's corner (0.0225, 0.0225)
    assert got[3] == pytest.approx((0.12 - 0.0225 * np.sqrt(2) - 0.045) / np.sqrt(2), abs=1e-9)


def test_a_neighbour_along_the_closing_axis_blocks_the_fingers_across_it_does_not():
    """Neighbour 7.5 cm away (the layout's spacing): on the closing axis an open finger lands on it."""
    nb = [square([0.075, 0.0])]
    assert finger_room([0, 0], [1, 0], nb) < 0
    assert finger_room([0, 0], [0, 1], nb) > 0.03
    assert best_grasp_room([0, 0], 0.0, nb) == pytest.approx(finger_room([0, 0], [0, 1], nb))


def crowded_layout(turn: bool, n=16, seed=3):
    from types import SimpleNamespace

    objs = [SimpleNamespace(name=f"b{i}") for i in range(n)]
    s = layout.BlockLayoutSampler("t", objs, ROBOT_BLOCK_AREA_CENTER, layout.layout_half_extent(n, 0.075), z=0.8225,
                                  spacing=0.075, rng=np.random.default_rng(seed), keep_out=layout.away_from_h1_hand)
    if not turn:
        s._roomy_yaws = lambda xy, yaws: yaws  # the random yaws the sampler drew
    placed = list(s.sample().values())
    xy = [np.array(p[:2]) for p, _, _ in placed]
    yaws = [2 * np.arctan2(q[3], q[0]) for _, q, _ in placed]
    sq = [block_square_at(p, y) for p, y in zip(xy, yaws)]
    return [best_grasp_room(xy[k], yaws[k], sq[:k] + sq[k + 1:]) for k in range(n)]


def test_layout_turns_blocks_so_the_fingers_have_room():
    """Same positions, random yaws vs turned ones: fewer blocks without room for the open fingers."""
    random_room, turned_room = np.array(crowded_layout(False)), np.array(crowded_layout(True))
    assert (turned_room < 0.002).sum() < (random_room < 0.002).sum()
    assert np.median(turned_room) > np.median(random_room)


def test_free_spot_leaves_room_for_the_fingers():
    rng = np.random.default_rng(0)
    others = [np.array([-0.15, 0.0]), np.array([-0.15, 0.09]), np.array([-0.06, -0.05])]
    squares = [square(p) for p in others]
    for _ in range(5):
        xy = layout.free_spot(rng, others, room=(0.0, squares))
        assert best_grasp_room(xy, 0.0, squares) >= layout.ROOM_NEEDED
        assert min(np.linalg.norm(xy - p) for p in others) >= layout.MIN_SPACING


def test_free_spot_skipping_draws_that_cannot_win_picks_the_same_spot(monkeypatch):
    """SPOT_KEY_LAZY (finger room not computed for a draw short of spacing that cannot beat the best so
    far) gives the same spot and leaves the generator in the same state, in full and in roomy areas."""
    from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS

    for trial in range(12):
        g = np.random.default_rng(trial)
        nb = int(g.integers(3, 18))
        half = layout.layout_half_extent(nb + 1, 0.075)
        others = list(np.array(ROBOT_BLOCK_AREA_CENTER) + g.uniform(-1, 1, (nb, 2)) * half)
        squares = [square(p, float(g.uniform(0, np.pi / 2))) for p in others]
        got = []
        for lazy in (False, True):
            monkeypatch.setattr(layout, "SPOT_KEY_LAZY", lazy)
            rng = np.random.default_rng(100 + trial)
            xy = layout.free_spot(rng, others, avoid=(np.array([-0.087, 0.027]), 0.14), half=half,
                                  prefer=[(np.array(H2_REST_POS[:2]), 0.12)], room=(H1_YAW, squares),
                                  wide=layout.WIDE_HALF, tips=layout.TIPS_CLEAR)
            got.append((tuple(xy), rng.uniform()))
        assert got[0] == got[1], (trial, nb)


def test_in_a_full_area_a_put_back_spot_with_finger_room_beats_a_farther_one_without(monkeypatch):
    """Short of spacing everywhere (a full block area), a spot 7.2 cm from one diagonal neighbour, with
    room for the open fingers, ranks above one 7.6 cm from neighbours across both of its faces (no room:
    the random policy's picks there were pick:blocked, the finger pressing a neighbour 10 mm into the
    table); ranked by distance alone it did not. A spot whose block would overlap a diagonal neighbour
    (h1 set a block 8.9 mm into another) is not roomy, though its fingers have room."""
    c = np.array(ROBOT_BLOCK_AREA_CENTER[:2], float)
    a, b, e = c + np.array([0.0, 0.05]), c + np.array([0.0, -0.07]), c + np.array([-0.05, -0.20])
    others = [a + np.array([0.076, 0.0]), a + np.array([-0.076, 0.0]), a + np.array([0.0, 0.076]), b + np.array([0.051, 0.051]),
              e + np.array([0.042, 0.042])]
    room = (0.0, [square(p) for p in others])
    assert best_grasp_room(a, 0.0, room[1]) < layout.ROOM_NEEDED <= best_grasp_room(b, 0.0, room[1])
    assert min(np.linalg.norm(b - p) for p in others) < min(np.linalg.norm(a - p) for p in others) < layout.MIN_SPACING
    assert layout.spot_key(b, others, room=room) > layout.spot_key(a, others, room=room)
    assert best_grasp_room(e, 0.0, room[1]) >= layout.ROOM_NEEDED and layout.body_gap(e, 0.0, room[1]) < 0.0
    assert layout.spot_key(e, others, room=room) < layout.spot_key(a, others, room=room)
    monkeypatch.setattr(layout, "FALLBACK_ROOM_FIRST", False)
    assert layout.spot_key(b, others, room=room) < layout.spot_key(a, others, room=room)


def test_hand_clearance_sees_a_block_under_h1s_fingertips_and_free_spots_avoid_it():
    """h1's palm-down fingertips reach ~11 cm along its yaw and its forearm, rising toward the elbow,
    ~14 cm back below a block's top: blocks there are in the way of a put-down, one farther behind is
    not; free spots keep the hand clear where they can."""
    forward = np.array([np.cos(layout.H1_YAW), np.sin(layout.H1_YAW)])
    spot = np.array([-0.15, 0.0])
    assert layout.hand_clearance(spot, [spot + 0.11 * forward]) < 0.0
    assert layout.hand_clearance(spot, [spot - 0.14 * forward]) < 0.0
    assert layout.hand_clearance(spot, [spot - 0.19 * forward]) > 0.0
    assert layout.hand_clearance(spot, []) == float("inf")
    rng = np.random.default_rng(1)
    others = [np.array([-0.15, 0.0]), np.array([-0.06, 0.12])]
    for _ in range(5):
        xy = layout.free_spot(rng, others)
        assert min(np.linalg.norm(xy - p) for p in others) >= layout.MIN_SPACING
        assert layout.hand_clearance(xy, others) >= layout.HAND_ROOM


def test_crowded_area_puts_a_block_back_in_the_wider_area_with_h1s_hand_clear():
    """With the block area full (a 7.5 cm grid over it), no spot there keeps the robot's spacing and
    h1's hand clear; with ``wide`` the put-back goes just beyond it, meeting both."""
    xs = layout.ROBOT_BLOCK_AREA_CENTER[0] + np.array([-0.075, 0.0, 0.075])
    ys = layout.ROBOT_BLOCK_AREA_CENTER[1] + np.arange(-2, 3) * 0.075
    others = [np.array([x, y]) for x in xs for y in ys]
    key = lambda xy: layout.spot_key(xy, others)  # noqa: E731
    narrow = layout.free_spot(np.random.default_rng(0), others)
    assert not key(narrow) >= (1, 0.0)
    for seed in range(3):
        xy = layout.free_spot(np.random.default_rng(seed), others, wide=layout.WIDE_HALF)
        assert key(xy) >= (1, 0.0)
        assert min(np.linalg.norm(xy - p) for p in others) >= layout.MIN_SPACING
        assert layout.hand_clearance(xy, others) >= layout.HAND_ROOM


def mistake_task(**h1) -> TaskSpec:
    """1 red block, one sub-goal: every handover is the mistake asked for (or none)."""
    profile = H1Profile(0.0, 0.0, **h1)
    return TaskSpec("mistakes", {"red": 2}, (Subgoal("one", (Need(("red",), 1),)),), ("one",), 8, profile)


@pytest.mark.slow
def test_mispass_is_acted_out_and_handed_back_with_contact():
    """A mis-pass: h1 sets the block at the wrong place, h2 takes it from the table and gives it back to
    h1 (h2 sets it down in front of h1, h1 takes it; each change of holder with the receiving hand
    touching it), h1 puts it back: robot's side."""
    env = gym.make("hhrc/Build-v0", task=mistake_task(mispass=0.999))
    try:
        env.reset(seed=0)
        o, r, term, trunc, info = env.step(COLOR_INDEX["red"])
        assert info["outcome"] == "mispassed" and info["physical_failure"] is None, info["physics"]["failures"]
        e = env.unwrapped.sim_env
        moves = [(t["from"], t["to"]) for t in e.transfers]
        assert moves == [("robot", "h1"), ("table", "h2"), ("table", "h1")]
        assert all(t["gap_m"] <= 0.0 for t in e.transfers)
        i = info["physics"]["primitives"]["block"]["index"]
        assert e.block_state[i] == ROBOT_SIDE and e.in_reach(e.scene.block_pos(i))
    finally:
        env.close()


@pytest.mark.slow
def test_hesitation_holds_the_block_back_before_passing_it():
    """h1 hesitates every time: the block is placed (as the core says) after h1 held it back."""
    env = gym.make("hhrc/Build-v0", task=mistake_task(hesitate=0.999))
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        seen = []
        env.unwrapped.on_control_step = lambda s: seen.append(
            s.script.stages[s.script.stage_index].name if s.script is not None and not s.script.done else None)
        o, r, term, trunc, info = env.step(COLOR_INDEX["red"])
        assert info["outcome"] == "placed" and info["physical_failure"] is None
        assert "hesitate" in seen and seen.index("hesitate") < seen.index("to_pass")
        assert e.subgoals_built() == [1]
    finally:
        env.close()


def test_fumble_pose_turns_the_palm_low_and_rises_over_a_neighbour():
    """The fumble's hand pose: turned over toward the little finger, its lowest part just over the table,
    the spot beside the palm on that side; higher where a part of the hand is over a neighbouring block."""
    from hhrc_suite.environments import human_fumble as hf
    from hhrc_suite.environments.human_acts import rotation
    from hhrc_suite.models.arenas import TABLE_TOP_Z

    spot = np.array([-0.2, 0.0])
    origin = hf.fumble_pose(spot)
    pts = hf.HAND_POINTS[:, :3] @ rotation(hf.rolled_quat()).T
    low = origin[2] + float(np.min(pts[:, 2] - hf.HAND_POINTS[:, 3]))
    assert low == pytest.approx(TABLE_TOP_Z + hf.TABLE_CLEAR)
    side = np.array([-np.sin(hf.H1_YAW), np.cos(hf.H1_YAW)])
    assert np.allclose(origin[:2] + hf.FUMBLE_AIM * side, spot)
    # a block under the palm: the hand over its top
    raised = hf.fumble_pose(spot, neighbours=[origin[:2]])
    assert raised[2] > origin[2] + 0.03


@pytest.mark.parametrize("offset", [(0.0113, -0.0282), (-0.03, -0.02), (0.03, -0.03), (0.0, -0.045)])
def test_the_turned_palm_keeps_clear_of_a_neighbour_under_any_part_of_it(offset):
    """A neighbour under the turned palm (centre ``offset`` from the hand's origin, xy; the first is task seed 2,
    task 6, where h1's palm went 5 mm into it: only some corners of the palm were checked): every point of the
    palm box within the neighbour's circumscribed disc stays at least HAND_CLEAR over the neighbour's top."""
    from hhrc_suite.environments import human_fumble as hf
    from hhrc_suite.environments.human_acts import rotation
    from hhrc_suite.models.arenas import TABLE_TOP_Z
    from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
    from hhrc_suite.models.hands import PALM_HALF_SIZE, PALM_TOP_Z

    origin_xy = np.array([-0.2068, 0.2967])
    side = np.array([-np.sin(hf.H1_YAW), np.cos(hf.H1_YAW)])
    neighbour = origin_xy + np.asarray(offset)
    pose = hf.fumble_pose(origin_xy + hf.FUMBLE_AIM * side, neighbours=[neighbour])
    assert np.allclose(pose[:2], origin_xy)
    grid = np.linspace(-1, 1, 25)
    palm = np.array([[x, y, z] for x in grid for y in grid for z in (-1, 1)] + [[x, y, z] for x in grid for y in (-1, 1) for z in grid])
    world = pose + (palm * np.array([*PALM_HALF_SIZE, PALM_TOP_Z])) @ rotation(hf.rolled_quat()).T
    over = np.linalg.norm(world[:, :2] - neighbour, axis=1) < BLOCK_HALF_SIZE * np.sqrt(2)
    assert over.any()
    assert float(np.min(world[over, 2])) >= TABLE_TOP_Z + 2 * BLOCK_HALF_SIZE + hf.HAND_CLEAR - 1e-4


def test_the_fumbling_hand_goes_around_the_gripper():
    from hhrc_suite.environments.human_fumble import GRIP_CLEAR, around_the_gripper

    a, b, grip = np.array([0.08, -0.2, 0.94]), np.array([-0.15, 0.22, 0.905]), np.array([-0.087, 0.027, 1.03])
    via = around_the_gripper(a, b, grip)
    for p, q in ((a, via), (via, b)):  # both legs keep clear of the gripper (xy)
        t = np.linspace(0.0, 1.0, 50)[:, None]
        assert np.min(np.linalg.norm(p[:2] + t * (q[:2] - p[:2]) - grip[:2], axis=1)) >= GRIP_CLEAR * 0.99
    far = np.array([-0.15, -0.3, 0.905])  # a path that passes far from the gripper: its middle
    assert np.allclose(around_the_gripper(a, far, grip)[:2], 0.5 * (a[:2] + far[:2]))


@pytest.mark.slow
def test_a_drop_is_a_fumble_the_block_slips_off_and_lies_where_it_lands(monkeypatch):
    """Every handover is a drop: h1 turns its palm over beside a free spot, the weld off; the block slides
    off by itself and comes to rest upright on the table in the robot's reach (or, leaning on the other
    block, h1 puts it back), no hand holding it, with no contact deeper than 3 mm; the robot picks it
    again from there."""
    from hhrc_suite.environments import human_acts, human_fumble

    monkeypatch.setattr(human_acts, "FUMBLE", True)  # the default (HHRC_FUMBLE=0 turns it off)
    monkeypatch.setattr(human_fumble, "FUMBLE_AT", "spot")  # beside a spot (the default is at the pass point: test_pass_fumble.py)
    env = gym.make("hhrc/Build-v0", task=mistake_task().with_h1(H1Profile(0.999, 0.999)))
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        seen = []
        env.unwrapped.on_control_step = lambda s: seen.append(
            (s.script.stages[s.script.stage_index].name, s.h1.is_holding()) if s.script is not None and not s.script.done else None)
        for _ in range(3):
            o, r, term, trunc, info = env.step(COLOR_INDEX["red"])
            assert info["outcome"] == "dropped" and info["physical_failure"] is None, info["physics"]["failures"]
            i = info["physics"]["primitives"]["block"]["index"]
            p = e.scene.block_pos(i)
            assert e.block_state[i] == ROBOT_SIDE and e.in_reach(p) and abs(p[2] - (0.8 + 0.0225)) < 0.002
        stages = [s for s in seen if s is not None]
        assert ("turn", False) in stages and ("lands", False) in stages  # turned and landed with the weld off
        # the robot handed it over 3 times; a block that came to rest leaning on the other one h1 picked up
        # from the table and put back (touching it)
        moves = [(t["from"], t["to"]) for t in e.transfers]
        assert moves.count(("robot", "h1")) == 3 and set(moves) <= {("robot", "h1"), ("table", "h1")}
        assert all(t["gap_m"] <= 0.0 for t in e.transfers)
        assert max(e.penetrations) <= 0.003 and not e.safety_events
    finally:
        env.close()


def refusing_task() -> TaskSpec:
    """2 red blocks for one sub-goal, but h2 dislikes red: every red handed over is refused."""
    return TaskSpec.from_dict({"name": "refusals", "blocks": {"red": 2, "blue": 1},
                               "subgoals": [{"name": "tower", "needs": [{"colors": ["red"], "count": 2}]}],
                               "order": ["tower"], "horizon": 10,
                               "h1": {"drop_repeat": 0.0, "drop_switch": 0.0, "hesitate": 0.0, "mispass": 0.0},
                               "h2": {"alt_order": ["tower"], "loyalty": 1.0, "disliked": ["red"], "pickiness": 0.9999}})


def test_a_refusal_is_offered_pushed_back_by_h2_and_put_down():
    """A refusal is a visible hand-back: h1 offers the block at the pass point, h2's palm comes down on it
    (touching, no weld: h1 still holds it) and pushes it back toward h1's side, in contact every control
    step of the push; then h1 puts it down on the robot's side. No change of holder but the robot's to h1,
    no contact deeper than 3 mm, no human-robot contact."""
    from hhrc_suite.environments import human_acts
    from hhrc_suite.environments.human_acts import PASS_POS

    assert human_acts.HAND_BACK  # the default (HHRC_HAND_BACK=0: the put-down without an offer)
    env = gym.make("hhrc/Build-v0", task=refusing_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        seen, during_push, recs = [], [], {}

        def hook(s):
            sc = s.script
            st = sc.stages[sc.stage_index].name if sc is not None and not sc.done else None
            seen.append(st)
            if getattr(sc, "refusal", None) is not None:
                recs[id(sc)] = sc.refusal
            if st == "pushes_back":
                during_push.append((s.h1.holding, s.h2.holding, s.scene.block_pos(sc.block).copy()))
        env.unwrapped.on_control_step = hook
        o, r, term, trunc, info = env.step(COLOR_INDEX["red"])
        assert info["outcome"] == "refused" and info["physical_failure"] is None, info["physics"]["failures"]
        order = [st for k, st in enumerate(seen) if st is not None and (k == 0 or seen[k - 1] != st)]
        want = ["offer", "h2_reaches", "h2_declines", "pushes_back", "h2_lets_it_be", "let_go"]
        assert [st for st in order if st in want] == want, order
        i = info["physics"]["primitives"]["block"]["index"]
        name = e.blocks[i].name
        assert during_push and all(h1 == name and h2 is None for h1, h2, _ in during_push)
        # pushed back: from the pass point at least 5 cm toward h1's hand-over pose
        away = [np.linalg.norm(p[:2] - PASS_POS[:2]) for _, _, p in during_push]
        assert away[-1] > away[0] + 0.05, away
        (rec,) = recs.values()  # h2's palm on the block every control step of the push, pressing on it
        assert rec["touched"] and len(rec["push_gap_m"]) >= 10
        assert max(rec["push_gap_m"]) < 0.0 and min(rec["push_force_n"]) > 1.0
        assert [(t["from"], t["to"]) for t in e.transfers] == [("robot", "h1")]
        p = e.scene.block_pos(i)
        assert e.block_state[i] == ROBOT_SIDE and e.in_reach(p) and abs(p[2] - (0.8 + 0.0225)) < 0.002
        assert max(e.penetrations) <= 0.003 and not e.safety_events
    finally:
        env.close()


def test_h2_carries_the_block_palm_up_resting_on_its_palm(monkeypatch):
    """h2 takes the block from above (palm down, touching it), lifts it, turns its hand palm up so the block
    rests on its palm, carries it over the towers, and turns palm down again only over the part's place,
    to set it down: in the carry the block lies on h2's upturned palm, touching it, every control step."""
    from hhrc_suite.environments import human_acts

    monkeypatch.setattr(human_acts, "H2_PALM_UP", True)  # the default; set so the test holds under HHRC_H2_PALM_UP=0
    env = gym.make("hhrc/Build-v0", task=mistake_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        carry, seen = [], []

        def hook(s):
            sc = s.script
            st = sc.stages[sc.stage_index].name if sc is not None and not sc.done else None
            seen.append(st)
            if st == "carry" and sc.name == "place":
                i = sc.block
                carry.append((s.h2.holding == s.blocks[i].name, float(s.h2.hand_xmat[2, 2]), s.hand_touch("h2", i)[0],
                              float(s.scene.block_pos(i)[2] - s.h2.palm_pos[2])))
            if st == "set_down" and sc.name == "place":  # the block's top face level as it is let go
                set_down_z.append(float(s.scene.block_xmat(sc.block)[2, 2]))
        set_down_z = []
        env.unwrapped.on_control_step = hook
        o, r, term, trunc, info = env.step(COLOR_INDEX["red"])
        assert info["outcome"] == "placed" and info["physical_failure"] is None, info["physics"]["failures"]
        order = [st for k, st in enumerate(seen) if st is not None and (k == 0 or seen[k - 1] != st)]
        want = ["take", "h2_lifts", "h2_turns_up", "carry", "h2_turns_down", "lower", "set_down"]
        assert [st for st in order if st in want] == want, order
        assert len(carry) >= 8
        for holding, zz, gap, above in carry:  # held, palm up, touching, the block over the palm
            assert holding and zz > 0.9 and gap < 0.0 and above > 0.02
        # held flush on the palm (hands.flush_on_palm): set down flat, not on an edge (4-5 deg tilted before)
        assert set_down_z and min(set_down_z) > np.cos(np.radians(0.5))
        assert e.subgoals_built() == [1] and max(e.penetrations) <= 0.003 and not e.safety_events
    finally:
        env.close()


def test_the_fumbling_hand_turns_back_palm_up_clear_of_the_gripper():
    """Turned over beside the gripper's home, h1's thumb rises ~8 cm as it turns palm up again (hhrc-v2 oracle
    tasks: into the gripper's finger, 13-50 N): it turns back at least TURN_BACK_CLEAR from it (xy), straight out."""
    from hhrc_suite.environments.human_fumble import TURN_BACK_CLEAR, clear_of

    grip = np.array([-0.12, -0.006])
    p = clear_of(grip, [-0.093, -0.132, 0.923], TURN_BACK_CLEAR)
    assert np.linalg.norm(p[:2] - grip) == pytest.approx(TURN_BACK_CLEAR) and p[2] == pytest.approx(0.923)
    u, v = p[:2] - grip, np.array([-0.093, -0.132]) - grip
    assert np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v) == pytest.approx(1.0)
    far = [0.1, -0.3, 0.9]
    assert np.allclose(clear_of(grip, far, TURN_BACK_CLEAR), far)


def test_a_turn_raised_by_a_neighbour_under_the_thumb_side_comes_down_as_it_turns():
    """A neighbour under the palm-up hand's thumb side (task seed 2, task 14: it rises as the palm turns) raised the
    whole turn 2.5 cm, and the block left the palm ~8 cm over its resting height and hit the table corner first
    (3.9 mm): the turn now starts as high as the palm-up hand needs and ends as low as the turned one does, every
    part clear of the table and the neighbour's top at every phase of the way."""
    from hhrc_suite.environments import human_fumble as hf
    from hhrc_suite.models.hands import slerp

    origin_xy = np.array([-0.0439, -0.1739])
    neighbour = origin_xy + np.array([-0.043, 0.084])
    side = np.array([-np.sin(hf.H1_YAW), np.cos(hf.H1_YAW)])
    spot = origin_xy + hf.FUMBLE_AIM * side
    origin, low = hf.fumble_pose(spot, neighbours=[neighbour]), hf.fumble_pose(spot)
    assert origin[2] > low[2] + 0.02  # the palm-up hand is over the neighbour
    start, end = hf.turn_heights(origin, [neighbour])
    assert start[2] == pytest.approx(origin[2]) and end[2] == pytest.approx(low[2], abs=1e-3)
    assert np.allclose(start[:2], origin[:2]) and np.allclose(end[:2], origin[:2])
    q0, q1 = hf.level_quat(), hf.rolled_quat()
    for s in np.linspace(0.0, 1.0, 201):
        need = hf._height_over(slerp(q0, q1, s), origin[:2], np.array([neighbour]))
        assert start[2] + s * (end[2] - start[2]) >= need - 1e-4, s
    # a neighbour under the turned palm: the turn ends over it, as before (turn_start)
    under = origin_xy + np.array([0.007, -0.013])
    raised = hf.fumble_pose(spot, neighbours=[under])
    start, end = hf.turn_heights(raised, [under])
    assert end[2] == pytest.approx(raised[2]) and np.allclose(start, hf.turn_start(raised, [under]))



def _deepest_landing(env, deepest_substep_contact, height: float) -> float:
    """Block 0 let fall flat from ``height`` (its bottom over the table, m) at rest where it lay, the arm held
    still: the deepest contact (m) of any substep (a wrapper on the sim's ``step2``) until it settles."""
    from hhrc_suite.models.arenas import TABLE_TOP_Z
    from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

    env.reset()
    p = env.scene.block_pos(0)
    env.sim.data.set_joint_qpos(env.scene.blocks[0].joints[0], [p[0], p[1], TABLE_TOP_Z + BLOCK_HALF_SIZE + height, 1, 0, 0, 0])
    env.sim.data.set_joint_qvel(env.scene.blocks[0].joints[0], np.zeros(6))
    env.sim.forward()
    return deepest_substep_contact(env, 12)


@pytest.mark.slow
def test_a_block_falling_onto_the_table_lands_within_3_mm(monkeypatch, deepest_substep_contact):
    """A block falling 6-6.5 cm (1.1 m/s, as h1's fumbled blocks) onto the table: MuJoCo finds the contact
    only once the block overlaps the table, up to v * dt deep in its first substep (at 4 ms, 4.4 mm) whatever
    the contact's stiffness. A control step that starts with a block in free flight runs at half the
    timestep, the table's and blocks' contacts at half the time constant (scene.fine_substeps): every
    substep's deepest contact within 3 mm at 5 heights 1 mm apart; at the env's timestep over 3 mm at one."""
    import robosuite

    import hhrc_suite.environments.build_physics as bp
    from hhrc_suite.environments.symbolic import as_spec

    env = robosuite.make("HHRCBuild", robots="Panda", task=as_spec("two-towers"), seed=0)
    try:
        heights = [0.060 + 0.001 * k for k in range(5)]
        fine = [_deepest_landing(env, deepest_substep_contact, h) for h in heights]
        monkeypatch.setattr(bp, "FINE_FLIGHT", False)
        coarse = [_deepest_landing(env, deepest_substep_contact, h) for h in heights]
    finally:
        env.close()
    assert max(fine) <= 0.003, np.round(np.array(fine) * 1000, 2)
    assert max(coarse) > 0.003, np.round(np.array(coarse) * 1000, 2)
