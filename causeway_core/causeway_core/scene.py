"""Scene files: calibrated object poses of a cell, in ``link_base`` (``hardware_config/config/scene.yaml``).

One format serves three readers: ``causeway_ros scene_publisher`` (publishes the file on
``/causeway/objects`` on the robot), ``causeway scene teach`` (writes an object's position from the
TCP touching it) and ``causeway bundle --scene`` (the object poses of demonstrations recorded on
the robot, whose dataset carries joints only)::

    frame_id: link_base            # the only frame /causeway/objects is defined in
    objects:
      bowl:   {position: [0.418, 0.106, 0.022], orientation: [0.0, 0.0, 0.0, 1.0]}   # m; xyzw
      plate:  {position: [0.273, 0.290, 0.012], orientation: [0.0, 0.0, 0.0, 1.0]}

Object names are the task library's (``tasks.yaml``: every task's manipulated object and
destination). A file is refused, with the object and field named, when it names an unknown object,
misses a field, names an object twice, has a non-finite number, a quaternion whose norm is off 1 by more than
:data:`QUAT_NORM_TOLERANCE` (it is normalised when within), or a position outside the workspace
box of ``safety.yaml`` — in x and y; in z from the table (z = 0, safety.yaml) to the box's top,
since an object's centre on the table lies below the TCP's floor. Never a silently wrong pose.

Per-episode overrides (``causeway bundle --scene-overrides``) use the same object entries under
the episode index: ``episodes: {3: {bowl: {position: [...], orientation: [...]}}}``; an episode's
entry replaces those objects only.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

__all__ = ["FRAME_ID", "QUAT_NORM_TOLERANCE", "TABLE_Z", "ObjectPose", "Scene", "SceneError", "UniqueKeyLoader",
           "library_objects", "load_scene", "load_overrides", "number_list", "read_yaml", "scene_bounds", "taught",
           "unit_quaternion", "write_scene"]

FRAME_ID = "link_base"
#: |‖q‖ − 1| above this is an error (a typo, a missing digit); below it the quaternion is normalised.
QUAT_NORM_TOLERANCE = 1e-3
#: The table plane in link_base (safety.yaml: "table at z = 0"); objects rest on or above it.
TABLE_Z = 0.0
#: Slack below the table for a taught position (the TCP touching a flat object's top).
TABLE_SLACK_M = 0.005


class SceneError(ValueError):
    """A scene file that must not be used; the message names the file, object and field."""


class UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a key given twice in one mapping: the cell's files name objects
    as keys, and an object given twice would otherwise keep its last entry silently."""

    def construct_mapping(self, node, deep=False):
        keys = [self.construct_object(k, deep=deep) for k, _ in node.value]
        twice = sorted({str(k) for k in keys if keys.count(k) > 1})
        if twice:
            raise yaml.constructor.ConstructorError(
                None, None, f"{', '.join(twice)} given twice in one mapping", node.start_mark)
        return super().construct_mapping(node, deep=deep)


@dataclass(frozen=True)
class ObjectPose:
    position: np.ndarray  # (3,) m, link_base
    orientation: np.ndarray  # (4,) unit quaternion x, y, z, w

    def as_dict(self) -> dict:
        return {"position": [round(float(v), 6) for v in self.position],
                "orientation": [round(float(v), 6) for v in self.orientation]}


@dataclass(frozen=True)
class Scene:
    path: Path | None
    frame_id: str
    objects: dict[str, ObjectPose]

    def positions(self) -> dict[str, np.ndarray]:
        return {name: pose.position.copy() for name, pose in self.objects.items()}


def library_objects(library=None) -> tuple[str, ...]:
    """The object names of the task library (manipulated objects and destinations), in file order."""
    if library is None:
        from causeway_core.tasks import load_task_library

        library = load_task_library()
    names: list[str] = []
    for task in library.values():
        for name in (task.manipulated_object, task.destination):
            if name and name not in names:
                names.append(name)
    return tuple(names)


def scene_bounds(safety=None) -> tuple[tuple[float, float], ...]:
    """(x, y, z) ranges an object's position must lie in: safety.yaml's workspace box in x and y,
    from the table to the box's top in z."""
    if safety is None:
        from causeway_core.safety import SafetyConfig

        safety = SafetyConfig.load()
    ws = safety.workspace
    return (tuple(ws.x), tuple(ws.y), (TABLE_Z - TABLE_SLACK_M, float(ws.z[1])))


def number_list(value, n: int, where: str, error: type[ValueError] = SceneError) -> np.ndarray:
    """``value`` as n finite floats; ``error`` (naming ``where``) for anything else — the check every
    calibration file of the cell makes (scene, tags, cameras)."""
    if (not isinstance(value, (list, tuple)) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise error(f"{where} must be a list of {n} numbers, got {value!r}")
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise error(f"{where} has a non-finite entry: {value!r}")
    return arr


def unit_quaternion(value, where: str, error: type[ValueError] = SceneError) -> np.ndarray:
    """``value`` (x, y, z, w) normalised; ``error`` when its norm is off 1 by more than
    :data:`QUAT_NORM_TOLERANCE` (a typo, a missing digit)."""
    q = number_list(value, 4, f"{where} (x, y, z, w)", error)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
        raise error(f"{where} {q.tolist()} is not a unit quaternion (norm {norm:.6f}, tolerance {QUAT_NORM_TOLERANCE})")
    return q / norm


def parse_object(name: str, entry, where: str, known: Iterable[str], bounds) -> ObjectPose:
    known = tuple(known)
    if name not in known:
        raise SceneError(f"{where}: unknown object {name!r}; the task library's objects are {list(known)}")
    if not isinstance(entry, Mapping):
        raise SceneError(f"{where}: object {name!r} must be a mapping with position and orientation, got {entry!r}")
    missing = [k for k in ("position", "orientation") if k not in entry]
    if missing:
        raise SceneError(f"{where}: object {name!r} misses {' and '.join(missing)}")
    extra = sorted(set(entry) - {"position", "orientation"})
    if extra:
        raise SceneError(f"{where}: object {name!r} has unknown fields {extra}")
    p = number_list(entry["position"], 3, f"{where}: {name}.position")
    q = unit_quaternion(entry["orientation"], f"{where}: {name}.orientation")
    for axis, v, (lo, hi) in zip("xyz", p, bounds):
        if not lo <= v <= hi:
            raise SceneError(f"{where}: {name}.position {p.tolist()} is outside the workspace: {axis} = {v:.4f} m "
                             f"not in [{lo}, {hi}] (safety.yaml workspace; z from the table)")
    return ObjectPose(p, q)


def read_yaml(path: Path, missing: str, error: type[ValueError] = SceneError):
    """The YAML at ``path`` (keys unique: :class:`UniqueKeyLoader`); ``error`` with ``missing``
    when there is no such file, and when it is not YAML."""
    if not path.is_file():
        raise error(missing)
    try:
        return yaml.load(path.read_text(), Loader=UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        raise error(f"{path}: not YAML: {exc}") from exc


def _read(path: Path):
    return read_yaml(path, f"no scene file {path}")


def _objects(data, where: str, known, bounds) -> dict[str, ObjectPose]:
    if not isinstance(data, Mapping):
        raise SceneError(f"{where}: objects must be a mapping name -> {{position, orientation}}, got {data!r}")
    return {str(name): parse_object(str(name), entry, where, known, bounds) for name, entry in data.items()}


def load_scene(path: str | Path, library=None, safety=None, require: Iterable[str] = ()) -> Scene:
    """The scene file at ``path``, checked (module docstring); ``require``: objects it must hold."""
    path = Path(path)
    data = _read(path)
    if not isinstance(data, Mapping):
        raise SceneError(f"{path}: a scene file is a mapping with frame_id and objects, got {type(data).__name__}")
    extra = sorted(set(data) - {"frame_id", "objects"})
    if extra:
        raise SceneError(f"{path}: unknown top-level keys {extra} (frame_id, objects)")
    for key in ("frame_id", "objects"):
        if key not in data:
            raise SceneError(f"{path}: missing {key!r}")
    if data["frame_id"] != FRAME_ID:
        raise SceneError(f"{path}: frame_id {data['frame_id']!r}: object poses are given in {FRAME_ID!r} "
                         "(the robot base; /causeway/objects is defined in it)")
    objects = _objects(data["objects"], str(path), library_objects(library), scene_bounds(safety))
    if not objects:
        raise SceneError(f"{path}: no objects")
    absent = [n for n in require if n not in objects]
    if absent:
        raise SceneError(f"{path}: no pose for {absent}")
    return Scene(path, FRAME_ID, objects)


def load_overrides(path: str | Path, library=None, safety=None) -> dict[int, dict[str, ObjectPose]]:
    """Per-episode object poses (module docstring): {episode index: {object: pose}}."""
    path = Path(path)
    data = _read(path)
    if not isinstance(data, Mapping) or set(data) != {"episodes"} or not isinstance(data["episodes"], Mapping):
        raise SceneError(f"{path}: an overrides file is a mapping with one key, episodes: {{index: objects}}")
    known, bounds = library_objects(library), scene_bounds(safety)
    out: dict[int, dict[str, ObjectPose]] = {}
    for ep, objs in data["episodes"].items():
        if isinstance(ep, bool) or not isinstance(ep, int) or ep < 0:
            raise SceneError(f"{path}: episode keys are indices >= 0, got {ep!r}")
        out[ep] = _objects(objs, f"{path}: episode {ep}", known, bounds)
    return out


HEADER = """\
# Calibrated object poses of the cell in link_base (m; quaternion x, y, z, w), published on
# /causeway/objects by `ros2 run causeway_ros scene_publisher` (causeway_core/scene.py: format, checks).
# Update an object's position by touching it with the TCP: `causeway scene teach OBJECT`.
"""


def write_scene(path: str | Path, objects: Mapping[str, ObjectPose], header: str = HEADER) -> None:
    """Write ``objects`` as a scene file (atomically: a crash leaves the old file)."""
    path = Path(path)
    body = yaml.safe_dump({"frame_id": FRAME_ID, "objects": {n: objects[n].as_dict() for n in objects}},
                          sort_keys=False, default_flow_style=None)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(header + body)
    tmp.replace(path)


def taught(path: str | Path, name: str, position, library=None, safety=None) -> dict[str, ObjectPose]:
    """The objects of the scene file at ``path`` (none if it does not exist) with ``name``'s position
    set to ``position``; its orientation is kept (identity for a new object). Checked as a file is."""
    path = Path(path)
    objects = dict(load_scene(path, library, safety).objects) if path.exists() else {}
    q = objects[name].orientation if name in objects else np.array([0.0, 0.0, 0.0, 1.0])
    entry = {"position": [float(v) for v in np.asarray(position, dtype=float).reshape(3)],
             "orientation": [float(v) for v in q]}
    objects[name] = parse_object(name, entry, f"taught {name}", library_objects(library), scene_bounds(safety))
    return objects
