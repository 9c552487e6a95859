"""Scripted expert for the four sim tasks: Cartesian waypoints servoed with the 7-D EE-delta action.

It reads privileged simulator state (object poses, which object the pads hold) and emits the
same action a policy would (DESIGN.md §6): per step a translation increment clipped to a speed,
a rotation-vector increment log(R_goal R^T) clipped to an angular speed, and the absolute gripper
closure g. Orientation is always top-down: R_down(yaw) = Rz(yaw) diag(1,-1,-1) (TCP +z = world -z);
the fingers close along the TCP y axis.

Phases (re-planned from the current state, so it can start anywhere — e.g. mid-way through
another task holding the wrong object):
  RELEASE  open the gripper in place (if closed and not holding o_B)
  RETREAT  straight up to the safe height
  ABOVE    above the grasp / press point          (transit speed)
  DESCEND  to the grasp / press height            (fine speed)
  CLOSE    close the gripper until it stalls; grasp checked (both pads on o_B) else retry
  LIFT     up to the carry height holding o_B
  CARRY    above the destination, held object's offset compensated
  LOWER    to the place height
  OPEN     release
  PRESS    (button) keep pushing for ``press_hold_steps`` after the cap latched
  DEPART   up, then DONE (hold still)
Button: ABOVE (gripper closing on the way) -> DESCEND -> PRESS -> DEPART. The demos lift only
after the cap is pushed on past the latch: a policy that lifted as soon as the latch was reached
took the decision one step early in 6-8 of 24 trials (4.5 of 6 mm travel;
docs/results/log/2026-12-history.md).
Timing (10 Hz): the grasp closes around policy steps 45-60 from the home pose and tasks finish
within ~150 steps (tests/unit/sim/test_expert.py checks success within 160 steps for every task from
two initial states, and the grasp at steps 40-70; `causeway collect` counts the episodes it fails).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_bridge.tasks import check_task

TASK_OBJECT = {"button": "button", "plate": "bowl", "shelf": "bowl", "corn": "corn"}
TASK_DESTINATION = {"button": None, "plate": "plate", "shelf": "shelf", "corn": "drawer"}


@dataclass(frozen=True)
class ExpertConfig:
    v_transit: float = 0.011      # m per step (0.11 m/s)
    v_fine: float = 0.007         # m per step near objects
    w_max: float = 0.10           # rad per step
    reach_tol: float = 0.005      # m, waypoint reached
    rot_tol: float = 0.05         # rad
    safe_z: float = 0.20          # m, TCP height for retreat
    carry_z: float = 0.19         # m, TCP height while carrying
    pregrasp_dz: float = 0.09     # m above the grasp height
    bowl_grasp_dz: float = -0.011 # TCP z relative to the bowl centre
    corn_grasp_dz: float = -0.018 # TCP z relative to the cob centre
    # Which of the two TCP yaws that put the fingers across the cob (its axis and axis + pi; the
    # gripper is symmetric) the expert turns to. None: the one nearest the current TCP yaw. The
    # layout lays the cob along world y (+/- 0.3 rad) and the TCP starts along world x, so that rule
    # turns by about +90 deg in some scenes and -90 deg in look-alike ones (the demos' open-phase T*
    # spreads 1.23 rad). A world yaw here instead picks the one nearest it: with pi/2 every corn
    # demo turns the same way, continuously in the cob's yaw.
    corn_grasp_yaw: float | None = None
    press_depth: float = 0.011    # m, TCP below the cap's rest top (closed fingertips ~ TCP-2.5 mm)
    press_hold_steps: int = 2     # steps of pushing on after the cap latched (6 of its 12 mm travel)
    place_drop: float = 0.008     # m, object bottom above the support at release
    drawer_drop: float = 0.012    # m, cob bottom above the tray wall top at release
    close_steps: int = 7          # steps of g=1 before checking the grasp
    open_steps: int = 5
    max_retries: int = 2


def r_down(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def _log(R: np.ndarray) -> np.ndarray:
    cos = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = math.acos(cos)
    if th < 1e-9:
        return np.zeros(3)
    if th > math.pi - 1e-6:
        # axis from the symmetric part
        A = (R + np.eye(3)) / 2
        k = int(np.argmax(np.diag(A)))
        axis = A[:, k] / math.sqrt(max(A[k, k], 1e-12))
        return axis * th
    return th / (2 * math.sin(th)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def _wrap_half_pi(a: float) -> float:
    """Wrap to (-pi/2, pi/2]: a parallel gripper is symmetric under yaw + pi."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


def tcp_yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


class ScriptedExpert:
    """Waypoint expert; call :meth:`reset` with the task, then :meth:`act` each step."""

    def __init__(self, config: ExpertConfig = ExpertConfig()) -> None:
        self.cfg = config
        self.task: str | None = None
        self.phase = "INIT"
        self.phase_steps = 0
        self.retries = 0
        self.grasp_step: int | None = None
        self._yaw_goal = 0.0
        self._hold = None

    def reset(self, task: str) -> None:
        self.task = check_task(task)
        self.phase = "INIT"
        self.phase_steps = 0
        self.retries = 0
        self.grasp_step = None
        self._hold = None

    # ------------------------------------------------------------------ helpers
    def _goto(self, world, p_goal, R_goal, g, v) -> tuple[np.ndarray, bool]:
        p, R = world.ee_pose()
        dp = np.asarray(p_goal) - p
        dist = float(np.linalg.norm(dp))
        if dist > v:
            dp *= v / dist
        dr = _log(R_goal @ R.T)
        ang = float(np.linalg.norm(dr))
        if ang > self.cfg.w_max:
            dr *= self.cfg.w_max / ang
        reached = dist < self.cfg.reach_tol and ang < self.cfg.rot_tol
        return np.concatenate([dp, dr, [g]]), reached

    def _set(self, phase: str) -> None:
        self.phase = phase
        self.phase_steps = 0

    def _grasp_target(self, world) -> tuple[np.ndarray, float]:
        obj = TASK_OBJECT[self.task]
        p_obj, R_obj = world.object_pose(obj)
        _, R = world.ee_pose()
        yaw_now = tcp_yaw(R)
        if obj == "corn":
            cob_yaw = math.atan2(R_obj[1, 0], R_obj[0, 0])
            ref = yaw_now if self.cfg.corn_grasp_yaw is None else self.cfg.corn_grasp_yaw
            yaw = ref + _wrap_half_pi(cob_yaw - ref)  # TCP x parallel to the cob axis
            return p_obj + np.array([0, 0, self.cfg.corn_grasp_dz]), yaw
        if obj == "bowl":
            return p_obj + np.array([0, 0, self.cfg.bowl_grasp_dz]), yaw_now
        # button: cap origin is its top surface centre at rest (cap moves when pressed)
        rest_top = p_obj.copy()
        rest_top[2] = world.layout.objects["button"]["base_half_size"][2] * 2 + \
            world.layout.objects["button"]["cap_half_height"] * 2
        return rest_top - np.array([0, 0, self.cfg.press_depth]), yaw_now

    def _place_target(self, world) -> tuple[np.ndarray, float]:
        """TCP goal that puts the held object's centre over the destination (offset kept)."""
        obj, dest = TASK_OBJECT[self.task], TASK_DESTINATION[self.task]
        p, R = world.ee_pose()
        p_obj, R_obj = world.object_pose(obj)
        offset = p - p_obj  # TCP relative to the held object (world frame)
        lay = world.layout.objects
        if dest in ("plate", "shelf"):
            d_p, _ = world.object_pose(dest)
            obj_goal = np.array([d_p[0], d_p[1], d_p[2] + lay["bowl"]["height"] / 2 + self.cfg.place_drop])
            return obj_goal + offset, tcp_yaw(R)
        # drawer: centre of the exposed tray opening, cob axis along the tray's y (world y)
        tray_p, _ = world.object_pose("drawer")
        cab_x = world.model.body_pos[world._static_body["drawer"]][0]
        front_face = cab_x - lay["drawer"]["cabinet_half_size"][0]
        inner_back = tray_p[0] + lay["drawer"]["tray_inner_half_size"][0]
        inner_front = tray_p[0] - lay["drawer"]["tray_inner_half_size"][0]
        x_goal = 0.5 * (inner_front + min(front_face, inner_back))
        z_goal = lay["drawer"]["tray_wall_height"] + self.cfg.drawer_drop + lay["corn"]["radius"]
        cob_yaw = math.atan2(R_obj[1, 0], R_obj[0, 0])
        yaw_now = tcp_yaw(R)
        yaw_goal = yaw_now + _wrap_half_pi(math.pi / 2 - cob_yaw)
        # rotating the TCP about its own vertical axis swings the object's offset with it
        dyaw = yaw_goal - yaw_now
        c, s = math.cos(dyaw), math.sin(dyaw)
        off_xy = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
        return np.array([x_goal + off_xy[0], tray_p[1] + off_xy[1], z_goal + offset[2]]), yaw_goal

    # ------------------------------------------------------------------ policy
    def act(self, world) -> np.ndarray:
        if self.task is None:
            raise RuntimeError("ScriptedExpert.reset(task) first")
        cfg = self.cfg
        obj = TASK_OBJECT[self.task]
        p, R = world.ee_pose()
        g_now = world.gripper_closure()
        held = world.held_object()
        self.phase_steps += 1

        if self.phase == "INIT":
            if self.task != "button" and held == obj:
                self._set("LIFT")
            elif g_now > 0.15 and (self.task == "button" or held != obj) and held is not None:
                self._set("RELEASE")
            elif g_now > 0.15 and self.task != "button":
                self._set("RELEASE")
            elif p[2] < cfg.safe_z - 0.03 and np.linalg.norm(p[:2] - self._grasp_target(world)[0][:2]) > 0.03:
                self._set("RETREAT")
            else:
                self._set("ABOVE")

        if self.phase == "RELEASE":
            if self.phase_steps > cfg.open_steps and g_now < 0.1:
                self._set("RETREAT")
            else:
                return np.array([0, 0, 0, 0, 0, 0, 0.0])

        g_travel = 1.0 if self.task == "button" else 0.0
        if self.phase == "RETREAT":
            goal = np.array([p[0], p[1], max(p[2], cfg.safe_z)])
            a, reached = self._goto(world, goal, r_down(tcp_yaw(R)), g_travel, cfg.v_transit)
            if reached or p[2] >= cfg.safe_z - cfg.reach_tol:
                self._set("ABOVE")
            else:
                return a

        if self.phase == "ABOVE":
            target, yaw = self._grasp_target(world)
            goal = target + np.array([0, 0, cfg.pregrasp_dz])
            a, reached = self._goto(world, goal, r_down(yaw), g_travel, cfg.v_transit)
            if reached:
                self._yaw_goal = yaw
                self._set("DESCEND")
            else:
                return a

        if self.phase == "DESCEND":
            target, yaw = self._grasp_target(world)
            a, reached = self._goto(world, target, r_down(yaw), g_travel, cfg.v_fine)
            if self.task == "button":
                if world.button_pressed:
                    self._set("PRESS")
                elif self.phase_steps > 40:
                    self._set("RETREAT")  # could not press: start over from above
                else:
                    return a
            elif reached:
                self._set("CLOSE")
            else:
                return a

        if self.phase == "CLOSE":
            if self.phase_steps <= cfg.close_steps:
                return np.array([0, 0, 0, 0, 0, 0, 1.0])
            if held == obj:
                self.grasp_step = world.step_count
                self._set("LIFT")
            else:
                self.retries += 1
                self._set("RELEASE")

        if self.phase == "LIFT":
            if held != obj and self.phase_steps > 2:
                self._set("RELEASE")
                return np.array([0, 0, 0, 0, 0, 0, 0.0])
            goal = np.array([p[0], p[1], cfg.carry_z])
            a, reached = self._goto(world, goal, R if self.phase_steps > 1 else R, 1.0, cfg.v_transit)
            a[3:6] = 0.0
            if p[2] > cfg.carry_z - 0.01:
                self._set("CARRY")
            else:
                return a

        if self.phase == "CARRY":
            if held != obj:
                self._set("RELEASE")
                return np.array([0, 0, 0, 0, 0, 0, 0.0])
            goal, yaw = self._place_target(world)
            goal = np.array([goal[0], goal[1], max(cfg.carry_z, goal[2])])
            a, reached = self._goto(world, goal, r_down(yaw), 1.0, cfg.v_transit)
            if np.linalg.norm(goal[:2] - p[:2]) < cfg.reach_tol and reached:
                self._set("LOWER")
            else:
                return a

        if self.phase == "LOWER":
            goal, yaw = self._place_target(world)
            a, reached = self._goto(world, goal, r_down(yaw), 1.0, cfg.v_transit)
            if reached:
                self._set("OPEN")
            else:
                return a

        if self.phase == "OPEN":
            if self.phase_steps <= cfg.open_steps:
                return np.array([0, 0, 0, 0, 0, 0, 0.0])
            self._set("DEPART")

        if self.phase == "PRESS":
            if self.phase_steps < cfg.press_hold_steps:
                target, yaw = self._grasp_target(world)
                return self._goto(world, target, r_down(yaw), 1.0, cfg.v_fine)[0]
            self._set("DEPART")

        if self.phase == "DEPART":
            g = 1.0 if self.task == "button" else 0.0
            goal = np.array([p[0], p[1], cfg.safe_z])
            a, reached = self._goto(world, goal, r_down(tcp_yaw(R)), g, cfg.v_transit)
            a[3:6] = 0.0
            if p[2] > cfg.safe_z - 0.02 or self.phase_steps > 15:
                self._set("DONE")
            else:
                return a

        # DONE: hold still
        return np.array([0, 0, 0, 0, 0, 0, 1.0 if self.task == "button" else 0.0])
