"""The shared learner: one actor and one agent-centred twin critic for all UAVs, residual on a prior.

Why each piece (docs/design.md "Learner"; the measurements are in the README):

- **Parameter sharing.** The UAVs are interchangeable, so one actor mu(o_m) serves all of them and
  one critic Q(c_m, a_m) is trained on every agent's own transitions with its own reward r_m (the
  hybrid reward's local terms keep per-agent credit). M times the data per network, 1/M the weights.
- **Agent-centred critic.** c_m = [o_m, f_m, and for every other UAV i (ascending index) its position
  and velocity blocks and position action]: what agent m's value depends on, in m's frame, so one
  network fits all agents. (Section VI-B's critic sees the concatenated observations instead.)
- **Assignment features** f_m (:class:`lere.marl.prior.ObservationPrior`): which UEs are mine (in my
  K-means cluster; for the Lloyd prior, no other UAV nearer) and my cell share, computed from o_m. Without them a shared actor cannot tell
  its users from its neighbours' and the UAVs stack on the strongest cluster.
- **Residual heads on a prior.** a_m = tanh(atanh(clip(p_m, +-prior_clip)) + r(o_m)), p_m the step
  toward my matched K-means centre (or the Lloyd step) and PPA power of o_m. The untrained policy is a
  decentralized K-means-PPA rule instead of noise.
- **Anchor that never decays.** The actor loss is -Q / mean|Q| + anchor_weight * mean(r^2)
  (TD3+BC's normalisation): the critic's action gradient alone walks a good deployment off; the anchor
  bounds how far it can go, whatever the reward's scale.
- **TD3** (Fujimoto et al. 2018): twin critics with the clipped double-Q target, target-policy
  smoothing, actor and target updates every ``policy_delay`` critic updates.

Exploration is the prior-plus-residual policy plus noise (OU by default) from the first step; there
is no uniform warm-up (uniform actions would fill the buffer with UAVs wandering off their cells).
The interface is MADDPG's (act, behaviour_action, update_due, update, policy, state_dict), so the
trainer, evaluation and the evolution engine use either learner unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from lere.config import MaddpgConfig, ScenarioConfig
from lere.env.observation import observation_dim, observation_layout
from lere.marl.maddpg import (MaddpgPolicy, actor_step_and_soft_updates, attach_training_state, batch_to_tensors,
                              learner_state, policy_actions, restore_learner_state)
from lere.marl.networks import StackedMLP, clip_grad_norm_per_agent, soft_update_
from lere.marl.prior import ObservationPrior
from lere.marl.replay import Batch

__all__ = ["SharedMADDPG", "PRIOR_CLIP"]

PRIOR_CLIP = 0.9
"""the prior enters in pre-tanh space through atanh(clip(p, +-PRIOR_CLIP)): tanh' stays >= 0.19, so the
residual can still move a saturated prior (a far step) at the price of 10 % of the step"""

_OTHER_WIDTH = 9  # per other UAV: position block, velocity block, position action


class SharedMADDPG:
    """Shared actor and agent-centred critics (see the module docstring) for ``scenario``."""

    def __init__(self, scenario: ScenarioConfig, config: MaddpgConfig | None = None,
                 device: str | torch.device = "cpu", seed: int = 0) -> None:
        config = MaddpgConfig() if config is None else config
        if not isinstance(config, MaddpgConfig):
            raise ValueError(f"config must be a MaddpgConfig, got {type(config).__name__}")
        if not isinstance(scenario, ScenarioConfig):
            raise ValueError(f"scenario must be a ScenarioConfig, got {type(scenario).__name__}")
        self.config, self.scenario = config, scenario
        self.n_agents, self.obs_dim, self.action_dim = scenario.n_uavs, observation_dim(scenario), 3 + scenario.n_ues
        self.device = torch.device(device)
        self.seed = int(seed)
        m = self.n_agents
        own = config.shared
        self.prior = ObservationPrior(scenario, own.prior_altitude, "lloyd-ppa" if own.prior == "none" else own.prior,
                                      own.prior_altitudes)
        blocks = dict(observation_layout(scenario))
        self._own_blocks = torch.cat([torch.arange(blocks[b].start, blocks[b].stop) for b in ("position", "velocity")])
        # others[m] lists the UAVs other than m in ascending index (the order of the nbr_rel block)
        self._others = torch.tensor([[i for i in range(m) if i != j] for j in range(m)], dtype=torch.long)
        self.actor_in = self.obs_dim + self.prior.feature_dim + self.action_dim
        self.critic_in = self.actor_in + self.action_dim + _OTHER_WIDTH * (m - 1)
        n_q = 2 if own.twin_critics else 1
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self.actor = StackedMLP(1, self.actor_in, config.hidden, self.action_dim, output_tanh=False)
            self.critic = StackedMLP(n_q, self.critic_in, config.hidden, 1, output_tanh=False)
        attach_training_state(self)
        # target-policy smoothing draws from its own generator, so a checkpoint restores it exactly
        self.smoothing_rng = torch.Generator(device=self.device)
        self.smoothing_rng.manual_seed(int(np.random.SeedSequence([self.seed, 3]).generate_state(1)[0]))
        self.episode = 0
        """episodes completed so far (sets the noise std; advanced by the trainer)"""
        self.updates = 0
        """critic updates done so far"""

    @classmethod
    def for_scenario(cls, scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device = "cpu",
                     seed: int = 0) -> SharedMADDPG:
        """The registry's constructor (``lere.marl.LEARNERS``): the same as calling the class."""
        return cls(scenario, config, device=device, seed=seed)

    # ------------------------------------------------------------------------------------------
    def _actor_input(self, obs: torch.Tensor, joint: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Actor input [o, f, p] (..., actor_in) and the prior in pre-tanh space (..., A); ``joint`` for
        minibatches (B, M, O) of joint observations (see ``ObservationPrior.features``)."""
        assignment, prior = self.prior.features(obs, joint)
        if self.config.shared.prior == "none":
            prior = torch.zeros_like(prior)
        x = torch.cat([obs, assignment, prior], dim=-1)
        return x, torch.atanh(torch.clamp(prior, -PRIOR_CLIP, PRIOR_CLIP))

    def _policy(self, net: StackedMLP, x: torch.Tensor, prior_z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Actions tanh(prior_z + r) and the residual r, for inputs (..., actor_in)."""
        lead = x.shape[:-1]
        residual = net(x.reshape(1, -1, self.actor_in))[0].reshape(*lead, self.action_dim)
        return torch.tanh(prior_z + residual), residual

    def _critic_input(self, x: torch.Tensor, own_action: torch.Tensor, obs: torch.Tensor,
                      actions: torch.Tensor) -> torch.Tensor:
        """c_m for a batch: x (B,M,actor_in), own_action (B,M,A), obs (B,M,O), actions (B,M,A) -> (B*M, critic_in)."""
        b, m = obs.shape[0], self.n_agents
        parts = [x, own_action]
        if m > 1:
            others_state = obs[:, :, self._own_blocks][:, self._others]                 # (B, M, M-1, 6)
            others_move = actions[:, :, :3][:, self._others]                             # (B, M, M-1, 3)
            parts.append(torch.cat([others_state, others_move], dim=-1).reshape(b, m, -1))
        return torch.cat(parts, dim=-1).reshape(b * m, self.critic_in)

    # ------------------------------------------------------------------------------------------
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """Actions (M, A) in [-1, 1] for local observations (M, O), or (E, M, A) for E episodes' (E, M, O);
        ``explore`` adds the noise."""
        return policy_actions(self, obs, explore, self._forward)

    def _forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self._policy(self.actor, *self._actor_input(obs))[0]

    def behaviour_action(self, obs: np.ndarray, step: int) -> np.ndarray:
        """The exploration action for (M, O) or (E, M, O): the policy plus noise from the first step (no
        uniform warm-up)."""
        return self.act(obs, explore=True)

    def update_due(self, steps_done: int, buffer_size: int) -> bool:
        """Whether an update round follows env step ``steps_done`` (1-based): past the warm-up, a full
        batch stored, every ``update_every`` steps."""
        cfg = self.config
        return steps_done >= cfg.warmup_steps and buffer_size >= cfg.batch_size and steps_done % cfg.update_every == 0

    def update(self, batch: Batch | dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step; every ``policy_delay``-th call also an actor step and the soft target updates."""
        t = batch_to_tensors(batch, self.device) if isinstance(batch, Batch) else batch
        obs, actions, rewards, next_obs = t["obs"], t["actions"], t["rewards"], t["next_obs"]
        cfg, own = self.config, self.config.shared
        x, prior_z = self._actor_input(obs, joint=True)
        with torch.no_grad():
            next_x, next_prior_z = self._actor_input(next_obs, joint=True)
            next_act = self._policy(self.actor_target, next_x, next_prior_z)[0]
            if own.target_noise_std > 0.0:
                eps = torch.randn(next_act.shape, generator=self.smoothing_rng, device=self.device)
                eps = torch.clamp(eps * own.target_noise_std, -own.target_noise_clip, own.target_noise_clip)
                next_act = torch.clamp(next_act + eps, -1.0, 1.0)
            q_next = self.critic_target(self._critic_input(next_x, next_act, next_obs, next_act)).min(dim=0).values
            # Eq. (ym) with the clipped double-Q target; time-limit ends bootstrap.
            y = cfg.reward_scale * rewards.reshape(-1, 1) + cfg.gamma * q_next
        q = self.critic(self._critic_input(x, actions, obs, actions))                    # (n_q, B*M, 1)
        critic_loss = (q - y).pow(2).mean(dim=(1, 2))
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.sum().backward()
        critic_norm = clip_grad_norm_per_agent(list(self.critic.parameters()), cfg.grad_clip)
        self.critic_opt.step()
        self.updates += 1
        out = {"critic_loss": float(critic_loss.detach().mean()), "q_mean": float(q.detach().mean()),
               "critic_grad_norm": float(critic_norm.mean())}
        if self.updates <= own.critic_prefit_updates:  # pre-fitting: no actor step, the critic target follows
            soft_update_(self.critic_target, self.critic, cfg.tau)
            return out
        if self.updates % own.policy_delay:
            return out
        # Eq. (actorloss) on Q_1, own action fresh, the others' from the buffer; plus the anchor.
        new_act, residual = self._policy(self.actor, x, prior_z)
        q_pi = self.critic(self._critic_input(x, new_act, obs, actions))[0]
        scale = q_pi.detach().abs().mean().clamp_min(1e-6)
        actor_loss = -q_pi.mean() / scale + own.anchor_weight * residual.pow(2).mean()
        actor_norm = actor_step_and_soft_updates(self, actor_loss)
        return {**out, "actor_loss": float(actor_loss.detach()), "actor_grad_norm": float(actor_norm.mean()),
                "residual_rms": float(residual.detach().pow(2).mean().sqrt())}

    # ------------------------------------------------------------------------------------------
    def policy(self, name: str = "maddpg") -> MaddpgPolicy:
        """The deterministic decentralized policy a_m = mu(o_m), as a ``lere.env.policy.Policy``."""
        return MaddpgPolicy(self, name)

    def dims(self) -> dict[str, int]:
        return {"n_agents": self.n_agents, "obs_dim": self.obs_dim, "action_dim": self.action_dim}

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimizers, noise and smoothing RNG, counters and dimensions (a deep copy)."""
        return learner_state(self, "shared", smoothing_rng=self.smoothing_rng.get_state())

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; a state of another learner, dimensions or width is a ValueError."""
        restore_learner_state(self, state, "shared")
        self.smoothing_rng.set_state(state["smoothing_rng"])
