"""The launch files of causeway_ros, without ROS's launch tools (not installed here).

Each file is run with stand-ins for ``launch`` / ``launch_ros`` that record what it declares: its
arguments (names, defaults, choices), its nodes (package, executable, parameters, condition). The
names it imports must be ones Jazzy's launch exports, and every node must be an executable a
package here installs. robot.launch.py starts scene_publisher on the committed scene file when
``objects`` is ``scene`` (the default), tag_localizer when it is ``tags``."""

from __future__ import annotations

import ast
import importlib.util
import sys
import types
from pathlib import Path

import pytest

from causeway_core.paths import REPO_ROOT, hardware_config_dir

LAUNCH = REPO_ROOT / "causeway_ros" / "launch"
# What Jazzy's launch / launch_ros export that these files may use (launch 3.4, launch_ros 0.26).
JAZZY_API = {
    "launch": {"LaunchDescription"},
    "launch.actions": {"DeclareLaunchArgument", "GroupAction", "IncludeLaunchDescription", "SetLaunchConfiguration"},
    "launch.conditions": {"IfCondition", "UnlessCondition"},
    "launch.substitutions": {"EqualsSubstitution", "LaunchConfiguration", "PathJoinSubstitution", "PythonExpression",
                             "NotEqualsSubstitution"},
    "launch_ros.actions": {"Node"},
    "ament_index_python.packages": {"get_package_share_directory"},
}


class Rec:
    """A recorded constructor call."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs

    def __eq__(self, other):
        return type(self) is type(other) and self.args == other.args and self.kwargs == other.kwargs

    def __repr__(self):
        return f"{type(self).__name__}{self.args}{self.kwargs}"


def _stubs() -> dict[str, types.ModuleType]:
    mods = {}
    for name, names in JAZZY_API.items():
        mod = types.ModuleType(name)
        for attr in names:
            setattr(mod, attr, type(attr, (Rec,), {}))
        mods[name] = mod
    mods["ament_index_python.packages"].get_package_share_directory = \
        lambda pkg: str(hardware_config_dir()) if pkg == "hardware_config" else f"/share/{pkg}"
    mods["launch_ros"] = types.ModuleType("launch_ros")
    mods["ament_index_python"] = types.ModuleType("ament_index_python")
    return mods


def _run(path: Path, monkeypatch):
    stubs = _stubs()
    for name, mod in stubs.items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    entities = description.args[0]
    args = {e.args[0]: e.kwargs for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    nodes = {e.kwargs["executable"]: e.kwargs for e in entities if type(e).__name__ == "Node"}
    return stubs, args, nodes


def _console_scripts(setup_py: Path) -> set[str]:
    tree = ast.parse(setup_py.read_text())
    scripts = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and k.value == "console_scripts":
                    scripts |= {ast.literal_eval(e).split("=")[0].strip() for e in v.elts}
    return scripts


INSTALLED = {"causeway_ros": _console_scripts(REPO_ROOT / "causeway_ros" / "setup.py"),
             "sim_bridge": _console_scripts(REPO_ROOT / "sim_bridge" / "setup.py")}


@pytest.mark.parametrize("path", sorted(LAUNCH.glob("*.launch.py")), ids=lambda p: p.name)
def test_a_launch_file_imports_only_jazzy_api_and_starts_installed_executables(path, monkeypatch):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module.split(".")[0] in ("launch", "launch_ros", "ament_index_python"):
            unknown = {a.name for a in node.names} - JAZZY_API.get(node.module, set())
            assert not unknown, f"{path.name} imports {unknown} from {node.module}"
    _, _, nodes = _run(path, monkeypatch)
    assert nodes
    for exe, kw in nodes.items():
        assert exe in INSTALLED[kw["package"]], f"{kw['package']} installs no {exe}"


def test_robot_launch_starts_the_scene_publisher_on_the_scene_file_by_default(monkeypatch):
    from causeway_core.scene import load_scene

    stubs, args, nodes = _run(LAUNCH / "robot.launch.py", monkeypatch)
    assert set(args) == {"policy", "driver", "record", "objects", "scene_file", "tag_camera", "tag_image_topic"}
    assert args["objects"]["default_value"] == "scene" and "scene" in args["objects"]["choices"]
    scene_file = Path(args["scene_file"]["default_value"])
    assert scene_file == hardware_config_dir() / "config" / "scene.yaml"
    assert load_scene(scene_file).objects  # the default file passes the publisher's checks
    pub = nodes["scene_publisher"]
    lc = stubs["launch.substitutions"].LaunchConfiguration
    assert pub["package"] == "causeway_ros"
    assert pub["parameters"] == [{"scene_file": lc("scene_file")}]
    cond = pub["condition"]
    assert type(cond).__name__ == "IfCondition"
    assert cond.args == (stubs["launch.substitutions"].EqualsSubstitution(lc("objects"), "scene"),)
    assert set(nodes) == {"policy_node", "xarm_driver", "recorder", "scene_publisher", "tag_localizer"}
    tags = nodes["tag_localizer"]
    assert tags["condition"].args == (stubs["launch.substitutions"].EqualsSubstitution(lc("objects"), "tags"),)
    assert tags["parameters"] == [{"camera": lc("tag_camera"), "image_topic": lc("tag_image_topic")}]
    assert args["tag_image_topic"]["default_value"] == ""  # tag_localizer's own: /camera/<camera>/image_raw
    assert args["tag_camera"]["default_value"] == "front" and set(args["tag_camera"]["choices"]) == {"front", "wrist"}


def test_sim_launch_can_run_the_scene_publisher_or_the_tag_localizer_in_place_of_the_ground_truth(monkeypatch):
    stubs, args, nodes = _run(LAUNCH / "sim.launch.py", monkeypatch)
    subs = stubs["launch.substitutions"]
    lc = subs.LaunchConfiguration
    assert args["objects"]["default_value"] == "ground_truth"
    assert set(args["objects"]["choices"]) == {"ground_truth", "scene", "tags"}
    sim = nodes["sim_node"]["parameters"][0]
    assert sim["ground_truth_objects"] == subs.EqualsSubstitution(lc("objects"), "ground_truth")
    assert sim["tag_stream_rate_hz"] == subs.PythonExpression(["2.0 if '", lc("objects"), "' == 'tags' else 0.0"])
    tags = nodes["tag_localizer"]
    assert tags["condition"].args == (subs.EqualsSubstitution(lc("objects"), "tags"),)
    assert tags["parameters"] == [{"camera": lc("tag_camera"), "image_topic": ["/camera/", lc("tag_camera"), "_hd/image_raw"],
                                   "use_sim_time": True}]
    assert sim["tag_stream_camera"] == lc("tag_camera")
    assert sim["tag_stream_size"] == subs.PythonExpression(["1600 if '", lc("tag_camera"), "' == 'front' else 800"])
    pub = nodes["scene_publisher"]
    assert pub["condition"].args == (subs.EqualsSubstitution(lc("objects"), "scene"),)
    assert pub["parameters"] == [{"scene_file": lc("scene_file"), "use_sim_time": True}]


def test_robot_launch_runs_each_node_under_its_sros2_enclave(monkeypatch):
    """The enclave a node's keystore entry is made for (security.ENCLAVES, policy.xml), the same
    one ``causeway bringup`` passes."""
    from causeway_ros.processes import ros_args
    from causeway_ros.security import ENCLAVES, load_policy

    _, _, nodes = _run(LAUNCH / "robot.launch.py", monkeypatch)
    policy = load_policy()
    for exe, kw in nodes.items():
        assert kw["ros_arguments"] == ["--enclave", ENCLAVES[exe]], exe
        assert ENCLAVES[exe] in policy, f"{exe}'s enclave has no grants in policy.xml"
    assert ros_args({}, enclave=ENCLAVES["policy_node"])[:3] == ["--ros-args", "--enclave", "/causeway/policy_node"]
