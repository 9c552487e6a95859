"""The harness's camera latency (eval.yaml ``render.image_age_steps``, rollout.CameraLag): the
images a plan step gets are those rendered ``age`` steps before, never older, on a stand-in world
whose every render is stamped with the step it was made at."""

from __future__ import annotations

import pytest

from causeway_core.eval.config import ConfigError, RenderConfig, load_eval_config
from causeway_core.eval.rollout import CameraLag


class StampWorld:
    """observe() like SimWorld's: ``step`` = steps taken; images stamped with that step."""

    def __init__(self):
        self.step_count = 0
        self.renders = 0

    def observe(self, render: bool) -> dict:
        obs = {"step": self.step_count, "joint_positions": [0.0] * 7}
        if render:
            self.renders += 1
            obs["images"] = {"front": ("front", self.step_count), "wrist": ("wrist", self.step_count)}
        return obs


def _walk(cam, world, steps, ask_every=1):
    seen = {}
    for t in range(steps):
        wobs = cam.observe(images=t % ask_every == 0)
        if "images" in wobs:
            seen[world.step_count] = wobs["images"]["front"][1]
        world.step_count += 1
    return seen


def test_age_zero_renders_only_when_asked_and_returns_the_current_images():
    world = StampWorld()
    seen = _walk(CameraLag(world, 0), world, 16, ask_every=8)
    assert seen == {0: 0, 8: 8}
    assert world.renders == 2


@pytest.mark.parametrize("age", [1, 3])
def test_images_are_age_steps_old_and_the_oldest_kept_at_the_start(age):
    world = StampWorld()
    seen = _walk(CameraLag(world, age), world, 20, ask_every=4)
    assert seen == {t: max(0, t - age) for t in range(0, 20, 4)}
    assert world.renders == 20  # every step is rendered, to have the image of n steps before


def test_history_restarts_when_the_world_moved_unseen():
    world = StampWorld()
    cam = CameraLag(world, 2)
    _walk(cam, world, 6)                # steps 0..5 seen
    world.step_count += 3              # three steps the camera did not see (a servo reference, say)
    wobs = cam.observe(images=True)    # step 9: nothing from before the gap
    assert wobs["images"]["front"] == ("front", 9)
    world.step_count = 0               # a reset
    assert cam.observe(images=True)["images"]["front"] == ("front", 0)


def test_config_default_and_bad_values():
    assert load_eval_config().render.image_age_steps == 0
    assert RenderConfig(image_age_steps=2).image_age_steps == 2
    for bad in (-1, 1.5, True, "1"):
        with pytest.raises(ConfigError, match="image_age_steps"):
            RenderConfig(image_age_steps=bad)


def test_cli_option_accepts_an_age_and_refuses_bad_values(tmp_path):
    from causeway_core.eval.cli import main

    args = ["run", "--bundle", str(tmp_path), "--label", "x", "--results", str(tmp_path / "r.jsonl"), "--dry-run"]
    assert main(args + ["--image-age-steps", "1"]) == 0
    with pytest.raises(SystemExit, match="render.image_age_steps must be an int >= 0, got -1"):
        main(args + ["--image-age-steps", "-1"])
