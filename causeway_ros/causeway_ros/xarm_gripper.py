"""The xArm Gripper for the xarm_driver (no ROS): the drive_joint ↔ SDK pulse mapping and the
gripper's JTC channel.

Mapping (xArm Gripper, SDK ``set_gripper_position`` pulses): drive_joint 0 rad (open) ↔ 850
pulses, 0.85 rad (closed) ↔ 0 pulses, linear: ``pulse = 850 − 1000·drive_joint`` — the same
conversion xarm_ros2's xarm_driver uses (``|max_pos − 1000·position|`` with max_pos 850).

:class:`GripperCommander` — gripper targets (pulses) at the gripper rate, sent only on change.
"""

from __future__ import annotations

import math

import numpy as np

from causeway_ros.xarm_trajectory import TrajectoryChannel

GRIPPER_JOINT = "drive_joint"
DRIVE_JOINT_OPEN_RAD = 0.0
DRIVE_JOINT_CLOSED_RAD = 0.85
GRIPPER_OPEN_PULSE = 850.0  # xArm Gripper: 850 = fully open
GRIPPER_CLOSED_PULSE = 0.0  # ... 0 = closed (the SDK accepts down to -10)
PULSES_PER_RAD = (GRIPPER_OPEN_PULSE - GRIPPER_CLOSED_PULSE) / (DRIVE_JOINT_CLOSED_RAD - DRIVE_JOINT_OPEN_RAD)  # 1000


def drive_joint_to_pulse(drive_joint_rad: float) -> float:
    """SDK gripper target (pulses) for a drive_joint angle (rad): 0 rad → 850 (open), 0.85 rad → 0 (closed)."""
    if not math.isfinite(drive_joint_rad):
        raise ValueError(f"drive_joint must be finite, got {drive_joint_rad}")
    clipped = min(max(float(drive_joint_rad), DRIVE_JOINT_OPEN_RAD), DRIVE_JOINT_CLOSED_RAD)
    return round(GRIPPER_OPEN_PULSE - PULSES_PER_RAD * (clipped - DRIVE_JOINT_OPEN_RAD), 3)


def pulse_to_drive_joint(pulse: float) -> float:
    """drive_joint (rad, clipped to [0, 0.85]) from the SDK's gripper position (pulses)."""
    if not math.isfinite(pulse):
        raise ValueError(f"gripper pulse must be finite, got {pulse}")
    rad = DRIVE_JOINT_OPEN_RAD + (GRIPPER_OPEN_PULSE - float(pulse)) / PULSES_PER_RAD
    return min(max(rad, DRIVE_JOINT_OPEN_RAD), DRIVE_JOINT_CLOSED_RAD)


class GripperCommander:
    """Gripper targets (SDK pulses) at the gripper rate, sent only when they change by the deadband.

    JTC semantics on drive_joint; a trajectory gone stale holds the gripper where it is measured,
    by commanding that position once.
    """

    def __init__(self, stale_command_s: float, deadband_pulse: float):
        self.channel = TrajectoryChannel(
            (GRIPPER_JOINT,), [DRIVE_JOINT_OPEN_RAD], [DRIVE_JOINT_CLOSED_RAD], stale_command_s
        )
        self.deadband_pulse = float(deadband_pulse)
        self.setpoint = np.array([DRIVE_JOINT_OPEN_RAD])
        self.last_sent_pulse: float | None = None
        self._hold_sent_for: str | None = None

    def on_trajectory(self, joint_names, points, now: float, measured_drive_joint: float | None,
                      start_time: float | None = None) -> None:
        start = self.setpoint
        if measured_drive_joint is not None and not self.channel.active:
            start = np.array([measured_drive_joint])
        self.channel.accept(joint_names, points, now, start=start, start_time=start_time)
        self.setpoint = start
        self._hold_sent_for = None

    def tick(self, now: float, measured_pulse: float | None) -> float | None:
        """Pulse target to send now, or None (nothing new)."""
        desired = self.channel.sample(now)
        if desired is None:
            reason = self.channel.hold_reason
            if reason == "stale_commands" and measured_pulse is not None \
                    and self._hold_sent_for != reason:
                self._hold_sent_for = reason
                if self.last_sent_pulse is not None and abs(self.last_sent_pulse - measured_pulse) > self.deadband_pulse:
                    hold_pulse = float(round(measured_pulse))
                    self.setpoint = np.array([pulse_to_drive_joint(hold_pulse)])
                    self.last_sent_pulse = hold_pulse
                    return hold_pulse
            return None
        self.setpoint = desired
        pulse = float(round(drive_joint_to_pulse(float(desired[0]))))  # the SDK sends whole pulses
        if self.channel.finished(now) and self.last_sent_pulse == pulse:
            self.channel.hold("idle")  # final target sent: nothing new
            return None
        if self.last_sent_pulse is None or abs(pulse - self.last_sent_pulse) >= self.deadband_pulse \
                or (self.channel.finished(now) and pulse != self.last_sent_pulse):
            self.last_sent_pulse = pulse
            return pulse
        return None
