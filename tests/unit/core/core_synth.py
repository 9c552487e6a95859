"""Synthetic demonstrations with known geometry for the core-math tests (10 Hz steps).

Pick-and-place: straight-line approach at constant speed to the contact pose, close (closure
ramps 0 → 0.25 → 0.5 and stalls at 0.5: the object is in the hand), lift straight up carrying
the object, then move toward the destination. Button: straight-line approach to the button and
back, gripper open throughout.
"""

from __future__ import annotations

import numpy as np

from causeway_core.geometry import so3_exp
from causeway_core.state import Demonstration

#: Top-down gripper: approach axis ẑ_w = −world z.
R_DOWN = so3_exp([np.pi, 0.0, 0.0])
CONTACT_OFFSET = np.array([0.0, 0.0, 0.02])  # TCP − object centre at contact (m)
STEP = 0.01  # approach speed, m per step


def pick_place_demo(
    task="plate",
    obj="bowl",
    dest="plate",
    obj_pos=(0.45, 0.0, 0.05),
    dest_pos=(0.45, 0.3, 0.02),
    approach_dir=(0.0, 0.0, 1.0),
    n_approach=30,
    rot_rate=(0.0, 0.0, 0.0),
    R_base=R_DOWN,
    others=None,
):
    """Returns (demo, info) with info holding the contact/grasp steps and poses."""
    obj_pos = np.asarray(obj_pos, float)
    dest_pos = np.asarray(dest_pos, float)
    u = np.asarray(approach_dir, float)
    u = u / np.linalg.norm(u)
    contact = obj_pos + CONTACT_OFFSET
    pos, rot, grip, cmd, opos = [], [], [], [], []
    # Approach: step k at distance (n_approach − k)·STEP from the contact pose.
    for k in range(n_approach + 1):
        pos.append(contact + (n_approach - k) * STEP * u)
        rot.append(so3_exp(np.asarray(rot_rate) * k) @ R_base)
        grip.append(0.0)
        cmd.append(0.0)
        opos.append(obj_pos)
    t_c = n_approach  # first closing command
    cmd[-1] = 1.0
    R_c = rot[-1]
    for closure in (0.25, 0.5, 0.5):  # fingers close and stall on the object
        pos.append(contact.copy())
        rot.append(R_c)
        grip.append(closure)
        cmd.append(1.0)
        opos.append(obj_pos)
    t_g = t_c + 3
    for k in range(1, 11):  # lift 0.015 m per step with the object
        p = contact + np.array([0.0, 0.0, 0.015 * k])
        pos.append(p)
        rot.append(R_c)
        grip.append(0.5)
        cmd.append(1.0)
        opos.append(p - CONTACT_OFFSET)
    top = pos[-1]
    goal = dest_pos + np.array([0.0, 0.0, 0.2])
    for k in range(1, 11):  # transport
        p = top + (goal - top) * k / 10
        pos.append(p)
        rot.append(R_c)
        grip.append(0.5)
        cmd.append(1.0)
        opos.append(p - CONTACT_OFFSET)
    T = len(pos)
    object_pos = {obj: np.asarray(opos), dest: np.tile(dest_pos, (T, 1))}
    for name, p in (others or {}).items():
        object_pos[name] = np.tile(np.asarray(p, float), (T, 1))
    demo = Demonstration(task, np.asarray(pos), np.asarray(rot), np.asarray(grip), np.asarray(cmd), object_pos)
    return demo, {"t_contact": t_c, "t_grasp": t_g, "contact": contact, "u": u, "obj": obj_pos, "dest": dest_pos}


def button_demo(button_pos=(0.3, -0.2, 0.05), approach_dir=(0.0, 0.0, 1.0), n_approach=30, others=None):
    b = np.asarray(button_pos, float)
    u = np.asarray(approach_dir, float)
    u = u / np.linalg.norm(u)
    contact = b + CONTACT_OFFSET
    pos = [contact + (n_approach - k) * STEP * u for k in range(n_approach + 1)]
    pos += [contact + k * STEP * u for k in range(1, 11)]
    T = len(pos)
    object_pos = {"button": np.tile(b, (T, 1))}
    for name, p in (others or {}).items():
        object_pos[name] = np.tile(np.asarray(p, float), (T, 1))
    demo = Demonstration("button", np.asarray(pos), np.tile(R_DOWN, (T, 1, 1)), np.zeros(T), np.zeros(T), object_pos)
    return demo, {"t_contact": n_approach, "contact": contact, "u": u}
