"""Scripted expert: solves each task, grasps around steps 45-65, and recovers from other tasks' states."""

import pytest

pytestmark = pytest.mark.sim
pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def world():
    from sim_bridge.world import SimWorld

    w = SimWorld(render=False)
    yield w
    w.close()


def run(world, expert, task, steps=180):
    for _ in range(steps):
        world.step(expert.act(world))
        if expert.phase == "DONE":
            break


@pytest.mark.parametrize("task", ["button", "plate", "shelf", "corn"])
@pytest.mark.parametrize("init_index", [1, 6])
def test_expert_solves_task(world, task, init_index):
    from sim_bridge.expert import ScriptedExpert

    world.reset(task, init_index, 3)
    e = ScriptedExpert()
    e.reset(task)
    run(world, e, task)
    assert world.success(task)
    assert world.step_count <= 160
    if task != "button":
        assert 40 <= e.grasp_step <= 70


def test_corn_grasp_yaw_makes_every_corn_demo_turn_the_same_way(world):
    """The cob lies along world y (+/- 0.3 rad) and the TCP starts along world x: the default expert
    turns to the nearer of the two yaws across the cob, so scenes on either side of 90 deg turn
    opposite ways; with ``corn_grasp_yaw`` = pi/2 every scene turns counter-clockwise to a TCP yaw
    near +pi/2, and still succeeds."""
    import math

    from sim_bridge.expert import ExpertConfig, ScriptedExpert, tcp_yaw

    def grasp_yaw_and_success(cfg, init_index):
        world.reset("corn", init_index, 0)
        e = ScriptedExpert(cfg)
        e.reset("corn")
        yaw = None
        for _ in range(180):
            world.step(e.act(world))
            if yaw is None and e.grasp_step is not None:
                yaw = tcp_yaw(world.ee_pose()[1])
            if e.phase == "DONE":
                break
        return yaw, world.success("corn")

    default = [grasp_yaw_and_success(ExpertConfig(), k) for k in (0, 4)]
    assert default[0][0] > 0 > default[1][0]  # look-alike scenes, opposite turns
    for k in (0, 4, 6):
        yaw, success = grasp_yaw_and_success(ExpertConfig(corn_grasp_yaw=math.pi / 2), k)
        assert success and abs(yaw - math.pi / 2) < 0.5


def test_expert_pushes_on_after_the_button_latched(world):
    """The lift comes ``press_hold_steps`` steps after the latch, with the cap pushed further down
    than it was when it latched (a policy that lifts a step early still presses)."""
    from sim_bridge.expert import ScriptedExpert

    world.reset("button", 4, 3)
    e = ScriptedExpert()
    e.reset("button")
    rest_z = world.object_pose("button")[0][2]
    phases, cap_drop = [], []
    for _ in range(120):
        world.step(e.act(world))
        phases.append(e.phase)
        cap_drop.append(rest_z - world.object_pose("button")[0][2])
        if e.phase == "DEPART":
            break
    latch = phases.index("PRESS") - 1  # the step whose motion latched the cap (seen by the next act)
    assert phases.count("PRESS") == e.cfg.press_hold_steps and phases[-1] == "DEPART"
    assert cap_drop[latch] > world.layout.success["button_pressed_travel"]
    assert cap_drop[-2] > cap_drop[latch] + 0.001  # pushed on by more than a millimetre before the lift


def test_expert_starts_mid_task_holding_the_wrong_object(world):
    """Switch corn -> plate right after the corn is lifted: release it, then do the plate task."""
    from sim_bridge.expert import ScriptedExpert

    world.reset("corn", 0, 0)
    e = ScriptedExpert()
    e.reset("corn")
    for _ in range(120):
        world.step(e.act(world))
        if e.phase == "CARRY":
            break
    assert world.held_object() == "corn"
    e2 = ScriptedExpert()
    e2.reset("plate")
    run(world, e2, "plate", steps=200)
    assert world.success("plate")


def test_expert_starts_holding_the_right_object(world):
    """Switch plate -> shelf while the bowl is held: carries it on to the shelf without re-grasp."""
    from sim_bridge.expert import ScriptedExpert

    world.reset("plate", 4, 1)
    e = ScriptedExpert()
    e.reset("plate")
    for _ in range(120):
        world.step(e.act(world))
        if e.phase == "CARRY":
            break
    e2 = ScriptedExpert()
    e2.reset("shelf")
    run(world, e2, "shelf", steps=150)
    assert e2.grasp_step is None  # never re-grasped
    assert world.success("shelf") and not world.success("plate")
