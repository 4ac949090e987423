"""MADDPG training runs: the loop over episodes, periodic evaluation, checkpoints and exact resume.

Resolve the inputs, seed everything in one block, set up env / learner / buffer, then loop episodes
(each one :func:`lere.marl.rollout.run_episode`: act, step, store, update). The run directory's files
and the checkpoint format are :mod:`lere.marl.rundir`; the presets :mod:`lere.marl.presets`. Per episode
the history gets S_ep, PER_ep, the cooperative return, steps/s, every reward component's mean and
variance across agents (the evolution engine's macro feedback) and the mean losses.

Run directory (``out``): ``run.json`` (what was run, the env version, status), ``config.toml`` (the resolved
config), ``reward.py`` (the reward code), ``metrics.csv`` / ``metrics.jsonl`` (history),
``evaluations.jsonl`` (periodic evaluations on fixed test seeds), ``checkpoint.pt`` (networks,
optimizers, noise and buffer RNG states, python/torch RNG states, counters, history and, with
``maddpg.save_buffer``, the replay buffer), ``learning_curve.png``, ``final_eval/`` (the last
evaluation's episode records) and ``tb/`` (TensorBoard events, when ``tensorboard`` imports).
Every file is written atomically; metrics files are rewritten together with each checkpoint, so
after a kill at any point the directory describes the last checkpoint, and ``resume=True`` replays
from there to the same result as an uninterrupted run (when the buffer is saved).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lere.config import LereConfig, is_integer, save_config
from lere.env import UavCellFreeEnv, UavCellFreeVecEnv
from lere.env.uav_env import ENV_VERSION, MOTIONS
from lere.interrupts import caused_by_ctrl_c
from lere.io import atomic_write_json, atomic_write_text
from lere.marl.evaluation import EvalResult, eval_row, evaluate
from lere.marl.learner import Learner, check_device, make_learner
from lere.marl.plots import plot_learning_curve
from lere.marl.presets import TRAIN_PRESETS, apply_preset
from lere.marl.replay import ReplayBuffer
from lere.marl.rollout import (Transition, buffer_rng, episode_seed, periodic_test_seeds, run_episode,
                               run_episodes_batched, seed_everything)
from lere.rewards import score_step
from lere.rewards.terms import EpisodeTermStats
from lere.marl.rundir import (CHECKPOINT_FORMAT, RUN_FORMAT, checkpoint_state, config_diff, load_checkpoint,
                              load_run_config, mark_run, prepare_run_dir, read_run_json, restore_checkpoint,
                              save_checkpoint, stored_reward, tensorboard_writer, write_metrics)

__all__ = ["TrainResult", "train", "TRAIN_PRESETS", "apply_preset", "resolve_reward",
           "CHECKPOINT_FORMAT", "RUN_FORMAT"]


def resolve_reward(reward: Any) -> Any:
    """A reward object from a name (``lere.rewards.NAMED_REWARDS``), reward code text, or an object
    with ``evaluate(record)`` (returned as is)."""
    if isinstance(reward, str):
        from lere.rewards import NAMED_REWARDS, get_reward, reward_from_code

        if reward in NAMED_REWARDS:
            return get_reward(reward)
        if "\n" in reward or "def " in reward:
            return reward_from_code(reward)
        raise ValueError(f"unknown reward {reward!r}; valid names: {sorted(NAMED_REWARDS)} (or pass reward code "
                         "text / a reward object)")
    if callable(getattr(reward, "evaluate", None)):
        return reward
    raise ValueError(f"reward must be a reward name, reward code text or an object with evaluate(record); "
                     f"got {type(reward).__name__}")


@dataclass
class TrainResult:
    """What a training run produced."""

    agent: Learner
    history: list[dict[str, Any]]
    """one row per episode: episode, S_ep, PER_ep, return, steps_per_s, component mean/var, losses"""
    evaluations: list[dict[str, Any]]
    """periodic evaluations on the fixed test seeds (summaries)"""
    run_dir: Path | None
    config: LereConfig
    motion: str
    reward_name: str
    seed: int
    env_steps: int
    wall_time: float
    """seconds of training in this call (a resumed run counts only its own part)"""
    final_eval: EvalResult | None = None
    """the last periodic evaluation, with its episode records (micro feedback)"""
    stopped_early: bool = False
    metadata: dict[str, Any] = field(default_factory=dict)
    relabelled: list[TrainResult] = field(default_factory=list)
    """the learners of ``train(relabel=...)``'s rewards, in their order (each its history and evaluations)"""


@dataclass
class _Member:
    """One learner of a run with its reward, buffer and records; relabelled training has several."""

    reward: Any
    name: str
    agent: Learner
    buffer: ReplayBuffer
    history: list[dict[str, Any]] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    final_eval: EvalResult | None = None


# ----------------------------------------------------------------------------------------------
# training
# ----------------------------------------------------------------------------------------------
def train(config: LereConfig | None, reward: Any = None, motion: str = "fm", episodes: int | None = None, seed: int = 0,
          out: str | Path | None = None, resume: bool = False, force: bool = False, progress: bool = True,
          device: str = "cpu", eval_seeds: Sequence[int] | None = None,
          callback: Callable[[dict[str, Any]], Any] | None = None, threads: int | None = 1,
          relabel: Sequence[Any] = ()) -> TrainResult:
    """Train MADDPG on ``UavCellFreeEnv(config.scenario, motion)`` with ``reward`` (applied by the rollout).

    ``reward``: a name, reward code text or a reward object (None on resume: the run's own). ``episodes`` defaults to
    ``config.maddpg.episodes``. ``out=None`` keeps everything in memory. ``resume=True`` continues the
    run in ``out`` from its last checkpoint (``config`` may then be None; a given one must equal the
    stored one, as must ``motion``, ``seed`` and the reward code). ``eval_seeds`` overrides the
    periodic-evaluation test seeds. ``callback(row)`` is called after every episode; a truthy return
    stops training (after a checkpoint). ``threads`` sets ``torch.set_num_threads`` (None: leave it).

    ``relabel``: further rewards, each training a learner of its own on the same transitions relabelled under it
    (MADDPG is off-policy and a reward is a pure function of the step record). Episode e is collected by learner
    e mod K (``reward``'s first) with its exploration; every learner makes the updates independent training would
    on its own buffer, so the K learners see as many transitions as K runs while the env is stepped K times less,
    each learner's data only 1/K on-policy. Their results are ``TrainResult.relabelled``; their history rows name
    the ``collector``. Relabelled runs stay in memory (``out=None``) and step one env (``num_envs = 1``).
    """
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {list(MOTIONS)}, got {motion!r}")
    if not is_integer(seed, 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if episodes is not None and not is_integer(episodes, 1):
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if threads is not None and not is_integer(threads, 1):
        raise ValueError(f"threads must be an integer >= 1 or None, got {threads!r}")
    dev = check_device(device)
    run_dir = None if out is None else Path(out)
    if resume and run_dir is None:
        raise ValueError("resume=True needs out= (the run directory to continue)")

    ckpt: dict[str, Any] | None = None
    if resume:
        assert run_dir is not None
        meta = read_run_json(run_dir)
        stored = load_run_config(run_dir)
        if config is not None and config != stored:
            raise ValueError(f"config differs from the run's stored config: {'; '.join(config_diff(stored, config))}")
        config = stored
        for name, given in (("motion", motion), ("seed", int(seed))):
            if meta[name] != given:
                raise ValueError(f"{name}={given!r} differs from the run's {name}={meta[name]!r}")
        ckpt = load_checkpoint(run_dir / "checkpoint.pt") if (run_dir / "checkpoint.pt").is_file() else None
    if config is None:
        raise ValueError("config must be a LereConfig (None is allowed only with resume=True)")
    if not isinstance(config, LereConfig):
        raise ValueError(f"config must be a LereConfig, got {type(config).__name__}")
    if reward is None:
        if not resume:
            raise ValueError("reward must be a reward name, reward code text or a reward object "
                             "(None is allowed only with resume=True)")
        reward = stored_reward(run_dir, meta)
    reward_obj = resolve_reward(reward)
    reward_name = str(getattr(reward_obj, "name", type(reward_obj).__name__))
    source = getattr(reward_obj, "source", None)
    if resume and run_dir is not None and (run_dir / "reward.py").is_file() and source is not None:
        if (run_dir / "reward.py").read_text(encoding="utf-8") != source:
            raise ValueError(f"the reward code differs from the run's reward.py in {str(run_dir)!r}")
    mc = config.maddpg
    relabel = [resolve_reward(r) for r in relabel]
    if relabel and mc.num_envs != 1:
        raise ValueError(f"MaddpgConfig.num_envs = {mc.num_envs}: relabelled training steps one env whose episodes "
                         "rotate over the learners; set num_envs = 1 or EvolutionConfig.relabel = false")
    if relabel and run_dir is not None:
        raise ValueError("relabel: relabelled training keeps its learners in memory; pass out=None")
    total_episodes = int(episodes if episodes is not None else (meta["episodes"] if resume else mc.episodes))

    # ---- seeding: python, numpy (one Generator per object, from SeedSequence), torch -----------------
    seed_everything(seed, threads)

    env = UavCellFreeEnv(config.scenario, motion=motion)
    rewards = [reward_obj, *relabel]
    agents = [make_learner(config.scenario, mc, device=dev, seed=int(seed)) for _ in rewards]
    buffers = [ReplayBuffer(mc.buffer_size, env.n_agents, env.obs_dim, env.action_dim, rng=buffer_rng(seed))
               for _ in rewards]
    members = [_Member(r, str(getattr(r, "name", type(r).__name__)), a, b) for r, a, b in zip(rewards, agents, buffers)]
    agent, buffer = agents[0], buffers[0]
    test_seeds = periodic_test_seeds(mc, eval_seeds)
    if not test_seeds or any(s < 0 for s in test_seeds):
        raise ValueError(f"eval_seeds must be a non-empty sequence of non-negative integers, got {eval_seeds!r}")

    history, evaluations = members[0].history, members[0].evaluations
    start_episode, env_steps = 0, 0
    if ckpt is not None:
        restore_checkpoint(ckpt, agent, buffer)
        history += ckpt["history"]
        evaluations += ckpt["evaluations"]
        start_episode, env_steps = int(ckpt["episode"]), int(ckpt["env_steps"])

    run_meta = {"format": RUN_FORMAT, "env_version": ENV_VERSION, "motion": motion, "seed": int(seed),
                "episodes": total_episodes, "reward": reward_name, "device": str(dev), "obs_dim": env.obs_dim,
                "action_dim": env.action_dim, "n_agents": env.n_agents, "n_antennas": config.scenario.radio.n_antennas,
                "eval_seeds": list(test_seeds), "status": "running", "episodes_done": start_episode}
    if run_dir is not None:
        if not resume:
            prepare_run_dir(run_dir, force)
            save_config(config, run_dir / "config.toml")
            if source is not None:
                atomic_write_text(run_dir / "reward.py", source)
        atomic_write_json(run_dir / "run.json", run_meta)
    tb = tensorboard_writer(run_dir, announce=progress)

    from lere.progress import TrainingBar

    bar = TrainingBar(total_episodes, start_episode, f"train {reward_name} ({motion})", progress,
                      warm=env_steps >= mc.warmup_steps)
    t_start = time.perf_counter()
    stopped = False
    vecs: dict[int, UavCellFreeVecEnv] = {}
    try:
        episode = start_episode
        while episode < total_episodes:
            # groups of num_envs episodes, aligned to multiples of num_envs so a resumed run regroups alike
            end = min(total_episodes, (episode // mc.num_envs + 1) * mc.num_envs)
            if mc.num_envs == 1:
                per_member = [[row] for row in _run_episode(env, members, episode, seed, env_steps)]
            else:
                if end - episode not in vecs:
                    vecs[end - episode] = UavCellFreeVecEnv(config.scenario, motion=motion, num_envs=end - episode)
                per_member = [_run_group(vecs[end - episode], members[0], episode, seed, env_steps)]
            env_steps += (end - episode) * config.scenario.episode_length
            done_all = end == total_episodes
            for member, member_rows in zip(members, per_member):
                member.agent.episode = end
                member.history += member_rows
                if _crosses(episode, end, mc.eval_every) or done_all:
                    result = evaluate(member.agent.policy(), config.scenario, motion=motion, seeds=test_seeds,
                                      realizations=config.scenario.radio.realizations, reward=member.reward,
                                      keep_records=done_all)
                    member.evaluations.append({"episode": end, **eval_row(result)})
                    if done_all:
                        member.final_eval = result
            rows = per_member[0]
            if tb is not None:
                for row in rows:
                    for key, value in row.items():
                        if key != "episode" and isinstance(value, (int, float)) and math.isfinite(value):
                            tb.add_scalar(f"train/{key}", value, row["episode"])
                if evaluations and evaluations[-1]["episode"] == end:
                    tb.add_scalar("eval/S_ep", evaluations[-1]["S_ep_mean"], end)
                    tb.add_scalar("eval/PER_ep", evaluations[-1]["PER_ep_mean"], end)
            stop = any([bool(callback(row)) for row in rows]) if callback is not None else False
            if run_dir is not None and (_crosses(episode, end, mc.checkpoint_every) or done_all or stop):
                save_checkpoint(run_dir / "checkpoint.pt", checkpoint_state(
                    agent, buffer, mc.save_buffer, end, env_steps, history, evaluations))
                write_metrics(run_dir, history, evaluations)
                plot_learning_curve(history, run_dir / "learning_curve.png", evaluations,
                                    title=f"{reward_name} ({motion.upper()}), seed {seed}")
                atomic_write_json(run_dir / "run.json", {**run_meta, "episodes_done": end})
            bar.update(end - episode, learning=env_steps >= mc.warmup_steps, S_ep=f"{rows[-1]['S_ep']:.2f}",
                       PER_ep=f"{rows[-1]['PER_ep']:.3f}", sps=f"{rows[-1]['steps_per_s']:.0f}")
            episode = end
            if stop:
                stopped = True
                break
    except KeyboardInterrupt:
        if run_dir is not None:
            mark_run(run_dir, "interrupted", interrupted_in=len(history) + 1)
        raise
    except Exception as exc:
        interrupted = caused_by_ctrl_c(exc)   # a Ctrl-C inside a compiled call arrives wrapped
        if run_dir is not None:
            if interrupted:
                mark_run(run_dir, "interrupted", interrupted_in=len(history) + 1)
            else:
                mark_run(run_dir, "failed", error=f"{type(exc).__name__}: {exc}", failed_in=len(history) + 1)
        if interrupted:
            raise KeyboardInterrupt from exc
        raise
    finally:
        bar.close()
        if tb is not None:
            tb.close()
    wall = time.perf_counter() - t_start
    if run_dir is not None:
        status = "stopped" if stopped else "complete"
        atomic_write_json(run_dir / "run.json", {**run_meta, "status": status, "episodes_done": len(history),
                                                 "env_steps": env_steps})
        final_eval = members[0].final_eval
        if final_eval is not None and final_eval.records is not None:
            for rec, s in zip(final_eval.records, final_eval.seeds):
                rec.save(run_dir / "final_eval" / f"seed_{s}.npz")
    results = [TrainResult(agent=m.agent, history=m.history, evaluations=m.evaluations, run_dir=run_dir,
                           config=config, motion=motion, reward_name=m.name, seed=int(seed), env_steps=env_steps,
                           wall_time=wall, final_eval=m.final_eval, stopped_early=stopped, metadata=run_meta)
               for m in members]
    results[0].relabelled = results[1:]
    return results[0]


def _crosses(start: int, end: int, every: int) -> bool:
    """Whether a multiple of ``every`` lies in the episode counts start+1 .. end."""
    return end // every > start // every


def _store_and_update(members: list[_Member], behaviour: Learner, tr: Transition, steps_done: int,
                      accs: list[EpisodeTermStats], losses: list[dict[str, list[float]]]) -> None:
    """Store one transition in every member's buffer under its reward, accumulate its reward terms, and run the
    update round due after the run's ``steps_done``-th transition (``behaviour``, the collecting learner, says
    when; every member updates on its own buffer)."""
    record = tr.info["record"]
    for k, (member, acc) in enumerate(zip(members, accs)):
        # relabelling: member k's reward of the same transition (a pure function of the record); the rollout
        # scored it under the first member's already
        rewards, terms = (tr.rewards, tr.info["reward_terms"]) if k == 0 else score_step(member.reward, record)
        member.buffer.add(tr.obs, tr.actions, rewards, tr.next_obs)
        acc.add(rewards, terms, record)
    if behaviour.update_due(steps_done, len(members[0].buffer)):
        for member, member_losses in zip(members, losses):
            mc = member.agent.config
            for _ in range(mc.updates_per_round):
                for key, value in member.agent.update(member.buffer.sample(mc.batch_size)).items():
                    member_losses.setdefault(key, []).append(value)


def _history_row(episode: int, metrics: dict[str, float], acc: EpisodeTermStats, steps_per_s: float,
                 agent: Learner, noise_episode: int, losses: dict[str, list[float]]) -> dict[str, Any]:
    row: dict[str, Any] = {"episode": episode + 1, "S_ep": metrics["S_ep"], "PER_ep": metrics["PER_ep"],
                           **acc.summary().to_row(), "steps_per_s": steps_per_s,
                           "noise_std": agent.noise.std(noise_episode), "updates": agent.updates}
    for key in ("critic_loss", "actor_loss", "q_mean", "critic_grad_norm", "actor_grad_norm", "residual_rms"):
        row[key] = float(np.mean(losses[key])) if key in losses else None
    return row


def _run_episode(env: UavCellFreeEnv, members: list[_Member], episode: int, seed: int,
                 env_steps: int) -> list[dict[str, Any]]:
    """One exploration episode, collected by member ``episode`` mod K, with the updates due; returns each member's
    history row (its reward's terms and its losses; with several members, the collector's name)."""
    t0 = time.perf_counter()
    collector = members[episode % len(members)]
    behaviour = collector.agent
    accs = [EpisodeTermStats(env.n_agents) for _ in members]
    losses: list[dict[str, list[float]]] = [{} for _ in members]
    # env.t is the slot about to run, so env_steps + env.t counts the run's steps before this one
    rollout = run_episode(env, lambda obs: behaviour.behaviour_action(obs, env_steps + env.t),
                          episode_seed(seed, episode),
                          on_step=lambda tr: _store_and_update(members, behaviour, tr, env_steps + tr.t + 1, accs,
                                                               losses),
                          reward=members[0].reward)
    steps_per_s = rollout.slots / (time.perf_counter() - t0)
    rows = [_history_row(episode, rollout.metrics, acc, steps_per_s, m.agent, episode, member_losses)
            for m, acc, member_losses in zip(members, accs, losses)]
    if len(members) > 1:
        for row in rows:
            row["collector"] = collector.name
    return rows


def _run_group(vec: UavCellFreeVecEnv, member: _Member, first: int, seed: int, env_steps: int) -> list[dict[str, Any]]:
    """Episodes first .. first+E-1 stepped together, each on its own episode seed, with the updates due;
    one history row each (the group's mean losses and throughput). Slot t's transitions are the run's
    steps env_steps + t*E + 1 .. env_steps + (t+1)*E, in sub-environment order."""
    e_count = vec.num_envs
    t0 = time.perf_counter()
    accs = [EpisodeTermStats(vec.n_agents) for _ in range(e_count)]
    losses: dict[str, list[float]] = {}
    agent = member.agent
    rollouts = run_episodes_batched(
        vec, lambda obs: agent.behaviour_action(obs, env_steps + vec.t * e_count),
        [episode_seed(seed, first + e) for e in range(e_count)],
        on_step=lambda e, tr: _store_and_update([member], agent, tr, env_steps + tr.t * e_count + e + 1, [accs[e]],
                                                [losses]),
        reward=member.reward)
    steps_per_s = sum(r.slots for r in rollouts) / (time.perf_counter() - t0)
    return [_history_row(first + e, r.metrics, accs[e], steps_per_s, agent, first, losses)
            for e, r in enumerate(rollouts)]
