"""Typed configuration of the simulation twin, read from YAML (no mechanics here).

Sources:
* ``hardware_config/config/sim.yaml``     -> :class:`SimConfig` (physics, contacts, servos)
* ``hardware_config/config/cameras.yaml`` -> :class:`CameraConfig` per camera
* ``hardware_config/config/robot.yaml``   -> :class:`RobotConfig` (joint names, limits, home)
* ``sim_bridge/config/layout.yaml``       -> :class:`LayoutConfig` (object geometry, initial
  states, success-predicate parameters)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from causeway_core.paths import config_file, hardware_config_dir

ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
GRIPPER_JOINT = "drive_joint"
GRIPPER_CLOSED_RAD = 0.85  # drive_joint position at closure 1.0 (conventions: drive_joint = 0.85 g)


def _load_yaml(path: Path) -> dict[str, Any]:
    with open(path) as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at top level")
    return data


def sim_bridge_config_dir() -> Path:
    """``sim_bridge/config`` in the source tree, else ``share/sim_bridge/config`` of a colcon install."""
    source = Path(__file__).resolve().parents[1] / "config"
    if (source / "layout.yaml").is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("sim_bridge")) / "config"
    except Exception as exc:  # noqa: BLE001
        raise FileNotFoundError("sim_bridge/config/layout.yaml not found") from exc


def urdf_path() -> Path:
    """The project's xArm 6 + gripper URDF (shared by MuJoCo conversion and Pinocchio)."""
    path = hardware_config_dir() / "urdf" / "xarm6_with_gripper.urdf"
    if not path.is_file():
        raise FileNotFoundError(f"xArm 6 URDF missing: {path}")
    return path


@dataclass(frozen=True)
class ContactParams:
    friction: tuple[float, float, float]
    condim: int
    solref: tuple[float, ...] | None = None
    solimp: tuple[float, ...] | None = None


@dataclass(frozen=True)
class SimConfig:
    """Physics of ``sim.yaml``; see that file for the reasons behind each tuned value."""

    timestep: float
    policy_dt: float
    integrator: str
    cone: str
    impratio: float
    iterations: int
    noslip_iterations: int
    pads: ContactParams
    objects: ContactParams
    static: ContactParams
    arm_kp: tuple[float, ...]
    arm_kv: tuple[float, ...]
    arm_armature: tuple[float, ...]
    gravcomp: bool
    gripper_kp: float
    gripper_kv: float
    gripper_forcerange: tuple[float, float]
    gripper_armature: float
    object_mass: dict[str, float]

    @property
    def substeps(self) -> int:
        n = round(self.policy_dt / self.timestep)
        if n < 1 or abs(n * self.timestep - self.policy_dt) > 1e-9:
            raise ValueError(f"policy_dt {self.policy_dt} is not a multiple of timestep {self.timestep}")
        return n

    @staticmethod
    def load(path: Path | None = None) -> "SimConfig":
        d = _load_yaml(path or config_file("sim.yaml"))
        ph, ct, arm, gr = d["physics"], d["contact"], d["arm_servo"], d["gripper_servo"]

        def contact(c: dict) -> ContactParams:
            return ContactParams(
                friction=tuple(c["friction"]),
                condim=int(c["condim"]),
                solref=tuple(c["solref"]) if "solref" in c else None,
                solimp=tuple(c["solimp"]) if "solimp" in c else None,
            )

        cfg = SimConfig(
            timestep=float(ph["timestep"]),
            policy_dt=float(ph["policy_dt"]),
            integrator=str(ph["integrator"]),
            cone=str(ph["cone"]),
            impratio=float(ph["impratio"]),
            iterations=int(ph["iterations"]),
            noslip_iterations=int(ph["noslip_iterations"]),
            pads=contact(ct["gripper_pads"]),
            objects=contact(ct["objects"]),
            static=contact(ct["static"]),
            arm_kp=tuple(float(v) for v in arm["kp"]),
            arm_kv=tuple(float(v) for v in arm["kv"]),
            arm_armature=tuple(float(v) for v in arm["armature"]),
            gravcomp=bool(arm["gravcomp"]),
            gripper_kp=float(gr["kp"]),
            gripper_kv=float(gr["kv"]),
            gripper_forcerange=tuple(gr["forcerange"]),
            gripper_armature=float(gr["armature"]),
            object_mass={k: float(v) for k, v in d["objects_mass"].items()},
        )
        for name, values in (("kp", cfg.arm_kp), ("kv", cfg.arm_kv), ("armature", cfg.arm_armature)):
            if len(values) != len(ARM_JOINTS):
                raise ValueError(f"sim.yaml arm_servo.{name} needs {len(ARM_JOINTS)} values")
        _ = cfg.substeps
        return cfg


@dataclass(frozen=True)
class CameraConfig:
    name: str
    parent: str
    width: int
    height: int
    fovy_deg: float
    pos: tuple[float, float, float]
    lookat: tuple[float, float, float] | None = None
    tilt_deg: float = 0.0


def load_cameras(path: Path | None = None) -> tuple[float, dict[str, CameraConfig]]:
    """Returns (rate_hz, {name: CameraConfig}) from ``cameras.yaml``."""
    d = _load_yaml(path or config_file("cameras.yaml"))
    cams = {}
    for name, c in d["cameras"].items():
        cams[name] = CameraConfig(
            name=name,
            parent=str(c["parent"]),
            width=int(c["width"]),
            height=int(c["height"]),
            fovy_deg=float(c["fovy_deg"]),
            pos=tuple(float(v) for v in c["pos"]),
            lookat=tuple(float(v) for v in c["lookat"]) if "lookat" in c else None,
            tilt_deg=float(c.get("tilt_deg", 0.0)),
        )
    for required in ("front", "wrist"):
        if required not in cams:
            raise ValueError(f"cameras.yaml must define camera {required!r}")
    return float(d["rate_hz"]), cams


@dataclass(frozen=True)
class RobotConfig:
    arm_joints: tuple[str, ...]
    gripper_joint: str
    gripper_closed_rad: float
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    home: tuple[float, ...]

    @staticmethod
    def load(path: Path | None = None) -> "RobotConfig":
        d = _load_yaml(path or config_file("robot.yaml"))
        joints = d["arm"]["joints"]
        names = tuple(j["name"] for j in joints)
        if names != ARM_JOINTS:
            raise ValueError(f"robot.yaml arm joints must be {ARM_JOINTS}, got {names}")
        home = tuple(float(v) for v in d["arm"]["home"])
        if len(home) != 6:
            raise ValueError("robot.yaml arm.home needs 6 joint positions")
        return RobotConfig(
            arm_joints=names,
            gripper_joint=str(d["gripper"]["joint"]),
            gripper_closed_rad=float(d["gripper"]["closed"]),
            lower=tuple(float(j["lower"]) for j in joints),
            upper=tuple(float(j["upper"]) for j in joints),
            velocity=tuple(float(j["velocity"]) for j in joints),
            home=home,
        )


@dataclass(frozen=True)
class LayoutConfig:
    """``layout.yaml``: object geometry (raw mappings per object), initial-state rule, predicates."""

    table: dict[str, Any]
    objects: dict[str, dict[str, Any]]
    n_initial_states: int
    nominal_seed: int
    nominal_offset: dict[str, dict[str, float]]
    seed_noise_xy: float
    seed_noise_yaw: float
    success: dict[str, float] = field(default_factory=dict)

    @staticmethod
    def load(path: Path | None = None) -> "LayoutConfig":
        d = _load_yaml(path or sim_bridge_config_dir() / "layout.yaml")
        init = d["initial_states"]
        required = {"bowl", "corn", "plate", "shelf", "button", "drawer"}
        missing = required - set(d["objects"])
        if missing:
            raise ValueError(f"layout.yaml lacks objects {sorted(missing)}")
        return LayoutConfig(
            table=d["table"],
            objects=d["objects"],
            n_initial_states=int(init["count"]),
            nominal_seed=int(init["nominal_seed"]),
            nominal_offset=init["nominal_offset"],
            seed_noise_xy=float(init["seed_noise"]["xy"]),
            seed_noise_yaw=float(init["seed_noise"]["yaw"]),
            success={k: float(v) for k, v in d["success"].items()},
        )
