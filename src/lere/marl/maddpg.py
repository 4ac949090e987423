"""MADDPG (Lowe et al. 2017) as in Section VI-B: per-UAV actors, per-UAV centralized critics.

Agent m has an actor mu_m(o_m; theta_m) on its local observation and a critic
Q_m(xi, a_1..a_M; phi_m) on the global observation xi (the concatenated local observations) and the
joint action, each with a target copy. Nothing is shared between agents: the rewards are per agent,
so critic m regresses on r_m only. The M actors (and the M critics) are stored stacked,
``StackedMLP`` with weights (M, in, out), so one update is a handful of batched matrix products;
:mod:`lere.marl.reference` keeps the plain per-agent loop it must equal.

Heads: the actor ends in tanh on all 3 + K outputs. The position command a_q in [-1, 1]^3 is what the
environment scales by dq_max, and the power command a_rho in [-1, 1]^K is mapped by the environment
to rho_mk = sigmoid(c a_k) / max(1, sum_k sigmoid(c a_k)), which satisfies sum_k rho_mk <= 1 for any
such a, so the tanh head respects the power constraint exactly.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from lere.config import MaddpgConfig, ScenarioConfig, is_integer
from lere.env.observation import observation_dim
from lere.marl.networks import StackedMLP, clip_grad_norm_per_agent, frozen_copy, soft_update_
from lere.marl.noise import make_noise
from lere.marl.replay import Batch

__all__ = ["MADDPG", "MaddpgPolicy", "batch_to_tensors", "learner_state", "restore_learner_state",
           "attach_training_state", "actor_step_and_soft_updates", "policy_actions"]


def policy_actions(agent: Any, obs: np.ndarray, explore: bool,
                   forward: Callable[[torch.Tensor], torch.Tensor]) -> np.ndarray:
    """A learner's ``act``: ``forward`` (M, O) -> (M, A) on each episode of ``obs`` (M, O) or (E, M, O),
    then ``agent.noise`` on the whole when ``explore``.

    One forward per episode, not one over the batch: torch's batched product rounds differently
    (~1e-8) from the one-episode products, and an episode's actions must not depend on which episodes
    share its batch; the forwards cost ~0.1 ms against the env step's milliseconds."""
    obs = np.asarray(obs, dtype=np.float32)
    m, o = agent.n_agents, agent.obs_dim
    if obs.shape[-2:] != (m, o) or obs.ndim not in (2, 3):
        raise ValueError(f"obs must have shape ({m}, {o}) or (E, {m}, {o}), got {obs.shape}")
    with torch.no_grad():
        actions = np.stack([forward(torch.as_tensor(one, device=agent.device)).cpu().numpy()
                            for one in obs.reshape(-1, m, o)])
    actions = actions.reshape(*obs.shape[:-1], agent.action_dim)
    return agent.noise.perturb(actions, agent.episode) if explore else actions


def batch_to_tensors(batch: Batch, device: torch.device) -> dict[str, torch.Tensor]:
    """float32 tensors of a minibatch on ``device`` (shapes as in :class:`Batch`)."""
    return {k: torch.as_tensor(getattr(batch, k), dtype=torch.float32, device=device)
            for k in ("obs", "actions", "rewards", "next_obs")}


class MADDPG:
    """The learner: M actors, M critics, their targets, two Adam optimizers and the exploration noise.

    ``seed`` fixes the network initialisation (drawn inside a forked torch RNG, so the global torch
    RNG is untouched) and the noise generator.
    """

    def __init__(self, n_agents: int, obs_dim: int, action_dim: int, config: MaddpgConfig | None = None,
                 device: str | torch.device = "cpu", seed: int = 0) -> None:
        config = MaddpgConfig() if config is None else config
        if not isinstance(config, MaddpgConfig):
            raise ValueError(f"config must be a MaddpgConfig, got {type(config).__name__}")
        for name, value in (("n_agents", n_agents), ("obs_dim", obs_dim), ("action_dim", action_dim)):
            if not is_integer(value, 1):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        self.n_agents, self.obs_dim, self.action_dim = int(n_agents), int(obs_dim), int(action_dim)
        self.config = config
        self.device = torch.device(device)
        self.seed = int(seed)
        m, o, a = self.n_agents, self.obs_dim, self.action_dim
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self.actor = StackedMLP(m, o, config.hidden, a, output_tanh=True)
            # Q_m(xi, a): two input blocks, the global observation (shared) and the joint action.
            self.critic = StackedMLP(m, (m * o, m * a), config.hidden, 1, output_tanh=False)
        attach_training_state(self)
        self.episode = 0
        """episodes completed so far (sets the noise std; advanced by the trainer)"""
        self.updates = 0
        """gradient updates done so far"""
        # Agent m's critic sees its own fresh action in slot m and the buffer actions elsewhere.
        self._own_slot = torch.eye(m, dtype=torch.float32, device=self.device).view(m, 1, m, 1)

    @classmethod
    def for_scenario(cls, scenario: ScenarioConfig, config: MaddpgConfig, device: str | torch.device = "cpu",
                     seed: int = 0) -> MADDPG:
        """The learner for ``scenario``'s dimensions (the registry's constructor, ``lere.marl.LEARNERS``)."""
        return cls(scenario.n_uavs, observation_dim(scenario), 3 + scenario.n_ues, config, device=device, seed=seed)

    # ------------------------------------------------------------------------------------------
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """Actions (M, A) in [-1, 1] for local observations (M, O), or (E, M, A) for E episodes' (E, M, O);
        ``explore`` adds the noise."""
        return policy_actions(self, obs, explore, self._forward)

    def _forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor(obs.unsqueeze(1))[:, 0, :]

    def behaviour_action(self, obs: np.ndarray, step: int) -> np.ndarray:
        """The exploration action at env step ``step`` (counted over the run) for observations (M, O) or
        (E, M, O): uniform in the box during the first ``warmup_steps`` steps, then the actor's action
        plus the noise."""
        if step < self.config.warmup_steps:
            return self.noise.uniform((*np.shape(obs)[:-1], self.action_dim))
        return self.act(obs, explore=True)

    def update_due(self, steps_done: int, buffer_size: int) -> bool:
        """Whether an update round follows env step number ``steps_done`` (1-based) with ``buffer_size``
        transitions stored: past the warm-up, a full batch available, every ``update_every`` steps."""
        cfg = self.config
        return steps_done >= cfg.warmup_steps and buffer_size >= cfg.batch_size and steps_done % cfg.update_every == 0

    def update(self, batch: Batch | dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step of every critic, then every actor, then the soft target updates."""
        t = batch_to_tensors(batch, self.device) if isinstance(batch, Batch) else batch
        obs, actions, rewards, next_obs = t["obs"], t["actions"], t["rewards"], t["next_obs"]
        b, m = obs.shape[0], self.n_agents
        cfg = self.config
        state = obs.reshape(b, -1)                      # xi
        next_state = next_obs.reshape(b, -1)            # xi'
        obs_m = obs.transpose(0, 1)                     # (M, B, O): agent m's own observations
        # Eq. (ym): y_m = r_m + gamma Q'_m(xi', mu'_1(o'_1), ..., mu'_M(o'_M)); time-limit ends bootstrap.
        with torch.no_grad():
            next_act = self.actor_target(next_obs.transpose(0, 1))            # (M, B, A)
            next_joint = next_act.transpose(0, 1).reshape(b, -1)
            q_next = self.critic_target(next_state, next_joint)
            y = cfg.reward_scale * rewards.transpose(0, 1).unsqueeze(2) + cfg.gamma * q_next    # (M, B, 1)
        # Eq. (criticloss): per-agent mean squared TD error; summing over agents keeps the gradients apart.
        q = self.critic(state, actions.reshape(b, -1))
        critic_loss_m = (q - y).pow(2).mean(dim=(1, 2))
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss_m.sum().backward()
        critic_norm = clip_grad_norm_per_agent(list(self.critic.parameters()), cfg.grad_clip)
        self.critic_opt.step()
        # Eq. (actorloss): ascend Q_m with a_m = mu_m(o_m) and the other agents' buffer actions.
        pre = self.actor.preactivation(obs_m)                                 # (M, B, A) before tanh
        new_act = torch.tanh(pre)
        base = actions.unsqueeze(0)                                           # (1, B, M, A)
        joint = base * (1.0 - self._own_slot) + new_act.unsqueeze(2) * self._own_slot
        q_pi = self.critic(state, joint.reshape(m, b, -1))
        # Plus the original MADDPG code's small L2 penalty on the pre-tanh output (Lowe et al. 2017,
        # openai/maddpg): without it the actor runs into tanh saturation, where its gradient vanishes.
        actor_loss_m = -q_pi.mean(dim=(1, 2)) + cfg.paper.actor_preact_reg * pre.pow(2).mean(dim=(1, 2))
        actor_norm = actor_step_and_soft_updates(self, actor_loss_m.sum())
        self.updates += 1
        return {"critic_loss": float(critic_loss_m.detach().mean()), "actor_loss": float(actor_loss_m.detach().mean()),
                "q_mean": float(q.detach().mean()), "critic_grad_norm": float(critic_norm.mean()),
                "actor_grad_norm": float(actor_norm.mean())}

    # ------------------------------------------------------------------------------------------
    def policy(self, name: str = "maddpg") -> MaddpgPolicy:
        """The deterministic decentralized policy a_m = mu_m(o_m), as a ``lere.env.policy.Policy``."""
        return MaddpgPolicy(self, name)

    def dims(self) -> dict[str, int]:
        return {"n_agents": self.n_agents, "obs_dim": self.obs_dim, "action_dim": self.action_dim}

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimizers, noise RNG, episode/update counters and the dimensions."""
        return learner_state(self, "paper")

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; a state of another learner, dimensions or widths is a ValueError."""
        restore_learner_state(self, state, "paper")


_STATE_MODULES = ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt")


def actor_step_and_soft_updates(agent: Any, loss: torch.Tensor) -> torch.Tensor:
    """Descend ``loss`` in the actor's weights only (the critic's get no gradient), with per-agent norm
    clipping, then soft-update both target networks; returns the actor's per-agent gradient norms."""
    actor_params = list(agent.actor.parameters())
    for p, g in zip(actor_params, torch.autograd.grad(loss, actor_params)):
        p.grad = g
    norm = clip_grad_norm_per_agent(actor_params, agent.config.grad_clip)
    agent.actor_opt.step()
    soft_update_(agent.actor_target, agent.actor, agent.config.tau)
    soft_update_(agent.critic_target, agent.critic, agent.config.tau)
    return norm


def attach_training_state(agent: Any) -> None:
    """Give a learner with ``actor`` and ``critic`` its device placement, target copies, Adam optimizers
    (learning rates of ``agent.config``) and exploration noise (seeded from ``agent.seed``)."""
    agent.actor.to(agent.device)
    agent.critic.to(agent.device)
    agent.actor_target, agent.critic_target = frozen_copy(agent.actor), frozen_copy(agent.critic)
    agent.actor_opt = torch.optim.Adam(agent.actor.parameters(), lr=agent.config.lr_actor, fused=True)
    agent.critic_opt = torch.optim.Adam(agent.critic.parameters(), lr=agent.config.lr_critic, fused=True)
    agent.noise = make_noise(agent.config, np.random.default_rng(np.random.SeedSequence([agent.seed, 1])))


def learner_state(agent: Any, learner: str, **extra: Any) -> dict[str, Any]:
    """A learner's full state: its networks, targets, optimizers, noise, counters, dimensions and ``extra``.

    A deep copy: ``Optimizer.load_state_dict`` keeps the given moment tensors by reference, so a
    shallow state handed to another learner would make the two share their Adam moments.
    """
    return copy.deepcopy({"learner": learner, "dims": agent.dims(), "hidden": list(agent.config.hidden),
                          "seed": agent.seed, **{name: getattr(agent, name).state_dict() for name in _STATE_MODULES},
                          "noise": agent.noise.state_dict(), "episode": agent.episode, "updates": agent.updates,
                          **extra})


def restore_learner_state(agent: Any, state: dict[str, Any], learner: str) -> None:
    """Load :func:`learner_state` into ``agent`` after checking it is for the same learner, dimensions and widths."""
    if state.get("learner", "paper") != learner or state.get("dims") != agent.dims() \
            or list(state.get("hidden", [])) != list(agent.config.hidden):
        raise ValueError(f"the learner state was trained for learner {state.get('learner', 'paper')!r}, dims "
                         f"{state.get('dims')} and hidden {state.get('hidden')}; this learner is {learner!r} with dims "
                         f"{agent.dims()} and hidden {list(agent.config.hidden)}")
    for name in _STATE_MODULES:
        getattr(agent, name).load_state_dict(state[name])
    agent.noise.load_state_dict(state["noise"])
    agent.episode, agent.updates = int(state["episode"]), int(state["updates"])


class MaddpgPolicy:
    """Evaluation policy over a trained :class:`MADDPG` (deterministic, no noise)."""

    def __init__(self, agent: MADDPG, name: str = "maddpg") -> None:
        self.agent = agent
        self.name = name

    def reset(self, env: Any) -> None:
        if env.n_agents != self.agent.n_agents or env.obs_dim != self.agent.obs_dim \
                or env.action_dim != self.agent.action_dim:
            raise ValueError(f"policy {self.name!r} was trained for (M, O, A) = ({self.agent.n_agents}, "
                             f"{self.agent.obs_dim}, {self.agent.action_dim}); the environment has "
                             f"({env.n_agents}, {env.obs_dim}, {env.action_dim})")

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        return self.agent.act(obs, explore=False)

    def act_batch(self, obs: np.ndarray, envs: Any) -> np.ndarray:
        """``act`` for E episodes, obs (E, M, O) -> (E, M, A) (see :func:`policy_actions`)."""
        return self.agent.act(obs, explore=False)
