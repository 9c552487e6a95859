"""The MuJoCo scene of the Causeway cell: xArm 6 + gripper on a table with the four tasks' objects.

Build step (cached): URDF -> ``MjSpec`` (``sim_bridge.urdf_to_mjcf``) + actuators, gravity
compensation, gripper mimic equalities, TCP site, cameras, lights, table, button, bowl, plate,
shelf, corn and drawer; the compiled MJCF text is written to a cache file keyed by a hash of every
input (URDF and its location, meshes list, sim.yaml, cameras.yaml, layout.yaml, this file) and
loaded from there on later calls. ``build_model()`` returns an ``mujoco.MjModel``.

AprilTags: every tag of ``hardware_config/config/tags.yaml`` is mounted where that file says (an
object's tag on its object's body, the reference tags on the table), as a thin visual-only card in
geom group :data:`TAG_GROUP`. The policy cameras do not draw that group, so the heads, trained on
scenes without tags, see the scenes they were trained on; the localizer's camera stream draws it
(``SimWorld.render(camera, tags=True)``). Tag images are written next to the cached MJCF.

Object frames (what ``/causeway/objects`` and ``SimWorld.observe()['objects']`` report):
  bowl   free body, origin at the bowl's geometric centre (half height above its bottom)
  corn   free body, origin at the cob's centre, body x = cob axis
  plate  static, origin at the centre of its top surface
  shelf  static, origin at the centre of its top surface
  button the cap (slide joint), origin at the centre of the cap's top surface
  drawer the sliding tray, origin at the centre of the tray floor's top surface
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from sim_bridge.config import (
    ARM_JOINTS,
    GRIPPER_CLOSED_RAD,
    GRIPPER_JOINT,
    CameraConfig,
    ContactParams,
    LayoutConfig,
    SimConfig,
    load_cameras,
    sim_bridge_config_dir,
    urdf_path,
)
from sim_bridge.urdf_to_mjcf import COLLISION_GROUP, VISUAL_GROUP, add_urdf_robot

OBJECT_NAMES = ("button", "bowl", "plate", "shelf", "corn", "drawer")
OBJECT_BODIES = {
    "button": "button_cap",
    "bowl": "bowl",
    "plate": "plate",
    "shelf": "shelf",
    "corn": "corn",
    "drawer": "drawer_tray",
}
PAD_GEOMS = ("left_finger_pad", "right_finger_pad")
TAG_STREAM_MAX_PX = 2048  # largest localizer stream (offscreen framebuffer size)
TAG_GROUP = 5  # geom group of the AprilTag cards (drawn only by the localizer's stream)
TAG_CARD_HALF_THICKNESS = 0.0003  # m; a card's top face is the tag's plane
TAG_PX_PER_CELL = 16  # texture pixels per tag cell (36h11: 8 cells across the black square)
ENV_CONTYPE = 1
ENV_CONAFFINITY = 3  # collides with environment (bit 1) and robot (bit 2) geoms

COLORS = {
    "table": (0.62, 0.50, 0.38, 1.0),
    "floor": (0.35, 0.36, 0.38, 1.0),
    "bowl": (0.20, 0.45, 0.85, 1.0),
    "bowl_inside": (0.55, 0.72, 0.95, 1.0),
    "corn": (0.95, 0.80, 0.15, 1.0),
    "husk": (0.35, 0.65, 0.25, 1.0),
    "plate": (0.96, 0.96, 0.94, 1.0),
    "plate_rim": (0.82, 0.82, 0.80, 1.0),
    "shelf": (0.45, 0.30, 0.18, 1.0),
    "button_base": (0.15, 0.15, 0.15, 1.0),
    "button_cap": (0.90, 0.10, 0.10, 1.0),
    "cabinet": (0.85, 0.85, 0.80, 1.0),
    "tray": (0.30, 0.55, 0.50, 1.0),
}


def _quat_from_rotmat(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    return q


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _lookat_quat(pos, lookat) -> np.ndarray:
    """Camera orientation: MuJoCo cameras look along their -z with +y up (world up = +z)."""
    pos, lookat = np.asarray(pos, float), np.asarray(lookat, float)
    z = pos - lookat
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return _quat_from_rotmat(np.column_stack([x, y, z]))


def _wrist_quat(tilt_deg: float) -> np.ndarray:
    """Wrist camera in the flange frame: view direction = flange +z tilted toward -x by tilt."""
    t = math.radians(tilt_deg)
    view = np.array([-math.sin(t), 0.0, math.cos(t)])
    y = np.array([math.cos(t), 0.0, math.sin(t)])  # image up: away from the gripper axis
    z = -view
    x = np.cross(y, z)
    return _quat_from_rotmat(np.column_stack([x, y, z]))


def _apply_contact(geom, c: ContactParams) -> None:
    geom.friction = c.friction
    geom.condim = c.condim
    if c.solref is not None:
        geom.solref = c.solref
    if c.solimp is not None:
        geom.solimp = c.solimp


def _geom(body, gtype: str, size, pos=(0, 0, 0), quat=None, rgba=None, *, name=None,
          collide=True, visible=True, contact: ContactParams | None = None, mass=None):
    """Add a primitive geom. collide=False -> visual only; visible=False -> hidden collision geom."""
    import mujoco

    g = body.add_geom()
    if name:
        g.name = name
    g.type = {
        "box": mujoco.mjtGeom.mjGEOM_BOX,
        "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
        "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        "plane": mujoco.mjtGeom.mjGEOM_PLANE,
    }[gtype]
    g.size = list(size) + [0.0] * (3 - len(size))
    g.pos = pos
    if quat is not None:
        g.quat = quat
    if rgba is not None:
        g.rgba = rgba
    if collide:
        g.contype = ENV_CONTYPE
        g.conaffinity = ENV_CONAFFINITY
        g.group = 0 if visible else COLLISION_GROUP
        if contact is not None:
            _apply_contact(g, contact)
    else:
        g.contype = 0
        g.conaffinity = 0
        g.group = VISUAL_GROUP
    if mass is not None:
        g.mass = mass
    elif not collide:
        g.density = 0.0
    return g


def _add_robot(spec, sim: SimConfig, cameras: dict[str, CameraConfig]) -> None:
    import mujoco

    robot = add_urdf_robot(spec, urdf_path())
    missing = [j for j in (*ARM_JOINTS, GRIPPER_JOINT) if j not in robot.joints]
    if missing:
        raise ValueError(f"URDF lacks joints {missing}")
    for body_name in robot.bodies:
        body = spec.body(body_name)
        if sim.gravcomp:
            body.gravcomp = 1.0
    for i, jname in enumerate(ARM_JOINTS):
        joint = spec.joint(jname)
        joint.armature = sim.arm_armature[i]
        act = spec.add_actuator()
        act.name = f"{jname}_servo"
        act.target = jname
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=sim.arm_kp[i], kv=sim.arm_kv[i])
        act.ctrlrange = robot.joint_limits[jname]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        effort = robot.joint_effort[jname]
        act.forcerange = (-effort, effort)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    # Gripper: one position servo on drive_joint; the five mimic joints follow through equalities.
    drive = spec.joint(GRIPPER_JOINT)
    drive.armature = sim.gripper_armature
    drive.damping = [0.05, 0.0, 0.0]
    act = spec.add_actuator()
    act.name = "gripper_servo"
    act.target = GRIPPER_JOINT
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.set_to_position(kp=sim.gripper_kp, kv=sim.gripper_kv)
    act.ctrlrange = (0.0, GRIPPER_CLOSED_RAD)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = sim.gripper_forcerange
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for coupling in robot.mimic:
        follower = spec.joint(coupling.joint)
        follower.armature = sim.gripper_armature
        follower.damping = [0.01, 0.0, 0.0]
        follower.frictionloss = 0.0
        eq = spec.add_equality()
        eq.name = f"mimic_{coupling.joint}"
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
        eq.name1 = coupling.joint
        eq.name2 = coupling.leader
        data = np.zeros(12)
        data[0], data[1] = coupling.offset, coupling.multiplier  # polycoef: q1 = c0 + c1 q2
        eq.data = data
        eq.solref = (0.005, 1.0)
    for pad in PAD_GEOMS:
        _apply_contact(spec.geom(pad), sim.pads)
    tcp = spec.body("tcp")
    site = tcp.add_site()
    site.name = "tcp"
    site.size = (0.004, 0.004, 0.004)
    site.group = 4
    wrist = cameras["wrist"]
    cam = spec.body(wrist.parent).add_camera()
    cam.name = "wrist"
    cam.pos = wrist.pos
    cam.quat = _wrist_quat(wrist.tilt_deg)
    cam.fovy = wrist.fovy_deg


def _add_environment(spec, sim: SimConfig, layout: LayoutConfig, cameras: dict[str, CameraConfig]) -> None:
    world = spec.worldbody
    t = layout.table
    cx, cy = t["center"]
    hx, hy = t["half_size"]
    th = t["thickness"]
    _geom(world, "plane", (3, 3, 0.1), (0, 0, -0.75), rgba=COLORS["floor"], name="floor", collide=False)
    table = world.add_body()
    table.name = "table"
    _geom(table, "box", (hx, hy, th / 2), (cx, cy, -th / 2), rgba=COLORS["table"], name="table_top",
          contact=sim.static)
    for sx in (-1, 1):
        for sy in (-1, 1):
            _geom(table, "box", (0.025, 0.025, (0.75 - th) / 2),
                  (cx + sx * (hx - 0.04), cy + sy * (hy - 0.04), -th - (0.75 - th) / 2),
                  rgba=COLORS["table"], collide=False)
    light = world.add_light()
    light.name = "key_light"
    light.pos = (0.6, 0.0, 2.0)
    light.dir = (-0.2, 0.0, -1.0)
    light.diffuse = (0.8, 0.8, 0.8)
    light.castshadow = False
    front = cameras["front"]
    cam = world.add_camera()
    cam.name = "front"
    cam.pos = front.pos
    cam.quat = _lookat_quat(front.pos, front.lookat)
    cam.fovy = front.fovy_deg

    o = layout.objects
    # --- bowl: hidden collision cylinder + visible wall ring, base and inner surface.
    b = o["bowl"]
    r, h = b["radius"], b["height"]
    bowl = world.add_body()
    bowl.name = "bowl"
    bowl.pos = (b["nominal_xy"][0], b["nominal_xy"][1], h / 2)
    bowl.add_freejoint().name = "bowl_free"
    _geom(bowl, "cylinder", (r, h / 2), name="bowl_collision", visible=False,
          contact=sim.objects, mass=sim.object_mass["bowl"])
    n_seg, wall = 20, 0.005
    for k in range(n_seg):
        a = 2 * math.pi * k / n_seg
        rr = r - wall / 2
        _geom(bowl, "box", (wall / 2, rr * math.tan(math.pi / n_seg) + 0.001, h / 2),
              (rr * math.cos(a), rr * math.sin(a), 0.0), _yaw_quat(a), COLORS["bowl"], collide=False)
    _geom(bowl, "cylinder", (r - wall, 0.004), (0, 0, -h / 2 + 0.004), rgba=COLORS["bowl_inside"],
          collide=False)
    # --- corn: capsule along body x (collision hidden, visual capsule + husk leaves).
    c = o["corn"]
    corn = world.add_body()
    corn.name = "corn"
    corn.pos = (c["nominal_xy"][0], c["nominal_xy"][1], c["radius"])
    corn.quat = _yaw_quat(c["yaw"])
    corn.add_freejoint().name = "corn_free"
    along_x = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])
    _geom(corn, "capsule", (c["radius"], c["half_length"]), quat=along_x, name="corn_collision",
          visible=False, contact=sim.objects, mass=sim.object_mass["corn"])
    _geom(corn, "capsule", (c["radius"], c["half_length"]), quat=along_x, rgba=COLORS["corn"],
          collide=False)
    _geom(corn, "capsule", (c["radius"] * 0.55, c["half_length"] * 0.6),
          (-c["half_length"] * 0.9, 0, 0), along_x, COLORS["husk"], collide=False)
    # --- plate: static disc, body origin at the top surface centre.
    p = o["plate"]
    plate = world.add_body()
    plate.name = "plate"
    plate.pos = (p["nominal_xy"][0], p["nominal_xy"][1], p["height"])
    _geom(plate, "cylinder", (p["radius"], p["height"] / 2), (0, 0, -p["height"] / 2),
          rgba=COLORS["plate_rim"], name="plate_geom", contact=sim.static)
    _geom(plate, "cylinder", (p["radius"] * 0.7, 0.0005), (0, 0, 0.0), rgba=COLORS["plate"],
          collide=False)
    # --- shelf: top board on four legs, body origin at the top surface centre.
    s = o["shelf"]
    shelf = world.add_body()
    shelf.name = "shelf"
    shelf.pos = (s["nominal_xy"][0], s["nominal_xy"][1], s["top_height"])
    shx, shy = s["half_size"]
    bt = s["board_thickness"]
    _geom(shelf, "box", (shx, shy, bt / 2), (0, 0, -bt / 2), rgba=COLORS["shelf"], name="shelf_top",
          contact=sim.static)
    leg_h = s["top_height"] - bt
    for sx in (-1, 1):
        for sy in (-1, 1):
            _geom(shelf, "box", (0.01, 0.01, leg_h / 2),
                  (sx * (shx - 0.012), sy * (shy - 0.012), -bt - leg_h / 2), rgba=COLORS["shelf"],
                  contact=sim.static)
    # --- button: static base, cap on a spring-loaded vertical slide joint.
    bu = o["button"]
    bx, by, bz = bu["base_half_size"]
    base = world.add_body()
    base.name = "button_base"
    base.pos = (bu["nominal_xy"][0], bu["nominal_xy"][1], 0.0)
    _geom(base, "box", (bx, by, bz), (0, 0, bz), rgba=COLORS["button_base"], name="button_base_geom",
          contact=sim.static)
    cap = base.add_body()
    cap.name = "button_cap"
    chh = bu["cap_half_height"]
    cap.pos = (0, 0, 2 * bz + 2 * chh)
    import mujoco

    slide = cap.add_joint()
    slide.name = "button_press"
    slide.type = mujoco.mjtJoint.mjJNT_SLIDE
    slide.axis = (0, 0, 1)
    slide.range = (-bu["travel"], 0.0)
    slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    slide.stiffness = [bu["stiffness"], 0.0, 0.0]
    slide.springref = 0.0
    slide.damping = [bu["damping"], 0.0, 0.0]
    _geom(cap, "cylinder", (bu["cap_radius"], chh), (0, 0, -chh), rgba=COLORS["button_cap"],
          name="button_cap_geom", contact=sim.static, mass=0.02)
    # --- drawer: static cabinet (open front toward -x) and a sliding tray pulled out toward -x.
    d = o["drawer"]
    dhx, dhy, dhz = d["cabinet_half_size"]
    cab = world.add_body()
    cab.name = "drawer_cabinet"
    cab.pos = (d["nominal_xy"][0], d["nominal_xy"][1], 0.0)
    wt = 0.008
    H = 2 * dhz
    for name, size, pos in (
        ("cabinet_top", (dhx, dhy, wt / 2), (0, 0, H - wt / 2)),
        ("cabinet_left", (dhx, wt / 2, H / 2), (0, dhy - wt / 2, H / 2)),
        ("cabinet_right", (dhx, wt / 2, H / 2), (0, -dhy + wt / 2, H / 2)),
        ("cabinet_back", (wt / 2, dhy, H / 2), (dhx - wt / 2, 0, H / 2)),
    ):
        _geom(cab, "box", size, pos, rgba=COLORS["cabinet"], name=name, contact=sim.static)
    tray = cab.add_body()
    tray.name = "drawer_tray"
    tray.pos = (0, 0, d["tray_floor_height"])
    tslide = tray.add_joint()
    tslide.name = "drawer_slide"
    tslide.type = mujoco.mjtJoint.mjJNT_SLIDE
    tslide.axis = (-1, 0, 0)
    tslide.range = tuple(d["slide_range"])
    tslide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    tslide.damping = [20.0, 0.0, 0.0]
    tslide.frictionloss = 2.0
    tix, tiy = d["tray_inner_half_size"]
    tw = 0.004
    wall_h = d["tray_wall_height"] - d["tray_floor_height"]
    for name, size, pos in (
        ("tray_floor", (tix + tw, tiy + tw, 0.0075), (0, 0, -0.0075)),
        ("tray_back", (tw / 2, tiy + tw, wall_h / 2), (tix + tw / 2, 0, wall_h / 2)),
        ("tray_front", (tw / 2, dhy, wall_h / 2 + 0.01), (-tix - tw / 2, 0, wall_h / 2)),
        ("tray_left", (tix + tw, tw / 2, wall_h / 2), (0, tiy + tw / 2, wall_h / 2)),
        ("tray_right", (tix + tw, tw / 2, wall_h / 2), (0, -tiy - tw / 2, wall_h / 2)),
    ):
        _geom(tray, "box", size, pos, rgba=COLORS["tray"], name=name, contact=sim.static, mass=0.15)
    _geom(tray, "box", (0.01, 0.04, 0.008), (-tix - tw - 0.01, 0, wall_h * 0.6), rgba=COLORS["cabinet"],
          name="tray_handle", contact=sim.static, mass=0.02)


def tag_image_path(family: str, tag_id: int) -> Path:
    """PNG of one tag with a one-cell white margin (written on first use, next to the cached MJCF)."""
    path = cache_dir() / "tags" / f"{family}_{tag_id}_{TAG_PX_PER_CELL}px.png"
    if not path.is_file():
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
        c = TAG_PX_PER_CELL
        img = cv2.aruco.generateImageMarker(dictionary, tag_id, 8 * c, borderBits=1)
        img = cv2.copyMakeBorder(img, c, c, c, c, cv2.BORDER_CONSTANT, value=255)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.png")
        cv2.imwrite(str(tmp), img)
        tmp.replace(path)
    return path


def _add_tags(spec) -> None:
    """Cards of tags.yaml's tags: an object's on its body at the file's pose, the reference tags on
    the table (link_base). Each card is 10/8 of the black square (the white margin) and visual only."""
    import mujoco

    from causeway_core.tags import load_tag_layout, quat_from_rotation

    tags = load_tag_layout()
    mounts = [(OBJECT_BODIES[m.object], m) for m in tags.objects.values()]
    mounts += [("table", m) for m in tags.reference]
    for body_name, m in mounts:
        name = f"tag{m.id}"
        tex = spec.add_texture()
        tex.name = name
        tex.type = mujoco.mjtTexture.mjTEXTURE_2D
        tex.file = str(tag_image_path(tags.family, m.id))
        mat = spec.add_material()
        mat.name = name
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
        half = m.size * 10 / 8 / 2
        R = m.pose[:3, :3]
        g = _geom(spec.body(body_name), "box", (half, half, TAG_CARD_HALF_THICKNESS),
                  m.pose[:3, 3] - TAG_CARD_HALF_THICKNESS * R[:, 2], quat_from_rotation(R)[[3, 0, 1, 2]],
                  name=f"{name}_card", collide=False)
        g.material = name
        g.group = TAG_GROUP


def build_spec(sim: SimConfig | None = None, layout: LayoutConfig | None = None):
    """The full scene as an ``mujoco.MjSpec`` (uncompiled)."""
    import mujoco

    sim = sim or SimConfig.load()
    layout = layout or LayoutConfig.load()
    _, cameras = load_cameras()
    spec = mujoco.MjSpec()
    spec.modelname = "causeway_xarm6_cell"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.balanceinertia = True  # UFACTORY link2 inertia violates A+B>=C slightly
    spec.option.timestep = sim.timestep
    spec.option.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[sim.integrator]
    spec.option.cone = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
                        "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}[sim.cone]
    spec.option.impratio = sim.impratio
    spec.option.iterations = sim.iterations
    spec.option.noslip_iterations = sim.noslip_iterations
    spec.visual.quality.shadowsize = 0  # shadows off
    spec.visual.quality.offsamples = 0  # no MSAA
    spec.visual.global_.offwidth = max(TAG_STREAM_MAX_PX, max(c.width for c in cameras.values()))
    spec.visual.global_.offheight = max(TAG_STREAM_MAX_PX, max(c.height for c in cameras.values()))
    spec.visual.headlight.ambient = (0.35, 0.35, 0.35)
    spec.visual.headlight.diffuse = (0.45, 0.45, 0.45)
    _add_robot(spec, sim, cameras)
    _add_environment(spec, sim, layout, cameras)
    _add_tags(spec)
    return spec


def _cache_key() -> str:
    """Hash of every input of the MJCF, and of the URDF's resolved location: the MJCF names the
    meshes by absolute path, so two checkouts of the same files must not share one cache entry
    (the other checkout's meshes go when it is deleted)."""
    h = hashlib.sha256()
    urdf = urdf_path()
    from causeway_core.paths import config_file

    h.update(str(urdf.resolve()).encode())

    for path in (urdf, config_file("sim.yaml"), config_file("cameras.yaml"), config_file("tags.yaml"),
                 sim_bridge_config_dir() / "layout.yaml", Path(__file__),
                 Path(__file__).with_name("urdf_to_mjcf.py")):
        h.update(path.read_bytes())
    import mujoco

    h.update(mujoco.__version__.encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("CAUSEWAY_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "causeway"
    )
    return Path(base) / "sim_bridge"


def scene_xml_path(rebuild: bool = False) -> Path:
    """Build (if needed) and return the cached MJCF of the scene."""
    path = cache_dir() / f"scene_{_cache_key()}.xml"
    if rebuild or not path.is_file():
        spec = build_spec()
        spec.compile()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(spec.to_xml())
        tmp.replace(path)
    return path


def build_model(rebuild: bool = False):
    """Compiled ``mujoco.MjModel`` of the scene (from the cached MJCF)."""
    import mujoco

    return mujoco.MjModel.from_xml_path(str(scene_xml_path(rebuild)))
