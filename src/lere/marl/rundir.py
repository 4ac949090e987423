"""A training run's directory: run.json, metrics files, TensorBoard, checkpoints and their exact restore, and
loading a run (its config, its learner, its run.json).

The layout is described in :mod:`lere.marl.trainer`; every file is written atomically.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import math
import random
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lere.config import LereConfig, config_from_dict, read_config_data
from lere.env import ENV_VERSION
from lere.io import FolderInUse, NotARunFolder, atomic_write, atomic_write_json, atomic_write_text
from lere.marl.learner import LEARNERS, Learner, check_device, make_learner
from lere.marl.replay import ReplayBuffer

log = logging.getLogger("lere.marl")

CHECKPOINT_FORMAT = "lere-maddpg-checkpoint-v1"
RUN_FORMAT = "lere-train-run-v1"
# the env version of the runs written before run.json recorded one (lere.env.uav_env's version history)
_UNRECORDED_ENV_VERSION = 3

__all__ = ["CHECKPOINT_FORMAT", "RUN_FORMAT", "json_safe", "load_run", "load_run_config", "prepare_run_dir",
           "mark_run", "read_run_json", "load_checkpoint", "config_diff", "write_metrics", "tensorboard_writer",
           "checkpoint_state", "save_checkpoint", "restore_checkpoint", "stored_reward"]


# ----------------------------------------------------------------------------------------------
# run directory
# ----------------------------------------------------------------------------------------------
def prepare_run_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise FolderInUse(f"out {str(out)!r} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not (out / "run.json").is_file():
            raise FolderInUse(f"out {str(out)!r} is not empty and is not a LERE run directory; choose another "
                                  "path (--force only replaces LERE runs)")
        if not force:
            raise FolderInUse(f"run directory {str(out)!r} already holds a run; pass force=True (--force) to "
                                  "replace it or resume=True (--resume) to continue it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def mark_run(run_dir: Path, status: str, **extra: Any) -> None:
    """Set run.json's status after the loop ended abnormally; the rest of it (episodes_done) still
    describes the last checkpoint, which is what a resume starts from."""
    meta = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    atomic_write_json(run_dir / "run.json", {**meta, "status": status, **extra})


def read_run_json(run_dir: Path) -> dict[str, Any]:
    path = run_dir / "run.json"
    if not path.is_file():
        raise NotARunFolder(f"{str(run_dir)!r} is not a LERE run directory (no run.json)")
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: corrupted run.json: {exc}") from exc
    if meta.get("format") != RUN_FORMAT:
        raise ValueError(f"{path}: not a LERE training run (format {meta.get('format')!r}, expected {RUN_FORMAT!r})")
    return meta


def load_run_config(run_dir: Path) -> LereConfig:
    """A run's stored ``config.toml``, when the run is of the env version this lere builds.

    A policy is trained for one layout of the observation and the action, ``lere.env.ENV_VERSION``, which run.json
    records: a run of another version is refused, naming the version found and the one needed, rather than loaded
    into an env it was not trained for. Runs written before run.json recorded it are of version 3 when their
    config has ``[maddpg] prior_altitudes`` (added after the last layout change); older ones are refused, as their
    learner also had other defaults. A run stored before each learner had its config class keeps a learner's
    fields flat in ``[maddpg]``; they move into its section."""
    data = read_config_data(run_dir / "config.toml")
    maddpg = data.setdefault("maddpg", {})
    for name, spec in LEARNERS.items():
        for f in dataclasses.fields(spec.config):
            if f.name in maddpg:
                maddpg.setdefault(name, {})[f.name] = maddpg.pop(f.name)
    found = read_run_json(run_dir).get("env_version")
    if found is None:
        found = _UNRECORDED_ENV_VERSION if "prior_altitudes" in maddpg.get("shared", {}) else None
    if found != ENV_VERSION:
        shown = "unknown (not recorded, and a config from before prior_altitudes)" if found is None else found
        raise ValueError(f"run {str(run_dir)!r} is of env version {shown}, this lere builds env version {ENV_VERSION} "
                         "(the version history of lere.env.uav_env): load it with the lere of its version")
    return config_from_dict(LereConfig, data)


def load_run(run_dir: str | Path, device: str = "cpu") -> tuple[LereConfig, Learner, dict[str, Any]]:
    """The stored config, the trained learner (from ``checkpoint.pt``) and ``run.json`` of a run, with
    ``episodes_trained`` and ``env_steps`` from the checkpoint."""
    run_dir = Path(run_dir)
    meta = read_run_json(run_dir)
    config = load_run_config(run_dir)
    ckpt = load_checkpoint(run_dir / "checkpoint.pt")
    agent = make_learner(config.scenario, config.maddpg, device=check_device(device),
                         seed=int(ckpt["agent"].get("seed", 0)))
    try:
        agent.load_state_dict(ckpt["agent"])
    except ValueError as exc:  # the learner's own check of learner, dimensions and widths, said for this run
        raise ValueError(f"the checkpoint in {str(run_dir)!r} does not fit its config.toml (M={config.scenario.n_uavs}, "
                         f"K={config.scenario.n_ues}): {exc}") from exc
    return config, agent, {**meta, "episodes_trained": int(ckpt["episode"]), "env_steps": int(ckpt["env_steps"])}


def load_checkpoint(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise NotARunFolder(f"no checkpoint at {str(path)!r}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError / UnpicklingError / EOFError on damage
        raise ValueError(f"checkpoint {str(path)!r} is corrupted or not a LERE checkpoint: {exc}") from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {str(path)!r} is not a LERE MADDPG checkpoint ({CHECKPOINT_FORMAT})")
    return ckpt


def config_diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(va):
            out += config_diff(va, vb, key + ".")
        elif va != vb:
            out.append(f"{key}: {va!r} (run) vs {vb!r} (given)")
    return out


def write_metrics(run_dir: Path, history: list[dict[str, Any]], evaluations: list[dict[str, Any]]) -> None:
    atomic_write_text(run_dir / "metrics.jsonl", "".join(json.dumps(json_safe(h)) + "\n" for h in history))
    atomic_write_text(run_dir / "evaluations.jsonl", "".join(json.dumps(json_safe(e)) + "\n" for e in evaluations))
    columns: list[str] = []
    for row in history:
        columns += [k for k in row if k not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, restval="", lineterminator="\n")
    writer.writeheader()
    for row in history:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    atomic_write_text(run_dir / "metrics.csv", buf.getvalue())


def json_safe(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf become null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def tensorboard_writer(run_dir: Path | None, announce: bool) -> Any:
    if run_dir is None:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        # a warning when a person watches (progress on), so that one who expects tb/ learns why it is
        # missing; evolution workers train quietly and would repeat it once per candidate
        log.log(logging.WARNING if announce else logging.INFO, "tensorboard is not installed (pip install "
                "'lere[tb]'): no TensorBoard events in tb/; metrics.csv and metrics.jsonl are written")
        return None
    return SummaryWriter(log_dir=str(run_dir / "tb"))


# ----------------------------------------------------------------------------------------------
# checkpoint
# ----------------------------------------------------------------------------------------------
def checkpoint_state(agent: Learner, buffer: ReplayBuffer, save_buffer: bool, episode: int, env_steps: int,
                      history: list[dict[str, Any]], evaluations: list[dict[str, Any]]) -> dict[str, Any]:
    buf = buffer.state_dict(include_data=save_buffer)
    if save_buffer:
        buf["data"] = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in buf["data"].items()}
    return {"format": CHECKPOINT_FORMAT, "episode": episode, "env_steps": env_steps, "agent": agent.state_dict(),
            "buffer": buf, "history": json_safe(history), "evaluations": json_safe(evaluations),
            "python_random": random.getstate(), "torch_rng": torch.get_rng_state()}


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    atomic_write(path, lambda fh: torch.save(state, fh))


def restore_checkpoint(ckpt: dict[str, Any], agent: Learner, buffer: ReplayBuffer) -> None:
    agent.load_state_dict(ckpt["agent"])
    buf = dict(ckpt["buffer"])
    if "data" in buf:
        buf["data"] = {k: v.numpy() for k, v in buf["data"].items()}
        buffer.load_state_dict(buf)
    else:
        # Saved without the buffer: keep its RNG, refill from empty (documented: not an exact resume).
        buffer.rng.bit_generator.state = buf["rng"]
    random.setstate(_as_random_state(ckpt["python_random"]))
    torch.set_rng_state(ckpt["torch_rng"])


def _as_random_state(state: Any) -> tuple:
    version, internal, gauss = state
    return (version, tuple(internal), gauss)


def stored_reward(run_dir: Path, meta: Mapping[str, Any]) -> Any:
    """The reward a run was trained with: its name if built in, else its stored code."""
    from lere.rewards import NAMED_REWARDS, get_reward, reward_from_code

    name = meta["reward"]
    if name in NAMED_REWARDS:
        return get_reward(name)
    path = run_dir / "reward.py"
    if not path.is_file():
        raise NotARunFolder(f"run {str(run_dir)!r} used reward {name!r} without stored code (no reward.py); "
                                "pass the reward object again")
    return reward_from_code(path.read_text(encoding="utf-8"), name=name)
