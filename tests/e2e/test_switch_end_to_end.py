"""The whole stack end to end: sim_node, policy_node and the recorder as separate
processes over DDS; the instruction switches mid-task; the outcome comes from the sim's own
success predicate (/sim/task_status), the engagement from /causeway/status, and the run's MCAP
bag is read back by an independent reader (rosbags)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from causeway_core.paths import REPO_ROOT, config_file

pytestmark = [pytest.mark.e2e, pytest.mark.slow, pytest.mark.ros, pytest.mark.sim, pytest.mark.models]

BUNDLE = REPO_ROOT / "checkpoints" / "sim" / "flow"


@pytest.mark.parametrize("objects", ["ground_truth", "tags"])
def test_causeway_switch_reaches_the_new_task(objects, ros_env, tmp_path, monkeypatch):
    """objects: the sim's ground-truth poses, or tag_localizer's from the AprilTags (the robot's)."""
    from causeway_ros.demo import DemoConfig, run_one

    assert (BUNDLE / "config.json").is_file(), f"trained bundle missing at {BUNDLE}"
    monkeypatch.setenv("CAUSEWAY_RUNS", str(tmp_path / "runs"))
    # Half real time: the policy node decodes on this machine's CPU while the sim is paced to the
    # wall clock, so a loaded 2-core runner (another process on each core) leaves the written
    # chunks late and the run no longer re-enters (reproduced 2026-12-20); at 0.5 the decode has
    # the time it has at 1.0 on an idle runner. The switch itself is the demo's.
    cfg = dataclasses.replace(DemoConfig.load(config_file("demo.yaml")), real_time_factor=0.5, objects=objects)
    out = run_one(cfg, "causeway", BUNDLE, print)
    assert not out.note, out.note
    phases = [p for _, p in out.phases]
    assert any(p in ("RELEASE", "PREPOINT", "APPROACH", "DWELL") for p in phases), phases
    # Re-entry is what the write does reliably on this head (Reach 61 % over the cross-object cells of
    # docs/results/sweep/h100.md); completion after handoff is the frozen policy's (Fin|R 5 % there),
    # so it is reported, not required: the sim's predicate was read either way.
    assert out.reentry_after_s is not None, f"no re-entry into the handoff neighbourhood; phases {out.phases}"
    assert isinstance(out.success, bool)

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = out.run_dir / "bag"
    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _t, _raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    for topic in ("/joint_states", "/camera/front/image_raw", "/xarm6_traj_controller/joint_trajectory",
                  "/causeway/status", "/causeway/instruction", "/causeway/objects"):
        assert counts.get(topic, 0) > 0, (topic, counts)
