"""Shared collection with relabelling: the candidates of one round train on one stream of transitions.

MADDPG is off-policy and every reward is a pure function of the step record, so one env rollout can
feed the replay buffers of all K candidates, each transition relabelled under each candidate's
reward. Episode e is collected by learner ``e mod K`` (with its exploration noise; uniform actions
during warm-up); every learner then makes the same updates as in independent training on its own
buffer, so the K learners see as many transitions as K independent runs while the environment
(the expensive part under FM execution) is stepped K times less. The price is that each learner's
data is only 1/K on-policy. This is *not* the paper's protocol (independent training per reward,
``EvolutionConfig.relabel = False``, the default); :func:`measure` compares the two.

Seeding is ``lere.marl.train``'s (:mod:`lere.marl.rollout`: learner seed, buffer RNG, episode seeds, test
seeds), so a group of one candidate reproduces independent training exactly (a test checks this).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lere.io import atomic_write
from lere.jobs import TrainJob

__all__ = ["train_group", "measure", "GROUP_TRAINER"]

GROUP_TRAINER = "lere.evolution.relabel:train_group"


def train_group(job: TrainJob) -> dict[str, Any]:
    """Train every member of ``job.members`` on shared, relabelled transitions; outcomes per member."""
    import torch

    from lere.env import UavCellFreeEnv
    from lere.evolution.training import evaluation_entry
    from lere.marl import ReplayBuffer, evaluate, make_learner
    from lere.marl.evaluation import eval_row
    from lere.marl.rollout import (Transition, buffer_rng, episode_seed, periodic_test_seeds, run_episode,
                                   seed_everything)
    from lere.rewards.terms import EpisodeTermStats
    from lere.rewards import load_reward, score_step

    if not job.members:
        raise ValueError("job.members: a group job needs at least one member")
    mc, sc = job.config.maddpg, job.config.scenario
    if mc.num_envs != 1:
        raise ValueError(f"MaddpgConfig.num_envs = {mc.num_envs}: relabelled group training steps one env whose "
                         "episodes rotate over the candidates; set num_envs = 1 or EvolutionConfig.relabel = false")
    rewards = [load_reward(code, name=name) for name, code, _ in job.members]
    k_n = len(rewards)
    # the seeding of lere.marl.train, so that a group of one reproduces independent training
    seed_everything(job.seed, threads=1)
    env = UavCellFreeEnv(sc, motion=job.motion)
    agents = [make_learner(sc, mc, device=job.device, seed=job.seed) for _ in range(k_n)]
    buffers = [ReplayBuffer(mc.buffer_size, env.n_agents, env.obs_dim, env.action_dim, rng=buffer_rng(job.seed))
               for _ in range(k_n)]
    test_seeds = periodic_test_seeds(mc)
    history: list[list[dict[str, Any]]] = [[] for _ in range(k_n)]
    evaluations: list[list[dict[str, Any]]] = [[] for _ in range(k_n)]
    step = 0
    env_time = update_time = 0.0
    for episode in range(job.episodes):
        behaviour = agents[episode % k_n]
        stats = [EpisodeTermStats(env.n_agents) for _ in range(k_n)]

        def on_step(tr: Transition, behaviour: Any = behaviour, stats: list[EpisodeTermStats] = stats) -> None:
            nonlocal update_time
            record = tr.info["record"]
            for k in range(k_n):
                # relabel: the same transition under candidate k's reward (a pure function of the record);
                # the rollout scored it under candidate 0's already
                r, b = (tr.rewards, tr.info["reward_terms"]) if k == 0 else score_step(rewards[k], record)
                buffers[k].add(tr.obs, tr.actions, r, tr.next_obs)
                stats[k].add(r, b, record)
            if behaviour.update_due(step + tr.t + 1, len(buffers[0])):
                t0 = time.perf_counter()
                for agent, buffer in zip(agents, buffers):
                    for _ in range(mc.updates_per_round):
                        agent.update(buffer.sample(mc.batch_size))
                update_time += time.perf_counter() - t0

        rollout = run_episode(env, lambda obs, behaviour=behaviour: behaviour.behaviour_action(obs, step + env.t),
                              episode_seed(job.seed, episode), on_step=on_step, reward=rewards[0])
        step += rollout.slots
        env_time += rollout.env_seconds
        metrics = rollout.metrics
        for k, agent in enumerate(agents):
            agent.episode = episode + 1
            history[k].append({"episode": episode + 1, "S_ep": metrics["S_ep"], "PER_ep": metrics["PER_ep"],
                               "return": stats[k].summary().cooperative_return, "collector": job.members[episode % k_n][0]})
        if (episode + 1) % mc.eval_every == 0 or episode + 1 == job.episodes:
            for k, agent in enumerate(agents):
                ev = evaluate(agent.policy(), sc, motion=job.motion, seeds=test_seeds,
                              realizations=sc.radio.realizations, reward=rewards[k])
                evaluations[k].append(evaluation_entry({"episode": episode + 1, **eval_row(ev)}, rewards[k].weights))
    members = []
    for k, (name, _, out) in enumerate(job.members):
        ev = evaluate(agents[k].policy(), sc, motion=job.motion, episodes=job.eval_episodes, seed=job.eval_seed,
                      keep_records=True, reward=rewards[k])
        out_dir = Path(out)
        paths = []
        for rec, seed in zip(ev.records, ev.seeds):
            paths.append(f"eval/seed_{seed}.npz")
            rec.save(out_dir / paths[-1])
        state = agents[k].state_dict()
        atomic_write(out_dir / "policy.pt", lambda fh, s=state: torch.save(s, fh))
        members.append({"name": name, "status": "ok", "S_ep": ev.S_ep_mean, "PER_ep": ev.PER_ep_mean,
                        "S_ep_all": [float(x) for x in ev.S_ep], "PER_ep_all": [float(x) for x in ev.PER_ep],
                        "eval_records": paths, "evaluations": evaluations[k], "history": history[k],
                        "policy_dir": ".", "policy_file": "policy.pt", "shared_with": [m[0] for m in job.members]})
    return {"status": "ok", "members": members, "env_steps": step, "env_seconds": env_time,
            "update_seconds": update_time}


def measure(config: Any, codes: Sequence[str], out: str | Path, seed: int = 0) -> dict[str, Any]:
    """Wall time and results of K independent trainings against one shared, relabelled group (in-process).

    Both sides use the same trainer code path (:func:`train_group`), independently one candidate per
    group and jointly all K in one group, so the ratio isolates what sharing the rollouts saves.
    """
    from lere.jobs import run_job

    out = Path(out)
    evo = config.evolution
    names = [f"c{k}" for k in range(len(codes))]

    def group(tag: str, idx: Sequence[int]) -> TrainJob:
        return TrainJob(name=f"{tag}-group", reward_code="", config=config, seed=seed, out=str(out / tag),
                        episodes=evo.train_episodes, eval_episodes=evo.eval_episodes,
                        eval_seed=config.maddpg.eval_seed, motion=evo.motion, trainer=GROUP_TRAINER,
                        members=tuple((names[k], codes[k], str(out / tag / names[k])) for k in idx))

    t0 = time.perf_counter()
    independent = [run_job(group(f"independent-{k}", [k])) for k in range(len(codes))]
    t_ind = time.perf_counter() - t0
    t0 = time.perf_counter()
    shared = run_job(group("shared", range(len(codes))))
    t_sh = time.perf_counter() - t0
    return {"candidates": len(codes), "independent_s": t_ind, "shared_s": t_sh, "speedup": t_ind / t_sh,
            "independent_env_steps": sum(r["env_steps"] for r in independent), "shared_env_steps": shared["env_steps"],
            "independent_env_s": sum(r["env_seconds"] for r in independent), "shared_env_s": shared["env_seconds"],
            "independent": [{"S_ep": r["members"][0]["S_ep"], "PER_ep": r["members"][0]["PER_ep"]} for r in independent],
            "shared": [{"S_ep": m["S_ep"], "PER_ep": m["PER_ep"]} for m in shared["members"]]}
