"""Matched / mismatched evaluation of a trained run or a baseline policy, with JSON and a trajectory plot.

The function behind ``lere evaluate``: a policy (a run's actor, or ``lere.baselines.POLICIES[name]``)
is evaluated under each requested execution model on the same fixed test seeds; a run's own motion
is the matched test, the other one the mismatched test (Section VIII-C). A run is re-evaluated only
at the antenna number it was trained at (the SE-vs-N study trains one policy per N).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lere.config import LereConfig, ScenarioConfig
from lere.env.uav_env import MOTIONS
from lere.io import atomic_write_json
from lere.marl.evaluation import EvalResult, evaluate
from lere.marl.plots import TRAJECTORY_PANELS, plot_trajectories
from lere.marl.rundir import load_run

__all__ = ["assess"]


def _with_antennas(scenario: ScenarioConfig, n: int | None) -> ScenarioConfig:
    if n is None:
        return scenario
    return dataclasses.replace(scenario, radio=dataclasses.replace(scenario.radio, n_antennas=n))


def assess(run_dir: str | Path | None = None, policy: str | None = None, config: LereConfig | None = None,
           motions: Sequence[str] = MOTIONS, episodes: int = 10, test_seed: int = 10_000, policy_seed: int = 0,
           antennas: int | None = None, realizations: int | None = None, out: str | Path | None = None,
           progress: bool = False, device: str = "cpu") -> dict[str, Any]:
    """Evaluate a run (``run_dir``) or a named baseline (``policy``) under each motion in ``motions``.

    Writes ``results_N<n>.json`` and ``trajectory_<motion>_N<n>.png`` (the first test episodes, targets vs
    realized) into ``out`` (default ``<run_dir>/eval``; required for a baseline) and returns the
    results dict. ``device``: where a run's policy network runs (baselines need none).
    """
    if (run_dir is None) == (policy is None):
        raise ValueError("give exactly one of run_dir (a trained run) or policy (a baseline name)")
    bad = [m for m in motions if m not in MOTIONS]
    if bad or not motions:
        raise ValueError(f"motions must be a non-empty subset of {list(MOTIONS)}, got {list(motions)}")
    info: dict[str, Any]
    if run_dir is not None:
        if config is not None:
            raise ValueError("config: a run is evaluated with its own stored config; do not pass one")
        cfg, agent, meta = load_run(run_dir, device=device)
        trained_n = cfg.scenario.radio.n_antennas
        if antennas is not None and antennas != trained_n:
            raise ValueError(f"antennas={antennas}: the policy in {str(run_dir)!r} was trained at N={trained_n}; "
                             "it is re-evaluated only at that N (train one policy per N for the SE-vs-N study)")
        scenario = cfg.scenario
        pol: Any = agent.policy(name=f"maddpg[{meta['reward']}-{meta['motion'].upper()}]")
        info = {"run_dir": str(run_dir), "reward": meta["reward"], "trained_motion": meta["motion"],
                "episodes_trained": meta["episodes_trained"]}
        out = Path(run_dir) / "eval" if out is None else Path(out)
    else:
        from lere.baselines import make_policy

        if out is None:
            raise ValueError("out: a baseline evaluation needs an output directory (--out)")
        pol = make_policy(policy, seed=policy_seed)
        scenario = _with_antennas((config or LereConfig()).scenario, antennas)
        info = {"policy": policy, "policy_seed": policy_seed}
        out = Path(out)
    n = scenario.radio.n_antennas
    results: dict[str, EvalResult] = {}
    for motion in motions:
        results[motion] = evaluate(pol, scenario, motion=motion, episodes=episodes, seed=test_seed,
                                   realizations=realizations, keep_records=True, progress=progress)
        shown = list(zip(results[motion].records, results[motion].seeds))[:TRAJECTORY_PANELS]
        plot_trajectories([rec.arrays for rec, _ in shown], out / f"trajectory_{motion}_N{n}.png",
                          title=f"{pol.name}, {motion.upper()} execution",
                          labels=[f"test seed {seed}: S_ep = {rec.meta['S_ep']:.2f} bit/s/Hz" for rec, seed in shown])
    summary: dict[str, Any] = {**info, "n_antennas": n, "flight_profile": scenario.flight.profile,
                               "test_seeds": list(results[motions[0]].seeds),
                               "results": {m: r.summary() for m, r in results.items()}}
    if run_dir is not None:
        summary["matched"] = info["trained_motion"] if info["trained_motion"] in results else None
    atomic_write_json(out / f"results_N{n}.json", summary)
    return summary
