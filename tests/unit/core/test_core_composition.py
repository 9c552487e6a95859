"""Eq. 16 composition of the write vector."""

from __future__ import annotations

import numpy as np
import pytest

from causeway_core.write.composition import compose_delta

D = 16


def dirs(seed=0):
    rng = np.random.default_rng(seed)
    out = {}
    for c in ("position", "approach", "roll", "gripper"):
        v = rng.normal(size=D)
        out[c] = v / np.linalg.norm(v)
    return out


def test_return_case_is_the_gain_weighted_sum():
    d = dirs()
    delta = compose_delta(d, {"position": 2.0, "approach": 0.5, "roll": 0.25})
    np.testing.assert_allclose(delta, 2.0 * d["position"] + 0.5 * d["approach"] + 0.25 * d["roll"])


def test_release_case_is_the_gripper_direction_only():
    d = dirs(1)
    np.testing.assert_allclose(compose_delta(d, {"gripper": 3.0}), 3.0 * d["gripper"])


def test_only_channels_in_gains_contribute():
    d = dirs(2)
    np.testing.assert_allclose(compose_delta(d, {"position": 1.0}), d["position"])


def test_gripper_with_the_return_channels_is_their_sum():
    """The hold_open option's case (the schedule decides when; composition only sums)."""
    d = dirs()
    np.testing.assert_allclose(compose_delta(d, {"position": 2.0, "gripper": 0.5}),
                               2.0 * d["position"] + 0.5 * d["gripper"])


def test_works_on_torch_tensors_too():
    torch = pytest.importorskip("torch")
    d = {k: torch.tensor(v) for k, v in dirs(3).items()}
    delta = compose_delta(d, {"position": 1.5, "approach": 0.5})
    assert isinstance(delta, torch.Tensor)
    np.testing.assert_allclose(delta.numpy(), 1.5 * d["position"].numpy() + 0.5 * d["approach"].numpy())


@pytest.mark.parametrize(
    "gains, msg",
    [
        ({}, "no active channel"),
        ({"wrist": 1.0}, "unknown channel"),
        ({"position": -1.0}, "position"),
        ({"position": float("nan")}, "position"),
        ({"position": True}, "position"),
    ],
)
def test_bad_gains_rejected(gains, msg):
    with pytest.raises(ValueError, match=msg):
        compose_delta(dirs(), gains)


def test_missing_direction_and_shape_mismatch_rejected():
    d = dirs()
    del d["roll"]
    with pytest.raises(ValueError, match="roll"):
        compose_delta(d, {"position": 1.0, "roll": 1.0})
    d = dirs()
    d["approach"] = np.ones(D + 1)
    with pytest.raises(ValueError, match="shape"):
        compose_delta(d, {"position": 1.0, "approach": 1.0})
