"""Per-agent MLPs stacked over the agent axis: one batched matrix product per layer for all M agents.

Agent m's layer l has its own weight ``W[l][m] (in, out)`` and bias ``b[l][m] (1, out)``; a forward
pass on ``x (M, B, in)`` is ``torch.baddbmm(b, x, W)`` per layer, which is exactly M independent
``nn.Linear`` layers evaluated in one call. Nothing is shared between agents: gradients, Adam moments
and (per-agent) gradient-norm clipping stay separate, so the stacked update equals a per-agent loop
(``lere.marl.reference`` keeps that loop; the tests compare the two).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["StackedMLP", "clip_grad_norm_per_agent", "soft_update_", "frozen_copy"]

# DDPG (Lillicrap et al. 2016) starts the output layer near zero so the first actions are close to
# the centre of the action box and the first Q estimates close to 0.
_OUTPUT_INIT = 3e-3


class StackedMLP(nn.Module):
    """M independent fully connected networks ``in -> hidden... -> out`` (ReLU), float32.

    The input may come in blocks, ``in_dims = (d_1, d_2, ...)``: the first layer then keeps one
    weight per block and sums the products, which is the same layer as on the concatenated input
    but lets a block shared by all agents (the critic's global state) skip the copy per agent, and
    lets autograd skip the gradient of a block nobody differentiates (the state, in the actor step).
    ``output_tanh=True`` ends with tanh (actor heads in [-1, 1]); otherwise the output is linear.
    Hidden layers use ``nn.Linear``'s default initialisation, U(-1/sqrt(in), 1/sqrt(in)), drawn per
    agent from the torch generator; the last layer U(-3e-3, 3e-3).
    """

    def __init__(self, n_agents: int, in_dims: int | Sequence[int], hidden: Sequence[int], out_dim: int,
                 output_tanh: bool) -> None:
        super().__init__()
        in_dims = (in_dims,) if isinstance(in_dims, int) else tuple(in_dims)
        for name, value in (("n_agents", n_agents), ("out_dim", out_dim), *(("in_dims", d) for d in in_dims)):
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be positive integers, got {value!r}")
        if len(in_dims) == 0:
            raise ValueError("in_dims must name at least one input block")
        if len(hidden) == 0 or any((not isinstance(h, int)) or h < 1 for h in hidden):
            raise ValueError(f"hidden must be a non-empty sequence of positive integers, got {hidden!r}")
        self.n_agents, self.in_dims, self.out_dim = n_agents, in_dims, out_dim
        self.in_dim = sum(in_dims)
        self.hidden = tuple(hidden)
        self.output_tanh = output_tanh
        sizes = (self.in_dim, *hidden, out_dim)
        weights, biases = [], []
        for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            bound = _OUTPUT_INIT if i == len(sizes) - 2 else 1.0 / math.sqrt(fan_in)
            weights.append(torch.empty(n_agents, fan_in, fan_out, dtype=torch.float32).uniform_(-bound, bound))
            biases.append(torch.empty(n_agents, 1, fan_out, dtype=torch.float32).uniform_(-bound, bound))
        self.input_weights = nn.ParameterList(
            [nn.Parameter(w.contiguous()) for w in torch.split(weights[0], list(in_dims), dim=1)])
        self.weights = nn.ParameterList([nn.Parameter(w) for w in weights[1:]])
        self.biases = nn.ParameterList([nn.Parameter(b) for b in biases])

    def forward(self, *xs: torch.Tensor) -> torch.Tensor:
        """Input blocks ``(M, B, d_i)`` (or ``(B, d_i)``, the same for every agent) -> ``(M, B, out)``.

        Agent m's rows go through agent m's network only.
        """
        h = self.preactivation(*xs)
        return torch.tanh(h) if self.output_tanh else h

    def preactivation(self, *xs: torch.Tensor) -> torch.Tensor:
        """The last layer's linear output (before tanh), ``(M, B, out)``."""
        if len(xs) != len(self.in_dims):
            raise ValueError(f"expected {len(self.in_dims)} input block(s) of widths {self.in_dims}, got {len(xs)}")
        h = self.biases[0]
        for x, w, d in zip(xs, self.input_weights, self.in_dims):
            if x.dim() == 2 and x.shape[1] == d:
                h = h + torch.matmul(x, w)          # shared block: (B, d) @ (M, d, H) broadcasts
            elif x.dim() == 3 and x.shape[0] == self.n_agents and x.shape[2] == d:
                h = torch.baddbmm(h, x, w)
            else:
                raise ValueError(f"input block must have shape ({self.n_agents}, B, {d}) or (B, {d}), "
                                 f"got {tuple(x.shape)}")
        for w, b in zip(self.weights, self.biases[1:]):
            h = torch.baddbmm(b, torch.relu(h), w)
        return h

    def agent_layers(self, m: int) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Agent m's (weight (in, out), bias (out,)) pairs, input blocks joined (for the per-agent reference)."""
        first = torch.cat([w[m] for w in self.input_weights], dim=0)
        return [(first, self.biases[0][m, 0]), *((w[m], b[m, 0]) for w, b in zip(self.weights, self.biases[1:]))]


def clip_grad_norm_per_agent(params: Sequence[torch.Tensor], max_norm: float) -> torch.Tensor:
    """Scale each agent's gradient so its global 2-norm (over all its layers) is at most ``max_norm``.

    ``torch.nn.utils.clip_grad_norm_`` on the stacked tensors would couple the agents (one norm for
    all of them); this computes one norm per leading index, as M separate ``clip_grad_norm_`` calls
    would. Returns the per-agent norms before clipping, shape (M,).
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        raise ValueError("params: no parameter has a gradient to clip")
    m = grads[0].shape[0]
    per_param = torch.stack([torch.linalg.vector_norm(g.reshape(m, -1), dim=1) for g in grads])  # (P, M)
    norms = torch.linalg.vector_norm(per_param, dim=0)
    # Same formula as clip_grad_norm_: coef = max_norm / (norm + 1e-6), applied only when < 1.
    coef = torch.clamp(max_norm / (norms + 1e-6), max=1.0)
    for g in grads:
        g.mul_(coef.view(-1, *([1] * (g.dim() - 1))))
    return norms


def frozen_copy(module: nn.Module) -> nn.Module:
    """A target network: a deep copy of ``module`` that autograd never updates (only :func:`soft_update_` does)."""
    target = copy.deepcopy(module)
    for p in target.parameters():
        p.requires_grad_(False)
    return target


@torch.no_grad()
def soft_update_(target: nn.Module, source: nn.Module, tau: float) -> None:
    """theta' <- tau theta + (1 - tau) theta' (Section VI-B, soft target update)."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
