"""Where a trial's controller gets the object poses: the sim's ground truth, or the AprilTags.

``ground_truth`` (the protocol's default): ``SimWorld.observe()['objects']`` every step.
``tags`` (``causeway eval run --objects tags``): what the robot's ``tag_localizer`` would publish —
every ``every`` policy steps (5: the sim_node stream's 2 Hz) the front camera's localization view
is rendered at ``size`` px with the tag cards drawn and folded into a
:class:`causeway_core.localizer.TagLocalizer` (the committed tags.yaml and camera_calibration.yaml);
between frames, and for an object whose tag is hidden, the last pose holds. The harness does not
hold on stale poses (the node's ``stale_objects``): a trial steers by the last pose seen.
"""

from __future__ import annotations

import numpy as np

SOURCES = ("ground_truth", "tags")


class TagObjects:
    """The localizer's poses of the objects in one sim world (module docstring)."""

    def __init__(self, world, every: int = 5, size: int | None = None) -> None:
        from causeway_core.camera_calibration import load_camera_calibration
        from causeway_core.localizer import TagLocalizer
        from causeway_core.tags import load_tag_layout

        self.world = world
        self.every = int(every)
        self.calibration = load_camera_calibration()["front"]
        self.size = int(size or self.calibration.width)
        if (self.size, self.size) != (self.calibration.width, self.calibration.height):
            raise ValueError(f"camera_calibration.yaml's intrinsics are for {self.calibration.width} px, not {self.size}")
        self.layout = load_tag_layout()
        self.localizer = TagLocalizer(self.layout)
        self._last_step: int | None = None

    def reset(self) -> None:
        """A new trial: forget every track (the world was just reset)."""
        self.localizer.tracks.clear()
        self._last_step = None

    def positions(self, world_obs: dict) -> dict[str, np.ndarray]:
        from causeway_core.tags import detect_tags

        step = int(world_obs["step"])
        if self._last_step is None or step - self._last_step >= self.every or step < self._last_step:
            img = self.world.render("front", size=(self.size, self.size), tags=True)
            c = self.calibration
            self.localizer.update(detect_tags(img, self.layout.family), c.pose, c.K, c.D, float(world_obs["time"]))
            self._last_step = step
        return {name: t.position.copy() for name, t in self.localizer.tracks.items()}
