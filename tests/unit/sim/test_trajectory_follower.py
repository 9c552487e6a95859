"""JointTrajectoryController semantics of sim_bridge.trajectory (what sim_node and the real
xArm stack do with a JointTrajectory; the acceptance rules are causeway_core.jtc)."""

import numpy as np
import pytest

from sim_bridge.trajectory import TrajectoryFollower, TrajectoryRejected

J = ("a", "b")


def test_interpolates_from_current_setpoint_then_holds_last_point():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(10.0, J, [1.0, 2.0], [[1.0, 2.0], [3.0, 2.0]])
    assert np.allclose(f.setpoint(10.0), [0.0, 0.0])
    assert np.allclose(f.setpoint(10.5), [0.5, 1.0])
    assert np.allclose(f.setpoint(11.5), [2.0, 2.0])
    assert np.allclose(f.setpoint(99.0), [3.0, 2.0])


def test_newer_trajectory_replaces_older_from_where_it_was():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, J, [1.0], [[2.0, 0.0]])
    f.command(0.5, J, [1.0], [[0.0, 0.0]])
    assert np.allclose(f.setpoint(0.5), [1.0, 0.0])  # the setpoint, not the measurement
    assert np.allclose(f.setpoint(1.0), [0.5, 0.0])


def test_joint_order_follows_names_and_a_one_point_hold_stops_at_the_measured_joints():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, ("b", "a"), [1.0], [[5.0, 1.0]])
    assert np.allclose(f.setpoint(1.0), [1.0, 5.0])
    f.command(2.0, J, [4.0], [[9.0, 9.0]])
    f.command(2.4, J, [0.1], [[2.0, 6.0]])  # hold: the measured joints, reached in 0.1 s
    assert np.allclose(f.setpoint(2.4), [1.8, 5.4]) and np.allclose(f.setpoint(2.45), [1.9, 5.7])
    assert np.allclose(f.setpoint(2.5), [2.0, 6.0]) and np.allclose(f.setpoint(9.0), [2.0, 6.0])


def test_empty_trajectory_is_rejected_and_the_motion_continues_to_its_end():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, J, [1.0], [[1.0, 2.0]])
    with pytest.raises(TrajectoryRejected, match="Empty trajectory received"):
        f.command(0.4, J, [], [])
    assert np.allclose(f.setpoint(0.5), [0.5, 1.0]) and np.allclose(f.setpoint(3.0), [1.0, 2.0])


def test_header_stamp_is_the_start_and_zero_means_now():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(1.0, J, [1.0], [[2.0, 0.0]], start_time=2.0)  # due at 3.0, from the setpoint at receipt
    assert np.allclose(f.setpoint(2.0), [1.0, 0.0]) and np.allclose(f.setpoint(3.0), [2.0, 0.0])
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(1.0, J, [0.5, 1.5], [[1.0, 0.0], [3.0, 0.0]], start_time=0.0 + 0.5)  # point 1 due at 1.0: now
    assert np.allclose(f.setpoint(1.5), [2.0, 0.0])
    with pytest.raises(TrajectoryRejected, match="ends in the past"):
        f.command(5.0, J, [1.0], [[0.0, 0.0]], start_time=3.0)


@pytest.mark.parametrize("names,times,points,velocities,match", [
    (("a",), [1.0], [[1.0]], None, "don't match the controller joints"),  # partial goals not allowed
    (("a", "c"), [1.0], [[1.0, 1.0]], None, "Incoming joint c"),
    (("a", "a"), [1.0], [[1.0, 1.0]], None, "duplicate"),
    (J, [1.0, 1.0], [[1.0, 1.0], [2.0, 2.0]], None, "not strictly increasing"),
    (J, [1.0], [[1.0]], None, "Mismatch"),
    (J, [1.0], [[np.nan, 1.0]], None, "non-finite"),
    (J, [1.0], [[1.0, 1.0]], [[0.5, 0.0]], "Velocity of last trajectory point"),
])
def test_malformed_trajectories_are_rejected_and_change_nothing(names, times, points, velocities, match):
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, J, [2.0], [[2.0, 2.0]])
    with pytest.raises(TrajectoryRejected, match=match):
        f.command(0.5, names, times, points, velocities=velocities)
    assert np.allclose(f.setpoint(1.0), [1.0, 1.0]) and np.allclose(f.setpoint(2.0), [2.0, 2.0])


def test_first_point_at_zero_is_the_setpoint_now():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, J, [0.0, 1.0], [[1.0, 1.0], [2.0, 1.0]])
    assert np.allclose(f.setpoint(0.0), [1.0, 1.0]) and np.allclose(f.setpoint(0.5), [1.5, 1.0])
