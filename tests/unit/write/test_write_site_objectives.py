"""Write-site injection (Eq. 6) and channel objectives (Eq. 8-14) on plain tensors."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from causeway_core.write.objectives import channel_objectives, chunk_sums  # noqa: E402
from causeway_core.write.site import DeltaInjection, WriteSite, frozen_parameters  # noqa: E402


class Stack(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.layers = torch.nn.ModuleList([torch.nn.Linear(4, 4) for _ in range(2)])

    def forward(self, x):
        for layer in self.layers:
            x = layer(x)
        return x


def test_delta_broadcast_to_last_n_tokens_only_on_each_call():
    net = Stack()
    site = WriteSite(layer_paths=("layers.1",), token_axis=1, num_action_tokens=2)
    x = torch.randn(1, 5, 4)
    delta = torch.tensor([1.0, -2.0, 0.5, 3.0])
    base = net(x)
    with DeltaInjection(site.resolve(net), site, delta) as inj:
        out = net(x)
        net(x)
    assert inj.calls == [2]
    torch.testing.assert_close(out[:, :3], base[:, :3])
    torch.testing.assert_close(out[:, 3:], base[:, 3:] + delta)
    torch.testing.assert_close(net(x), base)  # hooks gone


def test_sequence_first_site_and_errors():
    net = Stack()
    site = WriteSite(layer_paths=("layers.0",), token_axis=0)
    x = torch.randn(3, 1, 4)
    with DeltaInjection(site.resolve(net), site, torch.ones(4)):
        shifted = net.layers[0](x)
    torch.testing.assert_close(shifted, net.layers[0](x) + 1.0)
    with pytest.raises(ValueError, match="layers.7"):
        WriteSite(layer_paths=("layers.7",)).resolve(net)
    with pytest.raises(ValueError, match="hidden dimension"):
        with DeltaInjection(site.resolve(net), site, torch.ones(3)):
            net(x)
    assert len(net.layers[0]._forward_hooks) == 0
    with pytest.raises(ValueError, match="non-empty"):
        WriteSite(layer_paths=())


def test_frozen_parameters_restores_flags_even_on_error():
    net = Stack()
    net.layers[0].weight.requires_grad_(False)
    with pytest.raises(RuntimeError):
        with frozen_parameters(net):
            assert not any(p.requires_grad for p in net.parameters())
            raise RuntimeError("x")
    assert [p.requires_grad for p in net.parameters()] == [False, True, True, True]


def test_objectives_on_chunk_sums():
    a = torch.zeros(1, 3, 7)
    a[0, :, 0:3] = torch.tensor([0.01, 0.02, 0.0])
    a[0, :, 3:6] = torch.tensor([0.0, 0.1, -0.1])
    a[0, :, 6] = torch.tensor([0.2, 0.4, 0.6])
    xyz, rot, g = chunk_sums(a)
    torch.testing.assert_close(xyz[0], torch.tensor([0.03, 0.06, 0.0]))
    dirs = {"position": np.array([0.0, 1.0, 0.0]), "approach": np.array([0.0, 1.0, 0.0]),
            "roll": np.array([0.0, 0.0, -1.0])}
    j = channel_objectives(a, ("position", "approach", "roll", "gripper"), dirs)
    torch.testing.assert_close(j, torch.tensor([0.06, 0.3, 0.3, -1.2]))
    with pytest.raises(ValueError, match="approach"):
        channel_objectives(a, ("approach",), {"approach": np.zeros(3)})
    with pytest.raises(ValueError, match="unknown write channel"):
        channel_objectives(a, ("elbow",), dirs)
    with pytest.raises(ValueError, match="shape"):
        channel_objectives(torch.zeros(3, 7), ("gripper",), dirs)
