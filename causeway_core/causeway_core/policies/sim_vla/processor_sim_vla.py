"""LeRobot pre/post processors of the sim VLA policies (normalisation through LeRobot's own steps).

Same pattern as ACT in lerobot 0.6.1 (``make_default_pre_post_processors``):
  pre:  rename → add batch dim → device → NormalizerProcessorStep (state, action: MEAN_STD with the
        dataset's stats; images IDENTITY, already float [0, 1])
  post: UnnormalizerProcessorStep (action: back to DESIGN.md §6 units, m / rad per step and gripper
        closure) → cpu
The instruction string travels as ``task`` (LeRobot complementary data) untouched.
"""

from __future__ import annotations

from typing import Any

import torch

from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from causeway_core.policies.sim_vla.configuration_sim_vla import SimVLAConfig


def make_sim_vla_pre_post_processors(
    config: SimVLAConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """(preprocessor, postprocessor) for ``config`` with the dataset's normalisation stats."""
    if not isinstance(config, SimVLAConfig):
        raise TypeError(f"expected a SimVLAConfig, got {type(config).__name__}")
    return make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
