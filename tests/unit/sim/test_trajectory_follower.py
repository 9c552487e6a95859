"""JointTrajectoryController semantics of sim_bridge.trajectory (what sim_node and the real
xArm stack do with a JointTrajectory)."""

import numpy as np
import pytest

from sim_bridge.trajectory import TrajectoryFollower

J = ("a", "b")


def test_interpolates_from_current_setpoint_then_holds_last_point():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(10.0, J, [1.0, 2.0], [[1.0, 2.0], [3.0, 2.0]], measured=[0.0, 0.0])
    assert np.allclose(f.setpoint(10.0), [0.0, 0.0])
    assert np.allclose(f.setpoint(10.5), [0.5, 1.0])
    assert np.allclose(f.setpoint(11.5), [2.0, 2.0])
    assert np.allclose(f.setpoint(99.0), [3.0, 2.0])


def test_newer_trajectory_replaces_older_from_where_it_was():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, J, [1.0], [[2.0, 0.0]], measured=[0.0, 0.0])
    f.command(0.5, J, [1.0], [[0.0, 0.0]], measured=[0.9, 0.0])
    assert np.allclose(f.setpoint(0.5), [1.0, 0.0])  # the setpoint, not the measurement
    assert np.allclose(f.setpoint(1.0), [0.5, 0.0])


def test_joint_order_follows_names_and_empty_trajectory_holds_measured():
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    f.command(0.0, ("b", "a"), [1.0], [[5.0, 1.0]], measured=[0.0, 0.0])
    assert np.allclose(f.setpoint(1.0), [1.0, 5.0])
    f.command(0.4, J, [], [], measured=[0.3, 2.2])
    assert np.allclose(f.setpoint(5.0), [0.3, 2.2])


@pytest.mark.parametrize("names,times,points", [
    (("a",), [1.0], [[1.0]]),
    (J, [0.0], [[1.0, 1.0]]),
    (J, [1.0, 1.0], [[1.0, 1.0], [2.0, 2.0]]),
    (J, [1.0], [[np.nan, 1.0]]),
])
def test_malformed_trajectories_are_rejected(names, times, points):
    f = TrajectoryFollower(J, np.array([0.0, 0.0]))
    with pytest.raises(ValueError):
        f.command(0.0, names, times, points, measured=[0.0, 0.0])
    assert np.allclose(f.setpoint(1.0), [0.0, 0.0])
