"""The four tasks in simulation: initial states and success predicates (paper Sec. VI tasks).

Task names, instructions, o_B and d_B come from the shared library
(``causeway_core.tasks.load_task_library()``, hardware_config/config/tasks.yaml); this module
adds what only the simulation knows: where objects start and when a task counts as done.

Initial states: one scene layout for all tasks (all six objects always present). Initial-state
index k in [0, count) is a *nominal* placement: every object's nominal (x, y, yaw) from
layout.yaml plus a fixed offset drawn uniformly within ``nominal_offset`` from
``numpy.random.default_rng([nominal_seed, k])``. The ``seed`` adds Gaussian variation
(``seed_noise``) on top, so (task, k, seed) is reproducible.

Success predicates (all evaluated on the MuJoCo state, world frame, SI units):
  button  the cap's slide travel exceeded ``button_pressed_travel`` at some physics step since
          reset (latched by SimWorld: a press springs back).
  plate   the bowl rests on the plate: bowl bottom within ``rest_height_tol`` of the plate top,
  shelf   (resp. shelf top), bowl centre inside the support's footprint shrunk by
          ``rest_xy_margin``, bowl axis tilt below ``rest_max_tilt``, speed below
          ``rest_max_speed``, and neither finger touching the bowl.
  corn    the corn's centre lies inside the drawer tray's interior box (tray frame, shrunk by
          ``drawer_inner_margin``, between the floor and the wall top), speed below
          ``rest_max_speed`` and not touched by the fingers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_bridge.config import LayoutConfig

SIM_TASKS = ("button", "plate", "shelf", "corn")
PLACED_OBJECTS = ("bowl", "corn", "plate", "shelf", "button", "drawer")


@dataclass(frozen=True)
class Placement:
    """Object placement on the table: xy (m) in link_base and yaw (rad) about world z."""

    x: float
    y: float
    yaw: float


def check_task(task: str) -> str:
    if task not in SIM_TASKS:
        raise ValueError(f"unknown task {task!r}; the simulation knows {SIM_TASKS}")
    return task


def initial_placements(layout: LayoutConfig, init_index: int, seed: int) -> dict[str, Placement]:
    """Placements of all objects for initial state ``init_index`` varied by ``seed``."""
    if not isinstance(init_index, (int, np.integer)) or not 0 <= init_index < layout.n_initial_states:
        raise ValueError(f"init_index must be an int in [0, {layout.n_initial_states}), got {init_index!r}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    nominal_rng = np.random.default_rng([layout.nominal_seed, int(init_index)])
    seed_rng = np.random.default_rng([layout.nominal_seed, int(init_index), int(seed), 7919])
    out = {}
    for name in PLACED_OBJECTS:
        obj = layout.objects[name]
        off = layout.nominal_offset.get(name, {"xy": 0.0, "yaw": 0.0})
        dxy = nominal_rng.uniform(-off["xy"], off["xy"], size=2)
        dyaw = nominal_rng.uniform(-off["yaw"], off["yaw"]) if off["yaw"] > 0 else 0.0
        movable = name in ("bowl", "corn")
        nxy = seed_rng.normal(0.0, layout.seed_noise_xy, size=2)
        nyaw = seed_rng.normal(0.0, layout.seed_noise_yaw) if movable and name == "corn" else 0.0
        x, y = np.asarray(obj["nominal_xy"], float) + dxy + nxy
        out[name] = Placement(float(x), float(y), float(obj.get("yaw", 0.0) + dyaw + nyaw))
    return out


def _tilt(R: np.ndarray) -> float:
    return float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


def bowl_rests_on(layout: LayoutConfig, bowl_p, bowl_R, bowl_speed, touched: bool,
                  support: str, support_p) -> bool:
    """Bowl resting on the plate or shelf (support_p = top-surface centre of the support)."""
    s = layout.success
    h = layout.objects["bowl"]["height"]
    bottom_z = bowl_p[2] - h / 2
    if abs(bottom_z - support_p[2]) > s["rest_height_tol"]:
        return False
    d = np.asarray(bowl_p[:2]) - np.asarray(support_p[:2])
    if support == "plate":
        if np.linalg.norm(d) > layout.objects["plate"]["radius"] - s["rest_xy_margin"]:
            return False
    elif support == "shelf":
        hx, hy = layout.objects["shelf"]["half_size"]
        if abs(d[0]) > hx - s["rest_xy_margin"] or abs(d[1]) > hy - s["rest_xy_margin"]:
            return False
    else:
        raise ValueError(f"unknown support {support!r}")
    return _tilt(bowl_R) < s["rest_max_tilt"] and bowl_speed < s["rest_max_speed"] and not touched


def corn_in_drawer(layout: LayoutConfig, corn_p, corn_speed, touched: bool, tray_p, tray_R) -> bool:
    """Corn centre inside the drawer tray's interior (tray frame: origin on the floor's top)."""
    s = layout.success
    d = layout.objects["drawer"]
    local = np.asarray(tray_R).T @ (np.asarray(corn_p) - np.asarray(tray_p))
    ix, iy = d["tray_inner_half_size"]
    m = s["drawer_inner_margin"]
    wall_h = d["tray_wall_height"] - d["tray_floor_height"]
    inside = abs(local[0]) < ix - m and abs(local[1]) < iy - m and 0.0 < local[2] < wall_h
    return bool(inside and corn_speed < s["rest_max_speed"] and not touched)
