"""``causeway view BAG``: a Rerun recording (``.rrd``) of a recorded run.

Timeline ``bag_time``: seconds since the first message (log time). Entities:

- ``world/ee`` and ``world/ee_path``: the TCP (frame ``tcp``) position in ``link_base`` from
  ``/joint_states`` through the URDF forward kinematics (:class:`causeway_core.kinematics.XArm6Kinematics`),
  with the approach axis ẑ_w = R_EE·[0,0,1] as an arrow; the whole path as a line strip.
- ``world/T_star``, ``world/T0``: the position target the schedule drives toward, reconstructed as
  p_target = p_EE + e_p from ``/causeway/status`` (Eq. 5: e_p = p_target − p, world frame) —
  the pre-point T0 (Eq. 17) while the phase is PREPOINT, p* of T* during APPROACH / DWELL /
  HANDOFF. Only positions: R* is not in the status message.
- ``world/entry_basin``: the entry-basin position tolerance box (``basin.yaml``
  ``tolerances.position_m``, ±30 mm, Sec. III-B) centred on the last T* position.
- ``world/objects/<name>``: ``/causeway/objects`` positions.
- ``camera/front``, ``camera/wrist``: the image streams (rgb8).
- ``status/phase`` (text, on change), ``status/phase_index``, ``status/gain/<channel>``,
  ``status/write_norm`` (‖δ_t‖, Eq. 16), ``status/position_error_norm``, ``status/roll_error``,
  ``status/decode_latency``; ``events/instruction``: each instruction as a text log entry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .reader import iter_messages, resolve_files

PHASES = ("BARE", "RELEASE", "PREPOINT", "APPROACH", "DWELL", "HANDOFF")
TARGET_PHASES = ("APPROACH", "DWELL", "HANDOFF")


@dataclass(frozen=True)
class ViewConfig:
    output: Path | None = None     # default: <bag dir>/../run.rrd
    spawn: bool = False            # also open a viewer (needs a display)
    image_every_n: int = 1

    def __post_init__(self) -> None:
        if self.image_every_n < 1:
            raise ValueError(f"image_every_n must be >= 1, got {self.image_every_n}")


@dataclass
class ViewResult:
    output: Path
    logged: dict[str, int] = field(default_factory=dict)

    def line(self) -> str:
        parts = ", ".join(f"{k}={v}" for k, v in sorted(self.logged.items()))
        return f"wrote {self.output} ({parts})"


def _default_output(bag: Path) -> Path:
    """``runs/<run>/run.rrd`` for ``runs/<run>/bag`` (or a file in it); else beside the file."""
    if bag.is_dir():
        return bag.parent / "run.rrd"
    return bag.parent.parent / "run.rrd" if bag.parent.name == "bag" else bag.with_suffix(".rrd")


def _image(msg) -> np.ndarray | None:
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if msg.encoding not in ("rgb8", "bgr8", "mono8") or msg.height == 0 or msg.width == 0:
        return None
    channels = 1 if msg.encoding == "mono8" else 3
    rows = data[: msg.height * msg.step].reshape(msg.height, msg.step)[:, : msg.width * channels]
    img = rows.reshape(msg.height, msg.width, channels) if channels == 3 else rows.reshape(msg.height, msg.width)
    return img[..., ::-1] if msg.encoding == "bgr8" else img


def write_view(bag: str | Path, config: ViewConfig = ViewConfig()) -> ViewResult:
    """Write the .rrd for ``bag`` (directory or file) and return what was logged."""
    import rerun as rr
    import yaml
    from rclpy.serialization import deserialize_message

    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.paths import config_file

    bag = Path(bag)
    files = resolve_files(bag)
    output = Path(config.output) if config.output else _default_output(bag)
    output.parent.mkdir(parents=True, exist_ok=True)
    basin_half = float(yaml.safe_load(config_file("basin.yaml").read_text())["tolerances"]["position_m"])
    kinematics = XArm6Kinematics()

    rec = rr.RecordingStream("causeway_run")
    rec.save(str(output))
    if config.spawn:
        rec.spawn(connect=False)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    classes: dict[str, type] = {}
    counts: dict[str, int] = {}
    image_index: dict[str, int] = {}
    path: list[np.ndarray] = []
    p_ee: np.ndarray | None = None
    last_phase = None
    t_star: np.ndarray | None = None
    t0_ns: int | None = None

    def msg_class(type_name: str) -> type:
        if type_name not in classes:
            package, _, name = type_name.split("/")
            classes[type_name] = getattr(__import__(f"{package}.msg", fromlist=[name]), name)
        return classes[type_name]

    def count(key: str) -> None:
        counts[key] = counts.get(key, 0) + 1

    for item in iter_messages(files):
        if t0_ns is None:
            t0_ns = item.log_time_ns
        rec.set_time("bag_time", duration=(item.log_time_ns - t0_ns) / 1e9)
        topic = item.topic
        if topic.startswith("/camera/") and topic.endswith("image_raw"):
            name = topic.split("/")[2]
            k = image_index.get(name, 0)
            image_index[name] = k + 1
            if k % config.image_every_n:
                continue
        msg = deserialize_message(item.data, msg_class(item.type))
        if topic == "/joint_states":
            position = dict(zip(msg.name, msg.position))
            if not all(f"joint{i}" in position for i in range(1, 7)):
                continue
            q = np.array([position[f"joint{i}"] for i in range(1, 7)])
            p_ee, R_ee = kinematics.fk(q)
            path.append(p_ee)
            rec.log("world/ee", rr.Points3D([p_ee], radii=0.008, colors=[(30, 144, 255)]))
            rec.log("world/ee/approach_axis", rr.Arrows3D(origins=[p_ee], vectors=[0.08 * (R_ee @ [0.0, 0.0, 1.0])],
                                                            colors=[(30, 144, 255)]))
            if "drive_joint" in position:
                rec.log("status/gripper_closure", rr.Scalars(position["drive_joint"] / 0.85))
            count("ee")
        elif topic.startswith("/camera/") and topic.endswith("image_raw"):
            img = _image(msg)
            if img is not None:
                rec.log(f"camera/{topic.split('/')[2]}", rr.Image(img))
                count("images")
        elif topic == "/causeway/status":
            if msg.phase != last_phase:
                rec.log("status/phase", rr.TextLog(f"{msg.phase} ({msg.mode}, task={msg.target_task or '-'})"))
                last_phase = msg.phase
            if msg.phase in PHASES:
                rec.log("status/phase_index", rr.Scalars(float(PHASES.index(msg.phase))))
            for name, gain in zip(msg.channel_names, msg.channel_gains):
                rec.log(f"status/gain/{name}", rr.Scalars(float(gain)))
            e_p = np.array(msg.position_error, dtype=float)
            rec.log("status/write_norm", rr.Scalars(float(msg.write_norm)))
            rec.log("status/position_error_norm", rr.Scalars(float(np.linalg.norm(e_p))))
            rec.log("status/roll_error", rr.Scalars(float(msg.roll_error)))
            rec.log("status/decode_latency", rr.Scalars(float(msg.decode_latency)))
            if p_ee is not None and msg.mode == "causeway" and np.any(e_p):
                target = p_ee + e_p
                if msg.phase == "PREPOINT":
                    rec.log("world/T0", rr.Points3D([target], radii=0.012, colors=[(255, 165, 0)], labels=["T0"]))
                    count("T0")
                elif msg.phase in TARGET_PHASES:
                    t_star = target
                    rec.log("world/T_star", rr.Points3D([target], radii=0.012, colors=[(220, 20, 60)], labels=["T*"]))
                    rec.log("world/entry_basin", rr.Boxes3D(centers=[target], half_sizes=[[basin_half] * 3],
                                                           colors=[(220, 20, 60)]))
                    count("T_star")
            count("status")
        elif topic == "/causeway/instruction":
            rec.log("events/instruction", rr.TextLog(msg.data))
            count("instructions")
        elif topic == "/causeway/objects":
            for name, pose in zip(msg.names, msg.poses):
                rec.log(f"world/objects/{name}", rr.Points3D([[pose.position.x, pose.position.y, pose.position.z]],
                                                             radii=0.015, labels=[name]))
            count("objects")
    if path:
        rec.log("world/ee_path", rr.LineStrips3D([np.array(path)], colors=[(30, 144, 255)]), static=True)
    rec.flush()
    rec.disconnect()
    counts["t_star_known"] = int(t_star is not None)
    return ViewResult(output=output, logged=counts)
