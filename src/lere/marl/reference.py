"""The plain per-agent MADDPG update: M separate ``nn.Sequential`` actors/critics, one loop over agents.

This is the readable form of Section VI-B (Eqs. (criticloss), (ym), (actorloss), soft updates) and
the reference the stacked :class:`lere.marl.MADDPG` must equal: tests compare parameters after
several updates, and ``benchmarks/bench_marl.py`` times both. Built from a stacked learner so both
start from the same weights and optimizer settings.
"""

from __future__ import annotations

import torch
from torch import nn

from lere.marl.maddpg import MADDPG
from lere.marl.networks import StackedMLP

__all__ = ["LoopMADDPG"]


def _unstack(net: StackedMLP, m: int) -> nn.Sequential:
    """Agent m's network of a stacked MLP as ordinary layers (nn.Linear stores weight as (out, in))."""
    layers: list[nn.Module] = []
    pairs = net.agent_layers(m)
    for i, (w, b) in enumerate(pairs):
        lin = nn.Linear(w.shape[0], w.shape[1]).to(device=w.device, dtype=torch.float32)
        with torch.no_grad():
            lin.weight.copy_(w.t())
            lin.bias.copy_(b)
        layers.append(lin)
        if i < len(pairs) - 1:
            layers.append(nn.ReLU())
    if net.output_tanh:
        layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class LoopMADDPG:
    """Per-agent MADDPG with the same hyper-parameters and initial weights as ``source``."""

    def __init__(self, source: MADDPG) -> None:
        cfg = source.config
        self.config = cfg
        self.n_agents = source.n_agents
        self.device = source.device
        m = self.n_agents
        self.actors = [_unstack(source.actor, i) for i in range(m)]
        self.critics = [_unstack(source.critic, i) for i in range(m)]
        self.actor_targets = [_unstack(source.actor_target, i) for i in range(m)]
        self.critic_targets = [_unstack(source.critic_target, i) for i in range(m)]
        self.actor_opts = [torch.optim.Adam(a.parameters(), lr=cfg.lr_actor) for a in self.actors]
        self.critic_opts = [torch.optim.Adam(c.parameters(), lr=cfg.lr_critic) for c in self.critics]

    def update(self, batch: dict[str, torch.Tensor]) -> None:
        """One update of every agent, in turn: critic m, then actor m; then all soft updates."""
        obs, actions, rewards, next_obs = batch["obs"], batch["actions"], batch["rewards"], batch["next_obs"]
        b, m = obs.shape[0], self.n_agents
        cfg = self.config
        state, next_state = obs.reshape(b, -1), next_obs.reshape(b, -1)
        with torch.no_grad():
            next_joint = torch.cat([self.actor_targets[j](next_obs[:, j]) for j in range(m)], dim=1)
        for i in range(m):
            with torch.no_grad():
                y = cfg.reward_scale * rewards[:, i:i + 1] + cfg.gamma * self.critic_targets[i](torch.cat([next_state, next_joint], 1))
            q = self.critics[i](torch.cat([state, actions.reshape(b, -1)], dim=1))
            loss = (q - y).pow(2).mean()
            self.critic_opts[i].zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.critics[i].parameters(), cfg.grad_clip)
            self.critic_opts[i].step()

            pre = self.actors[i][:-1](obs[:, i])          # everything but the final Tanh
            joint = [actions[:, j] if j != i else torch.tanh(pre) for j in range(m)]
            actor_loss = -self.critics[i](torch.cat([state, *joint], dim=1)).mean() \
                + cfg.paper.actor_preact_reg * pre.pow(2).mean()
            self.actor_opts[i].zero_grad()
            self.critics[i].zero_grad()
            actor_loss.backward()
            nn.utils.clip_grad_norm_(self.actors[i].parameters(), cfg.grad_clip)
            self.actor_opts[i].step()
        with torch.no_grad():
            for nets, targets in ((self.actors, self.actor_targets), (self.critics, self.critic_targets)):
                for net, tgt in zip(nets, targets):
                    for pt, ps in zip(tgt.parameters(), net.parameters()):
                        pt.lerp_(ps, cfg.tau)
