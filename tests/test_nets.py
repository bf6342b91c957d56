"""The shared network pieces: the head evaluated on its input's parts equals the head on their
concatenation, in value and in every gradient."""

from __future__ import annotations

import torch
from torch.func import functional_call

from slidebench.learners.nets import mlp, mlp_on_parts


def test_mlp_on_parts_equals_the_mlp_on_the_concatenation() -> None:
    torch.manual_seed(0)
    net = mlp(10 + 4 + 3, 16, 5)
    params = {k: v.detach().clone().requires_grad_(True) for k, v in net.named_parameters()}
    features = torch.randn(32, 10, requires_grad=True)
    onehot = torch.nn.functional.one_hot(torch.randint(4, (32,)), 4).float()
    action = torch.randn(32, 3, requires_grad=True)
    target = torch.randn(32, 5)

    def loss(out: torch.Tensor) -> torch.Tensor:
        return (out - target).square().sum()

    whole = functional_call(net, params, (torch.cat([features, onehot, action], -1),))
    parts = mlp_on_parts(net, params, [features, onehot, action])
    torch.testing.assert_close(parts, whole, rtol=1e-6, atol=1e-6)
    inputs = [*params.values(), features, action]
    for g_parts, g_whole in zip(torch.autograd.grad(loss(parts), inputs),
                                torch.autograd.grad(loss(whole), inputs), strict=True):
        torch.testing.assert_close(g_parts, g_whole, rtol=1e-5, atol=1e-5)
