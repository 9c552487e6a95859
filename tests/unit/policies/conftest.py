"""Tiny real LeRobot policies (π0.5, ACT) built offline with random weights, shared per module."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("lerobot")

from causeway_core.policies.tiny import TinyPI05Spec, build_tiny_act, build_tiny_pi05  # noqa: E402

SPEC = TinyPI05Spec()


def pi05_obs(seed: int = 0, n_tokens: int = 12, batch: int = 1) -> dict:
    g = torch.Generator().manual_seed(seed)
    obs = {k: torch.rand(batch, 3, SPEC.image_size, SPEC.image_size, generator=g) for k in SPEC.cameras}
    obs["observation.language.tokens"] = torch.randint(0, 1000, (batch, n_tokens), generator=g)
    obs["observation.language.attention_mask"] = torch.ones(batch, n_tokens, dtype=torch.bool)
    return obs


def act_obs(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {
        "observation.images.front": torch.rand(1, 3, 32, 32, generator=g),
        "observation.state": torch.randn(1, 8, generator=g),
    }


def quantile_unnormalizer(action_dim: int = 7):
    """LeRobot's own UnnormalizerProcessorStep with QUANTILES stats (translation ±2 cm, rotation
    ±0.1 rad, gripper [0, 1])."""
    from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature
    from lerobot.processor import UnnormalizerProcessorStep

    from causeway_core.policies.base import LeRobotUnnormalizer

    q01 = np.array([-0.02] * 3 + [-0.1] * 3 + [0.0], dtype=np.float32)[:action_dim]
    q99 = np.array([0.02] * 3 + [0.1] * 3 + [1.0], dtype=np.float32)[:action_dim]
    step = UnnormalizerProcessorStep(
        features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))},
        norm_map={FeatureType.ACTION: NormalizationMode.QUANTILES},
        stats={"action": {"q01": q01, "q99": q99}},
    )
    return LeRobotUnnormalizer(step)


@pytest.fixture(scope="module")
def tiny_pi05():
    return build_tiny_pi05(SPEC, seed=0)


@pytest.fixture(scope="module")
def tiny_act():
    return build_tiny_act(seed=0)


@pytest.fixture
def make_pi05_obs():
    return pi05_obs


@pytest.fixture
def make_act_obs():
    return act_obs


@pytest.fixture
def make_unnormalizer():
    return quantile_unnormalizer
