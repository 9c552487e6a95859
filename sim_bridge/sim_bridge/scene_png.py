"""Save each task's initial scene from the front camera: ``python -m sim_bridge.scene_png [--out docs]``.

Writes ``<out>/scene_<task>.png`` (224x224, the policy's view) for the four tasks at initial
state 0, seed 0. All objects are present in every task's scene (one layout for all tasks).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="docs")
    p.add_argument("--init-index", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    from PIL import Image

    from sim_bridge.tasks import SIM_TASKS
    from sim_bridge.world import SimWorld

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    world = SimWorld(render=True)
    for task in SIM_TASKS:
        obs = world.reset(task, a.init_index, a.seed)
        path = out / f"scene_{task}.png"
        Image.fromarray(obs["images"]["front"]).save(path)
        print(path)
    world.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
