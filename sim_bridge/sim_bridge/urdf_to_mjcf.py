"""URDF -> MuJoCo conversion of the project's xArm 6 description (the project's own build step).

Reads ``hardware_config/urdf/xarm6_with_gripper.urdf`` (the file Pinocchio loads, see
``causeway_core.kinematics``) and adds its kinematic tree to a ``mujoco.MjSpec``:

* every URDF link becomes a body at the joint origin (xyz, rpy -> quaternion, URDF convention
  R = Rz(yaw) Ry(pitch) Rx(roll)); inertials are copied verbatim (``fullinertia``);
* revolute joints become hinges with the URDF axis and limits; URDF damping/friction become
  MuJoCo damping/frictionloss;
* visual meshes are kept as non-colliding geoms in group 2 (rendered); the arm's convex
  collision meshes are kept in group 3 (hidden) and collide with the environment only
  (never with the robot itself); the gripper's mesh collisions are replaced by two finger boxes
  (the "pads") and a box around the gripper body, because mesh convex hulls of the finger STLs
  do not give a stable two-finger grasp;
* joints with ``<mimic>`` are returned so the caller can couple them to the driving joint with
  equality constraints (one actuator drives the whole four-bar gripper);
* fixed joints become bodies without a joint (the ``tcp`` link carries the TCP site).

Nothing here knows about the scene; see ``sim_bridge.scene``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# Collision bits (MuJoCo: two geoms collide iff (contype1 & conaffinity2) | (contype2 & conaffinity1)).
# Environment geoms: contype=1, conaffinity=1.  Robot geoms: contype=2, conaffinity=1, so the robot
# collides with the environment but never with itself.
ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1
VISUAL_GROUP = 2
COLLISION_GROUP = 3

FINGER_LINKS = ("left_finger", "right_finger")
# Finger collision box in each finger link's frame (m): spans the finger mesh's extent
# (STL bounds x +-0.016, y -0.026..0.006 (left; mirrored for right), z -0.006..0.061); the inner
# face (y = -0.026 on the left finger, +0.026 on the right) is the grasping pad.
FINGER_BOX_HALF = (0.010, 0.016, 0.033)
FINGER_BOX_CENTER_Y = {"left_finger": -0.010, "right_finger": 0.010}
FINGER_BOX_CENTER_Z = 0.028
# Gripper body collision box in xarm_gripper_base_link (narrower in y than the knuckles at +-0.035).
GRIPPER_BODY_BOX_HALF = (0.037, 0.028, 0.048)
GRIPPER_BODY_BOX_CENTER = (0.0, 0.0, 0.046)


def rpy_to_quat_wxyz(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF rpy (fixed-axis roll about x, pitch about y, yaw about z) -> MuJoCo quaternion (w,x,y,z)."""
    r, p, y = rpy
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    values = tuple(float(v) for v in text.split())
    if len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


@dataclass(frozen=True)
class MimicCoupling:
    """q[joint] = multiplier * q[leader] + offset (URDF ``<mimic>``)."""

    joint: str
    leader: str
    multiplier: float
    offset: float


@dataclass
class ConvertedRobot:
    """What ``add_urdf_robot`` built: body names in tree order, actuated joints, mimic couplings."""

    bodies: list[str] = field(default_factory=list)
    joints: list[str] = field(default_factory=list)
    mimic: list[MimicCoupling] = field(default_factory=list)
    joint_limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    joint_effort: dict[str, float] = field(default_factory=dict)


def add_urdf_robot(spec, urdf_path: Path, *, rgba_by_material: dict[str, tuple] | None = None) -> ConvertedRobot:
    """Add the URDF's links/joints under ``spec.worldbody`` (root link placed at the world origin)."""
    import mujoco

    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise FileNotFoundError(f"URDF not found: {urdf_path}")
    root = ET.parse(urdf_path).getroot()
    if root.tag != "robot":
        raise ValueError(f"{urdf_path} is not a URDF (root tag {root.tag!r})")
    base_dir = urdf_path.parent

    materials: dict[str, tuple] = {}
    for mat in root.findall("material"):
        color = mat.find("color")
        if color is not None:
            materials[mat.get("name")] = _floats(color.get("rgba"), 4)
    if rgba_by_material:
        materials.update(rgba_by_material)

    links = {link.get("name"): link for link in root.findall("link")}
    joints = root.findall("joint")
    children: dict[str, list[ET.Element]] = {}
    child_links = set()
    for joint in joints:
        parent = joint.find("parent").get("link")
        child = joint.find("child").get("link")
        children.setdefault(parent, []).append(joint)
        child_links.add(child)
    roots = [name for name in links if name not in child_links]
    if len(roots) != 1:
        raise ValueError(f"URDF must have exactly one root link, found {roots}")

    result = ConvertedRobot()
    mesh_names: dict[Path, str] = {}

    def mesh_asset(filename: str) -> str:
        path = (base_dir / filename).resolve()
        if not path.is_file():
            raise FileNotFoundError(f"mesh {filename} referenced by {urdf_path} not found at {path}")
        if path not in mesh_names:
            name = f"mesh_{len(mesh_names)}_{path.stem}"
            mesh = spec.add_mesh()
            mesh.name = name
            mesh.file = str(path)
            mesh_names[path] = name
        return mesh_names[path]

    def fill_link(body, link: ET.Element) -> None:
        name = link.get("name")
        inertial = link.find("inertial")
        if inertial is not None:
            origin = inertial.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
            inertia = inertial.find("inertia")
            body.mass = float(inertial.find("mass").get("value"))
            body.ipos = xyz
            body.iquat = rpy_to_quat_wxyz(rpy)
            body.fullinertia = [
                float(inertia.get(k)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
            ]
            body.explicitinertial = True
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            origin = visual.find("origin")
            geom = body.add_geom()
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = mesh_asset(mesh.get("filename"))
            geom.pos = _floats(origin.get("xyz") if origin is not None else None, 3)
            geom.quat = rpy_to_quat_wxyz(_floats(origin.get("rpy") if origin is not None else None, 3))
            geom.contype = 0
            geom.conaffinity = 0
            geom.group = VISUAL_GROUP
            geom.mass = 0.0
            geom.density = 0.0
            mat = visual.find("material")
            geom.rgba = materials.get(mat.get("name") if mat is not None else "", (0.8, 0.8, 0.8, 1.0))
        is_gripper = name.startswith(("xarm_gripper", "left_", "right_"))
        if not is_gripper:
            for collision in link.findall("collision"):
                mesh = collision.find("geometry/mesh")
                if mesh is None:
                    continue
                origin = collision.find("origin")
                geom = body.add_geom()
                geom.name = f"{name}_collision"
                geom.type = mujoco.mjtGeom.mjGEOM_MESH
                geom.meshname = mesh_asset(mesh.get("filename"))
                geom.pos = _floats(origin.get("xyz") if origin is not None else None, 3)
                geom.quat = rpy_to_quat_wxyz(
                    _floats(origin.get("rpy") if origin is not None else None, 3)
                )
                geom.contype = ROBOT_CONTYPE
                geom.conaffinity = ROBOT_CONAFFINITY
                geom.group = COLLISION_GROUP
                geom.density = 0.0
                geom.mass = 0.0
        elif name in FINGER_LINKS:
            geom = body.add_geom()
            geom.name = f"{name}_pad"
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = FINGER_BOX_HALF
            geom.pos = (0.0, FINGER_BOX_CENTER_Y[name], FINGER_BOX_CENTER_Z)
            geom.contype = ROBOT_CONTYPE
            geom.conaffinity = ROBOT_CONAFFINITY
            geom.group = COLLISION_GROUP
            geom.density = 0.0
            geom.mass = 0.0
        elif name == "xarm_gripper_base_link":
            geom = body.add_geom()
            geom.name = "gripper_body_collision"
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = GRIPPER_BODY_BOX_HALF
            geom.pos = GRIPPER_BODY_BOX_CENTER
            geom.contype = ROBOT_CONTYPE
            geom.conaffinity = ROBOT_CONAFFINITY
            geom.group = COLLISION_GROUP
            geom.density = 0.0
            geom.mass = 0.0

    def build(parent_body, link_name: str) -> None:
        for joint in children.get(link_name, []):
            child_name = joint.find("child").get("link")
            origin = joint.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
            body = parent_body.add_body()
            body.name = child_name
            body.pos = xyz
            body.quat = rpy_to_quat_wxyz(rpy)
            jtype = joint.get("type")
            if jtype in ("revolute", "continuous"):
                jname = joint.get("name")
                mj_joint = body.add_joint()
                mj_joint.name = jname
                mj_joint.type = mujoco.mjtJoint.mjJNT_HINGE
                mj_joint.axis = _floats(joint.find("axis").get("xyz"), 3)
                limit = joint.find("limit")
                if limit is not None and jtype == "revolute":
                    lo, hi = float(limit.get("lower")), float(limit.get("upper"))
                    mj_joint.range = (lo, hi)
                    mj_joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                    result.joint_limits[jname] = (lo, hi)
                    result.joint_effort[jname] = float(limit.get("effort", "0"))
                dynamics = joint.find("dynamics")
                if dynamics is not None:
                    mj_joint.damping = [float(dynamics.get("damping", "0")), 0.0, 0.0]
                    mj_joint.frictionloss = float(dynamics.get("friction", "0"))
                mimic = joint.find("mimic")
                if mimic is not None:
                    result.mimic.append(
                        MimicCoupling(
                            joint=jname,
                            leader=mimic.get("joint"),
                            multiplier=float(mimic.get("multiplier", "1")),
                            offset=float(mimic.get("offset", "0")),
                        )
                    )
                result.joints.append(jname)
            elif jtype != "fixed":
                raise ValueError(f"unsupported URDF joint type {jtype!r} ({joint.get('name')})")
            result.bodies.append(child_name)
            fill_link(body, links[child_name])
            build(body, child_name)

    root_name = roots[0]
    root_body = spec.worldbody.add_body()
    root_body.name = root_name
    result.bodies.append(root_name)
    fill_link(root_body, links[root_name])
    build(root_body, root_name)
    return result
