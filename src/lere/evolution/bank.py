"""The RLAC bank: logged offline episodes of diverse reference policies, collected once per scenario.

Policies: ``random``, ``hover``, ``kmeans-ppa`` (``lere.baselines.POLICIES``) and noisy versions of
hover and K-means-PPA (Gaussian action noise of std ``rlac_noise_std``, clipped to the action box),
``rlac_episodes_per_policy`` episodes each. All policies see the same test layouts (env seeds
``base + e``), so the well / poor split reflects how the policies act more than where the users
happen to be. Episodes are saved one by one (``<dir>/<id>.npz``) and reused: an interrupted
collection resumes, and a finished bank for the same scenario is never collected again.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from lere.config import LereConfig, config_to_dict
from lere.record import EpisodeRecord
from lere.evolution.rlac import EpisodeBank
from lere.io import atomic_write_json

__all__ = ["BANK_POLICIES", "NoisyPolicy", "bank_key", "collect_bank"]

BANK_POLICIES: tuple[tuple[str, bool], ...] = (
    ("random", False), ("hover", False), ("kmeans-ppa", False), ("hover", True), ("kmeans-ppa", True))
"""(policy name, with action noise)"""
_SEED_BASE = 20_000
"""env seeds of bank episodes (distinct from the training episodes' hashed seeds and the test seeds)"""
_BATCH = 16
"""bank episodes stepped together in one UavCellFreeVecEnv: each equals its lone run (docs/design.md
"Batched environment"), and the batch shares the per-call cost of flight and radio"""


class NoisyPolicy:
    """A reference policy with Gaussian action noise (its own Generator, rebuilt in ``reset``)."""

    def __init__(self, base: Any, std: float, seed: int) -> None:
        if not std > 0:
            raise ValueError(f"std must be > 0, got {std!r}")
        self.base = base
        self.std = float(std)
        self.seed = int(seed)
        self.name = f"{getattr(base, 'name', type(base).__name__)}+noise"
        self._rng = np.random.default_rng(seed)

    def reset(self, env: Any) -> None:
        episode = 0 if env.episode_seed is None else env.episode_seed
        self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, episode]))
        self.base.reset(env)

    def act(self, obs: np.ndarray, env: Any) -> np.ndarray:
        a = np.asarray(self.base.act(obs, env), dtype=np.float64)
        return np.clip(a + self._rng.normal(0.0, self.std, a.shape), -1.0, 1.0)


def bank_key(config: LereConfig, motion: str, seed: int) -> str:
    """What makes two banks identical: scenario, motion, bank budget and seed."""
    evo = config.evolution
    payload = {"scenario": config_to_dict(config.scenario), "motion": motion, "seed": seed,
               "episodes": evo.rlac_episodes_per_policy, "noise": evo.rlac_noise_std,
               "policies": [list(p) for p in BANK_POLICIES]}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def collect_bank(config: LereConfig, folder: Path, seed: int = 0, progress: bool = False) -> EpisodeBank:
    """Collect (or reload) the bank for ``config.scenario`` under ``config.evolution.motion``."""
    from lere.progress import progress_bar

    evo = config.evolution
    folder = Path(folder)
    key = bank_key(config, evo.motion, seed)
    manifest_path = folder / "bank.json"
    if manifest_path.is_file():
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        if manifest.get("key") == key and manifest.get("complete"):
            return EpisodeBank(tuple(EpisodeRecord.load(folder / f"{i}.npz") for i in manifest["ids"]))
    plan = [(name, noisy, e) for name, noisy in BANK_POLICIES for e in range(evo.rlac_episodes_per_policy)]
    ids = [f"{name}{'+noise' if noisy else ''}-{e}" for name, noisy, e in plan]
    atomic_write_json(manifest_path, {"key": key, "complete": False, "ids": ids})
    records: dict[str, EpisodeRecord] = {}
    pending = []
    for (name, noisy, e), ep_id in zip(plan, ids):
        path = folder / f"{ep_id}.npz"
        if path.is_file():
            record = EpisodeRecord.load(path)
            if record.meta.get("bank_key") == key:  # an episode of this very bank, from an interrupted run
                records[ep_id] = record
                continue
        pending.append((name, noisy, e, ep_id))
    with progress_bar(total=len(plan), initial=len(records), desc="RLAC bank", unit="ep", disable=not progress) as bar:
        for start in range(0, len(pending), _BATCH):
            for record in _collect_batch(config, pending[start:start + _BATCH], key, seed):
                record.save(folder / f"{record.meta['id']}.npz")
                records[record.meta["id"]] = record
                bar.update(1)
    atomic_write_json(manifest_path, {"key": key, "complete": True, "ids": ids})
    return EpisodeBank(tuple(records[i] for i in ids))


def _collect_batch(config: LereConfig, batch: list[tuple[str, bool, int, str]], key: str,
                   seed: int) -> list[EpisodeRecord]:
    """The episodes (policy name, noisy, episode, id) of ``batch``, run side by side, one policy object each."""
    from lere.baselines import make_policy
    from lere.env import UavCellFreeVecEnv
    from lere.marl.rollout import run_episodes_batched

    evo = config.evolution
    vec = UavCellFreeVecEnv(config.scenario, motion=evo.motion, num_envs=len(batch), keep_records=True)
    policies = [NoisyPolicy(make_policy(name, seed=seed), evo.rlac_noise_std, seed=seed + 1) if noisy
                else make_policy(name, seed=seed) for name, noisy, _, _ in batch]

    def reset(vec_env: Any) -> None:
        for policy, env in zip(policies, vec_env.envs):
            policy.reset(env)

    def act(obs: np.ndarray) -> np.ndarray:
        return np.stack([policy.act(o, env) for policy, o, env in zip(policies, obs, vec.envs)])

    run_episodes_batched(vec, act, [_SEED_BASE + seed * 1_000 + e for _, _, e, _ in batch], on_reset=reset)
    return [env.episode_record(meta={"id": ep_id, "policy": name, "noisy": noisy, "bank_seed": seed, "episode": e,
                                     "bank_key": key})
            for env, (name, noisy, e, ep_id) in zip(vec.envs, batch)]
