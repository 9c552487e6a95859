"""SimWorld: the direct (no ROS) Python API over the MuJoCo twin of the Causeway cell.

    world = SimWorld(render=True)
    obs = world.reset("plate", init_index=3, seed=0)
    obs = world.step([dx, dy, dz, drx, dry, drz, g])   # DESIGN.md §6 action, one 0.1 s step
    world.success("plate")

Action (conventions, DESIGN.md §6): EE translation dp and rotation-vector dr increments in the
world frame (link_base), R+ = Exp(dr) R, applied to the *measured* TCP pose; g = absolute gripper
closure in [0, 1] (drive_joint target 0.85 g). The EE target is turned into joint targets by the
shared Pinocchio IK (``causeway_core.kinematics``), limited to the joint velocity limits over the
step, and the position servos' setpoints are ramped linearly over the physics substeps (like a
joint trajectory controller interpolating between points).

Observation dict: ``images`` {front, wrist} uint8 HxWx3 (absent when rendering is off),
``joint_positions`` (7,) joint1..6 + drive_joint (rad), ``ee_position`` (3,) m, ``ee_rotation``
(3,3), ``gripper`` closure in [0,1], ``objects`` {name: (p (3,), quat xyzw (4,))}, ``time`` s,
``step`` int, ``held`` name of the object both finger pads touch (or None; sim-only privileged).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from causeway_core.kinematics import IKConfig, XArm6Kinematics  # noqa: E402
from sim_bridge import tasks as task_defs  # noqa: E402
from sim_bridge.config import (  # noqa: E402
    ARM_JOINTS,
    GRIPPER_CLOSED_RAD,
    GRIPPER_JOINT,
    LayoutConfig,
    RobotConfig,
    SimConfig,
    load_cameras,
)
from sim_bridge.scene import OBJECT_BODIES, OBJECT_NAMES, PAD_GEOMS, build_model  # noqa: E402

_STEP_IK = IKConfig(max_iters=30, pos_tol=2e-4, rot_tol=2e-3)
SETTLE_STEPS_AT_RESET = 3  # policy steps of physics after placing objects (they settle on supports)


class SimWorld:
    """MuJoCo xArm 6 cell with the four tasks (see module docstring)."""

    def __init__(self, render: bool = True, sim: SimConfig | None = None,
                 layout: LayoutConfig | None = None, robot: RobotConfig | None = None) -> None:
        import mujoco

        self._mj = mujoco
        self.sim = sim or SimConfig.load()
        self.layout = layout or LayoutConfig.load()
        self.robot = robot or RobotConfig.load()
        self.camera_rate_hz, self.cameras = load_cameras()
        self.model = build_model()
        self.data = mujoco.MjData(self.model)
        self.kin = XArm6Kinematics()
        self.render_enabled = bool(render)
        self.substeps = self.sim.substeps
        self.dt = self.sim.policy_dt

        m = self.model
        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._arm_qadr = np.array([m.jnt_qposadr[jid(n)] for n in ARM_JOINTS])
        self._arm_dadr = np.array([m.jnt_dofadr[jid(n)] for n in ARM_JOINTS])
        self._grip_qadr = m.jnt_qposadr[jid(GRIPPER_JOINT)]
        self._mimic_qadr = [m.jnt_qposadr[jid(n)] for n in (
            "left_finger_joint", "left_inner_knuckle_joint", "right_outer_knuckle_joint",
            "right_finger_joint", "right_inner_knuckle_joint")]
        self._button_qadr = m.jnt_qposadr[jid("button_press")]
        self._drawer_qadr = m.jnt_qposadr[jid("drawer_slide")]
        self._free_qadr = {n: m.jnt_qposadr[jid(f"{n}_free")] for n in ("bowl", "corn")}
        self._free_dadr = {n: m.jnt_dofadr[jid(f"{n}_free")] for n in ("bowl", "corn")}
        self._arm_act = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_servo")
                                  for n in ARM_JOINTS])
        self._grip_act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "gripper_servo")
        self._tcp_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self._body = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for n, b in OBJECT_BODIES.items()}
        self._static_root = {
            "plate": "plate", "shelf": "shelf", "button": "button_base", "drawer": "drawer_cabinet"}
        self._static_body = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b)
                             for n, b in self._static_root.items()}
        self._static_nominal_pos = {n: m.body_pos[b].copy() for n, b in self._static_body.items()}
        self._pad_geoms = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in PAD_GEOMS}
        self._object_of_body = {}
        for name, b in self._body.items():
            self._object_of_body[b] = name
        self.vel_limit = np.array(self.robot.velocity)
        self._renderers: dict = {}
        self._scene_option = mujoco.MjvOption()
        self._scene_option.geomgroup[:] = [1, 1, 1, 0, 0, 0]  # hide collision (3), sites (4), tags (5)
        self._tag_option = mujoco.MjvOption()
        self._tag_option.geomgroup[:] = [1, 1, 1, 0, 0, 1]
        self.task: str | None = None
        self.step_count = 0
        self.button_pressed = False
        self.last_ik = None
        self._q_cmd = np.array(self.robot.home)
        self._g_cmd = 0.0

    # ------------------------------------------------------------------ state setting
    def reset(self, task: str, init_index: int, seed: int, render: bool | None = None) -> dict:
        """Scene for ``task`` at initial state ``init_index`` with ``seed``; robot at home, open."""
        mj = self._mj
        task_defs.check_task(task)
        placements = task_defs.initial_placements(self.layout, init_index, seed)
        m, d = self.model, self.data
        mj.mj_resetData(m, d)
        for name, body in self._static_body.items():
            pl = placements[name]
            pos = self._static_nominal_pos[name].copy()
            pos[:2] = (pl.x, pl.y)
            m.body_pos[body] = pos
        for name in ("bowl", "corn"):
            pl = placements[name]
            adr = self._free_qadr[name]
            z = self.layout.objects["bowl"]["height"] / 2 if name == "bowl" else self.layout.objects["corn"]["radius"]
            d.qpos[adr:adr + 3] = (pl.x, pl.y, z + 0.001)
            d.qpos[adr + 3:adr + 7] = (np.cos(pl.yaw / 2), 0.0, 0.0, np.sin(pl.yaw / 2))
        d.qpos[self._drawer_qadr] = self.layout.objects["drawer"]["open_distance"]
        self.task = task
        self.set_joint_state(self.robot.home, 0.0)
        self.step_count = 0
        self.button_pressed = False
        for _ in range(SETTLE_STEPS_AT_RESET):
            self._advance(self._q_cmd, self._g_cmd)
        self.step_count = 0
        self.button_pressed = False
        return self.observe(render)

    def set_joint_state(self, arm_q, gripper_closure: float = 0.0) -> None:
        """Teleport the arm (joint1..6, rad) and gripper (closure [0,1]); servos hold it there."""
        arm_q = np.asarray(arm_q, dtype=float).reshape(-1)
        if arm_q.shape != (6,):
            raise ValueError(f"arm_q must have 6 joint positions, got {arm_q.shape}")
        lo, hi = np.array(self.robot.lower), np.array(self.robot.upper)
        if np.any(arm_q < lo - 1e-9) or np.any(arm_q > hi + 1e-9):
            raise ValueError(f"arm_q {arm_q} outside the joint limits")
        if not 0.0 <= gripper_closure <= 1.0:
            raise ValueError(f"gripper_closure must be in [0, 1], got {gripper_closure}")
        d = self.data
        d.qpos[self._arm_qadr] = arm_q
        d.qvel[self._arm_dadr] = 0.0
        qg = GRIPPER_CLOSED_RAD * gripper_closure
        d.qpos[self._grip_qadr] = qg
        for adr in self._mimic_qadr:
            d.qpos[adr] = qg
        self._q_cmd = arm_q.copy()
        self._g_cmd = float(gripper_closure)
        d.ctrl[self._arm_act] = arm_q
        d.ctrl[self._grip_act] = qg
        self._mj.mj_forward(self.model, d)

    # ------------------------------------------------------------------ stepping
    def step(self, action, render: bool | None = None) -> dict:
        """Apply one 7-D EE-delta action for one policy step (0.1 s)."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (7,):
            raise ValueError(f"action must be 7-D [dx,dy,dz,drx,dry,drz,g], got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action has non-finite entries: {a}")
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        q = self.arm_q()
        res = self.kin.apply_ee_delta(q, a[:3], a[3:6], _STEP_IK)
        self.last_ik = res
        q_target = np.clip(res.q, q - self.vel_limit * self.dt, q + self.vel_limit * self.dt)
        self._advance(q_target, float(np.clip(a[6], 0.0, 1.0)))
        self.step_count += 1
        return self.observe(render)

    def step_joints(self, arm_q_target, gripper_closure: float, render: bool | None = None) -> dict:
        """One policy step toward joint targets directly (no IK): for joint-space references."""
        q = self.arm_q()
        target = np.clip(np.asarray(arm_q_target, float), q - self.vel_limit * self.dt, q + self.vel_limit * self.dt)
        self._advance(target, float(np.clip(gripper_closure, 0.0, 1.0)))
        self.step_count += 1
        return self.observe(render)

    def advance_setpoints(self, arm_q_target, gripper_closure: float, substeps: int) -> None:
        """Run ``substeps`` physics steps ramping the servo setpoints to the given targets (the
        sim_node's joint-trajectory controller tick; no IK, no velocity cap: the caller's job)."""
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        target = np.asarray(arm_q_target, dtype=float).reshape(6)
        if not np.all(np.isfinite(target)) or not np.isfinite(gripper_closure):
            raise ValueError("non-finite setpoint")
        self._advance(target, float(np.clip(gripper_closure, 0.0, 1.0)), substeps)

    def _advance(self, q_target: np.ndarray, g: float, substeps: int | None = None) -> None:
        """Ramp servo setpoints from the previous command to the new one over the substeps."""
        mj, m, d = self._mj, self.model, self.data
        q_start = self._q_cmd.copy()
        q_target = np.clip(q_target, np.array(self.robot.lower), np.array(self.robot.upper))
        g_start, g_target = self._g_cmd, g
        n = substeps or self.substeps
        threshold = -self.layout.success["button_pressed_travel"]
        for i in range(1, n + 1):
            s = i / n
            d.ctrl[self._arm_act] = q_start + s * (q_target - q_start)
            d.ctrl[self._grip_act] = GRIPPER_CLOSED_RAD * (g_start + s * (g_target - g_start))
            mj.mj_step(m, d)
            if d.qpos[self._button_qadr] < threshold:
                self.button_pressed = True
        self._q_cmd = q_target.copy()
        self._g_cmd = g_target

    # ------------------------------------------------------------------ reading
    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self._arm_qadr].copy()

    def arm_qvel(self) -> np.ndarray:
        """Measured arm joint velocities (joint1..6, rad/s)."""
        return self.data.qvel[self._arm_dadr].copy()

    def gripper_closure(self) -> float:
        return float(np.clip(self.data.qpos[self._grip_qadr] / GRIPPER_CLOSED_RAD, 0.0, 1.0))

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """TCP pose in link_base from MuJoCo (equals Pinocchio FK of arm_q(); tested)."""
        return self.data.site_xpos[self._tcp_site].copy(), self.data.site_xmat[self._tcp_site].reshape(3, 3).copy()

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(p (3,), R (3,3)) of an object's frame (see sim_bridge.scene docstring)."""
        if name not in self._body:
            raise ValueError(f"unknown object {name!r}; known: {OBJECT_NAMES}")
        b = self._body[name]
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{name: (p, quat xyzw)} in OBJECT_NAMES order."""
        out = {}
        for name in OBJECT_NAMES:
            b = self._body[name]
            w, x, y, z = self.data.xquat[b]
            out[name] = (self.data.xpos[b].copy(), np.array([x, y, z, w]))
        return out

    def object_speed(self, name: str) -> float:
        if name not in self._free_dadr:
            return 0.0
        adr = self._free_dadr[name]
        return float(np.linalg.norm(self.data.qvel[adr:adr + 3]))

    def touching(self) -> dict[str, set[str]]:
        """{pad geom name: set of object names it is in contact with}."""
        mj, m, d = self._mj, self.model, self.data
        out = {g: set() for g in PAD_GEOMS}
        for i in range(d.ncon):
            c = d.contact[i]
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a in self._pad_geoms:
                    obj = self._object_of_body.get(int(m.geom_bodyid[b]))
                    if obj is not None:
                        out[mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, a)].add(obj)
        return out

    def held_object(self) -> str | None:
        """Name of the object both finger pads touch (a two-finger grasp), else None."""
        t = self.touching()
        both = t[PAD_GEOMS[0]] & t[PAD_GEOMS[1]]
        for name in ("bowl", "corn"):
            if name in both:
                return name
        return None

    def touched_by_fingers(self, name: str) -> bool:
        t = self.touching()
        return any(name in s for s in t.values())

    def success(self, task: str | None = None) -> bool:
        """The task's success predicate (sim_bridge.tasks) on the current state."""
        task = task_defs.check_task(task or self.task)
        if task == "button":
            return self.button_pressed
        if task in ("plate", "shelf"):
            p, R = self.object_pose("bowl")
            support_p, _ = self.object_pose(task)
            return task_defs.bowl_rests_on(self.layout, p, R, self.object_speed("bowl"),
                                           self.touched_by_fingers("bowl"), task, support_p)
        p, _ = self.object_pose("corn")
        tray_p, tray_R = self.object_pose("drawer")
        return task_defs.corn_in_drawer(self.layout, p, self.object_speed("corn"),
                                        self.touched_by_fingers("corn"), tray_p, tray_R)

    def render(self, camera: str, size: tuple[int, int] | None = None, tags: bool = False) -> np.ndarray:
        """uint8 HxWx3 image of a configured camera (EGL offscreen, collision geoms hidden).

        size: (width, height) in px instead of the camera's (same pose and vertical field of view:
        the localizer's higher-resolution stream); tags: draw the AprilTag cards (scene.TAG_GROUP)."""
        if camera not in self.cameras:
            raise ValueError(f"unknown camera {camera!r}; configured: {sorted(self.cameras)}")
        cfg = self.cameras[camera]
        width, height = size if size is not None else (cfg.width, cfg.height)
        key = (int(width), int(height))
        if key not in self._renderers:
            self._renderers[key] = self._mj.Renderer(self.model, height=key[1], width=key[0])
        r = self._renderers[key]
        r.update_scene(self.data, camera=camera, scene_option=self._tag_option if tags else self._scene_option)
        return r.render().copy()

    def camera_pose(self, camera: str) -> np.ndarray:
        """4×4 pose of a camera's optical frame (z forward, x right, y down) in link_base, now."""
        cid = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise ValueError(f"unknown camera {camera!r}")
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])  # MuJoCo: -z forward, +y up
        T[:3, 3] = self.data.cam_xpos[cid]
        return T

    def observe(self, render: bool | None = None) -> dict:
        render = self.render_enabled if render is None else render
        p, R = self.ee_pose()
        q = np.concatenate([self.arm_q(), [self.data.qpos[self._grip_qadr]]])
        obs = {
            "joint_positions": q,
            "ee_position": p,
            "ee_rotation": R,
            "gripper": self.gripper_closure(),
            "objects": self.object_poses(),
            "time": float(self.data.time),
            "step": self.step_count,
            "held": self.held_object(),
        }
        if render:
            obs["images"] = {name: self.render(name) for name in ("front", "wrist")}
        return obs

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
