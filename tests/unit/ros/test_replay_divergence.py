"""``causeway replay --policy`` pieces without a bag or a policy: the per-chunk noise seed, how the
bag's status is read (chunk swaps, instruction times) and the pass/fail rule of the report."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from causeway_core.controller import chunk_seed


def test_chunk_seed_is_a_fixed_mix_of_base_and_chunk_number():
    seeds = {chunk_seed(b, n) for b in (0, 1, -3) for n in range(50)}
    assert len(seeds) == 150  # no collisions on a small grid
    assert all(0 <= s < 2**62 for s in seeds)
    # Pinned: recorded bags are re-decoded with these seeds, so the mix must never change.
    assert chunk_seed(0, 7) == 960798537932719597
    with pytest.raises(ValueError, match="chunk_number"):
        chunk_seed(0, -1)


def test_tick_grid_takes_a_late_command_as_its_own_tick_and_fills_only_silent_ticks():
    """A command logged 60 ms late (loaded CPU) is its own grid slot's; the node's silent ticks
    (before the first command, during a hold) are filled on the on-time grid."""
    from causeway_ros.bag.timeline import tick_times

    dt = 0.1
    jitter = np.random.default_rng(0).uniform(0.0, 0.008, 40)  # logged 0-8 ms after the grid time
    grid = 5.003 + dt * np.arange(40)
    sent = grid + jitter
    sent[12] += 0.06  # a late tick: 160 ms after the one before, 40 ms before the next
    silent = {20, 21, 22}  # a hold: the node sent nothing on these ticks
    arm = [float(t) for i, t in enumerate(sent) if i not in silent]
    ticks = tick_times(arm, t_first=4.8, t_last=float(grid[-1]) + 0.01, dt=dt)
    filled = [t for t, recorded in ticks if not recorded]
    assert [t for t, recorded in ticks if recorded] == arm
    assert len(filled) == 2 + len(silent)  # 4.803 and 4.903 before the first command, and the hold
    assert filled[:2] == pytest.approx([4.803, 4.903], abs=0.005)
    assert filled[2:] == pytest.approx([grid[i] for i in sorted(silent)], abs=0.005)


def test_an_instruction_whose_echo_the_recorder_missed_is_named():
    """The node echoes an instruction before it can command for it; commands logged between the
    message and the first status showing it mean that status is not the echo."""
    from causeway_ros.bag.timeline import missed_echoes

    messages = [(1.0, "press the button")]
    echoed = [(1.004, _status(0)), (1.5, _status(1))]
    late = [(1.5, _status(1))]  # the recorder's status subscription matched after the first commands
    commands = [1.21, 1.31, 1.41, 1.51]
    assert missed_echoes(echoed, messages, commands, lag_s=0.2) == []
    assert missed_echoes(late, messages, commands, lag_s=0.2) == [(1.0, "press the button", 3)]
    assert missed_echoes(late, messages, [1.15, 1.51], lag_s=0.2) == []  # within the recorder's lag
    assert missed_echoes([(0.5, _status(0, instruction="put the bowl on the plate"))], messages, commands, 0.2) == []


def _status(chunk_index, latency=0.0, o2c=0.0, instruction="press the button", message="", mode="causeway"):
    return SimpleNamespace(chunk_index=chunk_index, decode_latency=latency, observation_to_command=o2c,
                           instruction=instruction, message=message, mode=mode, phase="PREPOINT")


def test_chunk_swaps_take_latency_from_the_status_that_does_not_race_the_swap():
    from causeway_ros.bag.timeline import chunk_swaps

    status = [(0.0, _status(0)),
              (1.00, _status(1, latency=0.05)),          # chunk 1 swapped in at 1.00 s
              (1.50, _status(1, latency=0.05, o2c=0.12)),
              (1.90, _status(2, latency=0.05)),          # periodic status racing the swap: old latency
              (1.91, _status(2, latency=0.20)),          # the swap's own status
              (2.40, _status(2, latency=0.20, o2c=0.3))]
    arm = [1.05, 1.15, 1.25, 1.95, 2.05]
    gripper = [t + 0.001 for t in arm]
    s1, s2 = chunk_swaps(status, arm, gripper)
    assert (s1.t, s1.start) == (1.00, pytest.approx(0.95))
    assert s1.obs_stamp == pytest.approx(1.051 - 0.12)  # first command's gripper message - o2c
    assert (s2.t, s2.start, s2.status.decode_latency) == (1.90, pytest.approx(1.70), 0.20)
    assert s2.obs_stamp == pytest.approx(1.951 - 0.3)


def test_chunk_swap_on_a_commands_clock_step_has_two_candidate_stamps():
    from causeway_ros.bag.timeline import chunk_swaps

    status = [(0.0, _status(0)), (22.1, _status(1, latency=0.39)), (22.4, _status(1, latency=0.39, o2c=0.4))]
    arm = [22.0, 22.1, 22.2]  # sim time: the swap and a command share the 22.1 s step
    (swap,) = chunk_swaps(status, arm, arm)
    assert swap.stamp_candidates == pytest.approx((21.7, 21.8))
    assert swap.stamp_for(21.7) == pytest.approx(21.7)  # decoded from 21.7: 21.8 was not seen yet
    assert swap.stamp_for(21.9) == pytest.approx(21.8)


def test_instructions_at_the_nodes_echo_and_from_the_status_alone():
    from causeway_ros.bag.timeline import instructions_taken

    messages = [(5.00, "press the button")]
    status = [(1.0, _status(0, instruction="put the bowl on the shelf")),  # initial_instruction
              (3.0, _status(2, instruction="x" * 256, message="instruction of 600 characters rejected")),
              (3.5, _status(2, instruction="put the bowl on the shelf")),
              (5.02, _status(4, instruction="press the button"))]  # the echo of 5.00
    events, from_status = instructions_taken(status, messages)
    assert events == [(1.0, "put the bowl on the shelf"), (5.02, "press the button")]
    assert from_status == {1.0}


def _report(errors, unmatched=0, grip=None, tol=1e-3, input_gaps=0):
    from causeway_ros.bag.divergence import DivergenceReport, TickComparison

    ticks = TickComparison()
    for i, e in enumerate(errors):
        q = np.zeros(6)
        ticks.add(q, ("cmd", q + e, 0.5 + (grip[i] if grip else 0.0)), 0.5)
    for _ in range(unmatched):
        ticks.add(np.zeros(6), ("hold", "workspace"), None)
    return DivergenceReport.build(ticks, tol, 1e-3, bag="b", policy="p", recorded_policy="", same_checkpoint=None,
                                  parameters={}, chunk_timing="status", topic_counts={},
                                  chunks={"recorded": 0, "redecoded": 0, "plan_errors": 0}, input_gaps=input_gaps)


def test_a_failing_report_says_when_the_bag_lacks_inputs_the_node_had():
    gappy = _report([0.0] * 10 + [0.03] * 5, input_gaps=3)
    assert not gappy.passed and "at 3 ticks or decodes the node found its inputs fresh" in gappy.summary()
    assert _report([0.0] * 40, input_gaps=3).passed  # a hint to a failure, not a failure of its own
    assert not any("found its inputs fresh" in f for f in _report([0.0] * 10 + [0.03] * 5).failures)


def test_report_passes_at_most_five_percent_of_diverging_commands():
    assert _report([0.0] * 150 + [0.03] * 5 + [0.004] * 2).passed  # 7 of 157 (4.5 %): starved ticks
    failed = _report([0.0] * 148 + [0.01] * 9)  # 9 of 157
    assert not failed.passed and "9 of 157 commands diverge" in failed.failures[0]
    one_sided = _report([0.0] * 100, unmatched=6)  # commands the re-decode held: diverging too
    assert one_sided.diverging == 6 and not one_sided.passed
    assert not _report([]).passed  # nothing to compare is no pass
    grip = _report([0.0] * 10, grip=[0.0] * 9 + [0.2])  # 1 of 10
    assert grip.gripper_diverging == 1 and not grip.passed and "gripper" in grip.failures[0]
    assert grip.joint_error_rad["max"] == 0.0 and grip.gripper_error["max"] == pytest.approx(0.2)


def test_image_header_stamp_is_read_from_the_serialised_bytes_as_rclpy_writes_them():
    """The offline node judges camera frames by their header stamp as the live node does, without
    deserialising the pixels: the stamp read from the CDR bytes is rclpy's own."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Image

    from causeway_ros.bag.redecode import _cdr_header_stamp

    for sec, nanosec in ((0, 0), (12, 500_000_000), (1_766_400_000, 999_999_999)):
        img = Image(height=2, width=3, encoding="rgb8", step=9, data=bytes(range(18)))
        img.header.stamp.sec, img.header.stamp.nanosec = sec, nanosec
        data = serialize_message(img)
        assert _cdr_header_stamp(data) == pytest.approx(sec + 1e-9 * nanosec, abs=1e-9)
        assert deserialize_message(data, Image).header.stamp.sec == sec
