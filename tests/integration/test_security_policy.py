"""SROS2: hardware_config/security/policy.xml against the graph the robot-side stack creates.

The robot's processes are started as on the robot PC (``causeway bringup`` without ``--sim``:
policy_node — its gripper on xarm_ros2's GripperCommand action —, scene_publisher, recorder; the own
xarm_driver on the SDK double; status_monitor; tag_localizer, the other object source;
the operator verbs ``causeway instruct``, ``causeway arm``, ``causeway scene teach`` and
``causeway calibrate extrinsics``), each under its enclave, over real
DDS. A probe reads every node's publishers, subscriptions, services and clients from the ROS graph;
the policy must grant each node exactly those (nothing missing: the node would be denied on the
robot; nothing more: least privilege), and every node must sit in the enclave its process was
given. The PyPI Fast DDS has no security plugins, so enforcement itself is checked only on the
robot PC (scripts/make_keystore.sh); this test keeps the policy from drifting from the code.
The grants of a node's other configurations (ALTERNATIVES: tag_localizer on the wrist camera,
``causeway calibrate hand-eye``) are checked against those configurations' own graphs.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.ros, pytest.mark.models, pytest.mark.slow]

PROBE = "security_policy_probe"  # the test's own node, not the stack's


def _graph(node, name: str, ns: str = "/") -> dict[str, set[str]]:
    return {
        "publish": {t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)},
        "subscribe": {t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)},
        "reply": {s for s, _ in node.get_service_names_and_types_by_node(name, ns)},
        "request": {s for s, _ in node.get_client_names_and_types_by_node(name, ns)},
    }


def _settled_graph(node, executor, names: list[str], timeout: float = 120.0) -> dict[str, dict[str, set[str]]]:
    """Each node's graph once it has stayed the same for 3 s (entities appear as a node starts)."""
    deadline = time.monotonic() + timeout
    last, since = None, time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
        present = {n for n, _ns in node.get_node_names_and_namespaces()}
        now = {n: _graph(node, n) for n in names if n in present}
        if now != last:
            last, since = now, time.monotonic()
        elif len(now) == len(names) and time.monotonic() - since > 3.0:
            return now
    missing = sorted(set(names) - set(last or {}))
    raise AssertionError(f"graph did not settle within {timeout} s (nodes missing: {missing})")


def _probe(context):
    """The test's own node, spun by its own executor, in ``context`` (initialised)."""
    import rclpy

    probe = rclpy.create_node(PROBE, context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    return probe, executor


def _enclaves(node) -> dict[str, str]:
    """{node name: enclave} as the graph reports it."""
    return {name: enclave for name, _ns, enclave in node.get_node_names_and_namespaces_with_enclaves()}


# node name -> the executable (and so the enclave) it runs in
STACK = {"policy_node": "policy_node", "scene_publisher": "scene_publisher", "causeway_recorder": "recorder",
         "xarm_driver": "xarm_driver", "causeway_status_monitor": "status_monitor", "tag_localizer": "tag_localizer"}
OPERATORS = ["causeway_instruct", "causeway_arm", "causeway_scene_teach", "causeway_calibrate"]
# Granted for the other configuration of a node than the one this test runs: policy_node with the
# own driver (gripper_interface:=trajectory) publishes the gripper's JTC topic instead of calling
# xarm_ros2's GripperCommand action.
# tag_localizer with camera_info_source:=file serves the calibration file's intrinsics instead of
# subscribing to them; with camera:=wrist (robot.launch.py tag_camera:=wrist) it reads the wrist
# camera and, to pose it, /joint_states — as `causeway calibrate hand-eye` does.
WRIST = {"/camera/wrist/camera_info", "/camera/wrist/image_raw", "/joint_states"}
ALTERNATIVES = {("policy_node", "publish", "/xarm_gripper_traj_controller/joint_trajectory"),
                ("tag_localizer", "publish", "/camera/front/camera_info"),
                ("tag_localizer", "publish", "/camera/wrist/camera_info"),
                *{("tag_localizer", "subscribe", t) for t in WRIST},
                *{("causeway_calibrate", "subscribe", t) for t in WRIST}}


def stack_graph(dev_bundle: Path, ros_env: dict, tmp_path: Path):
    """({node: {publish, subscribe, reply, request}}, {node: enclave}) of the robot-side stack."""
    import rclpy

    from causeway_msgs.msg import Status
    from causeway_ros.bringup import StackSpec
    from causeway_ros.processes import node as node_process
    from causeway_ros.processes import stop_all
    from causeway_ros.security import ENCLAVES

    env = dict(ros_env, PYTHONPATH=f"{REPO / 'tests'}{os.pathsep}{ros_env.get('PYTHONPATH', '')}")
    # the gripper as on an arm under xarm_ros2 (its GripperCommand action; ALTERNATIVES)
    spec = StackSpec(policy=dev_bundle, run_dir=tmp_path / "run", sim=False,
                     extra_policy_params={"gripper_interface": "action"})
    procs = spec.nodes(env)
    procs.append(node_process("causeway_ros", "xarm_driver",
                              {"robot_ip": "192.0.2.10", "api_factory": "causeway_ros.xarm_api_double:RecordingXArmAPI"},
                              tmp_path / "run" / "logs", env))
    procs.append(node_process("causeway_ros", "status_monitor", {}, tmp_path / "run" / "logs", env))
    # the other source of /causeway/objects (objects:=tags), on the camera's own topics
    procs.append(node_process("causeway_ros", "tag_localizer", {}, tmp_path / "run" / "logs", env))
    for p in procs:
        assert ["--enclave", ENCLAVES[p.name]] == p.argv[p.argv.index("--ros-args") + 1:][:2], p.argv
    # The operator's verbs, which wait for their peers long enough to be seen in the graph.
    causeway = str(Path(sys.executable).parent / "causeway")
    operators = [subprocess.Popen([causeway, "instruct", "put the bowl on the plate", "--timeout", "60"], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
                 subprocess.Popen([causeway, "arm", "status", "--node", "/xarm_driver_absent", "--timeout", "60"],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
                 subprocess.Popen([causeway, "scene", "teach", "bowl", "--file", str(tmp_path / "scene.yaml"),
                                   "--timeout", "60"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
                 subprocess.Popen([causeway, "calibrate", "extrinsics", "--timeout", "60", "--dry-run"], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)]
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe, executor = _probe(context)
        graph = _settled_graph(probe, executor, OPERATORS, timeout=60)
        enclaves = _enclaves(probe)
        statuses = []
        probe.create_subscription(Status, "/causeway/status", statuses.append, 10)
        for p in procs:
            p.start()
        # policy_node creates its topics after loading the policy: its first status says it has
        deadline = time.monotonic() + 240
        while not statuses and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert statuses, "no /causeway/status from policy_node"
        graph.update(_settled_graph(probe, executor, list(STACK), timeout=120))
        enclaves.update(_enclaves(probe))
    finally:
        for op in operators:
            op.kill()
        stop_all(procs)
        rclpy.shutdown(context=context)
    # the arm verb's --node is a parameter: its clients' names are the driver's
    graph["causeway_arm"]["request"] = {s.replace("/xarm_driver_absent/", "/xarm_driver/")
                                        for s in graph["causeway_arm"]["request"]}
    return graph, enclaves


def test_the_policy_grants_each_node_exactly_what_it_uses(dev_bundle, ros_env, tmp_path):
    from causeway_ros.security import ENCLAVES, KINDS, load_policy

    policy = load_policy()
    graph, enclaves = stack_graph(dev_bundle, ros_env, tmp_path)
    expected_enclave = {**{n: ENCLAVES[exe] for n, exe in STACK.items()}, **{n: ENCLAVES["operator"] for n in OPERATORS}}
    problems = []
    for name, uses in sorted(graph.items()):
        if enclaves.get(name) != expected_enclave[name]:
            problems.append(f"{name} runs in enclave {enclaves.get(name)!r}, not {expected_enclave[name]!r}")
        grants = policy.get(expected_enclave[name], {}).get(f"/{name}")
        if grants is None:
            problems.append(f"policy.xml has no profile for /{name} in {expected_enclave[name]}")
            continue
        for kind in KINDS:
            granted = getattr(grants, kind)
            for missing in sorted(uses[kind] - granted):
                problems.append(f"/{name} {kind} {missing}: used, not granted")
            for extra in sorted(granted - uses[kind] - {n for node, k, n in ALTERNATIVES if (node, k) == (name, kind)}):
                problems.append(f"/{name} {kind} {extra}: granted, not used")
    profiled = {n for nodes in policy.values() for n in nodes}
    for extra in sorted(profiled - {f"/{n}" for n in graph}):
        problems.append(f"policy.xml profiles {extra}, which the stack does not run")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("camera_info_source", ["topic", "file"])
def test_the_wrist_configurations_use_what_their_alternatives_grant(camera_info_source, ros_env, tmp_path):
    """The wrist grants ALTERNATIVES excuses above are real: tag_localizer on the wrist camera (its
    camera_info read, or served from the file) and ``causeway calibrate hand-eye`` use them, and
    nothing the policy does not grant."""
    import rclpy

    from causeway_ros.processes import node as node_process
    from causeway_ros.processes import stop_all
    from causeway_ros.security import ENCLAVES, KINDS, load_policy

    policy = load_policy()
    procs = [node_process("causeway_ros", "tag_localizer", {"camera": "wrist", "camera_info_source": camera_info_source},
                          tmp_path / "logs", ros_env)]
    causeway = str(Path(sys.executable).parent / "causeway")
    verb = subprocess.Popen([causeway, "calibrate", "hand-eye", "--timeout", "60", "--dry-run"], env=ros_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe, executor = _probe(context)
        for p in procs:
            p.start()
        graph = _settled_graph(probe, executor, ["tag_localizer", "causeway_calibrate"], timeout=120)
    finally:
        verb.kill()
        stop_all(procs)
        rclpy.shutdown(context=context)
    info = "/camera/wrist/camera_info"
    expected = {("tag_localizer", "subscribe"): WRIST - ({info} if camera_info_source == "file" else set()),
                ("tag_localizer", "publish"): {info} if camera_info_source == "file" else set(),
                ("causeway_calibrate", "subscribe"): WRIST}
    problems = []
    for name, enclave in (("tag_localizer", ENCLAVES["tag_localizer"]), ("causeway_calibrate", ENCLAVES["operator"])):
        grants = policy[enclave][f"/{name}"]
        for kind in KINDS:
            for missing in sorted(graph[name][kind] - getattr(grants, kind)):
                problems.append(f"/{name} {kind} {missing}: used, not granted")
            for unused in sorted(expected.get((name, kind), set()) - graph[name][kind]):
                problems.append(f"/{name} {kind} {unused}: granted for this configuration, not used by it")
    assert not problems, "\n".join(problems)
