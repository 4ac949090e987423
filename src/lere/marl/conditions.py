"""Test conditions of a trained policy: a motion model and, optionally, a change of the test scenario.

A training job's ``eval_motions`` names the conditions it is tested under (:mod:`lere.marl.job`). ``"im"`` and ``"fm"`` are the
paper's matched and mismatched tests; the others change one thing at test time only, so one trained policy
answers "would Delta_drop appear if ...?" without new training (the IM->FM study, :mod:`lere.experiments.imfm`):

==================  ==========================================================================================
condition           test scenario
==================  ==========================================================================================
``fm_horizon200``   FM with N_f = 200 control steps per slot (T_f = 1 s instead of 6 s)
``fm_horizon400``   FM with N_f = 400 (T_f = 2 s)
``fm_nocap``        FM without the 12 m/s horizontal speed-command cap
``fm_v0_0``         FM with every UAV at rest at the start (``max_initial_speed`` 0 instead of 5 m/s)
``fm_v0_15``        FM with initial speeds U(0, 15) m/s
``im_v0_0``         IM with the same initial states as ``fm_v0_0`` (the IM side of its Delta_drop)
``im_v0_15``        IM with the same initial states as ``fm_v0_15``
``fm_px4``          FM with the PX4-like attitude loop (``FlightParams.profile = "px4"``)
``fm_hidden``       FM with the flight state hidden from the policy: velocity, roll, pitch and body rates read
                    as a hovering UAV's, as they always do under IM (the observation shift)
==================  ==========================================================================================

For every FM condition the job also keeps per-slot diagnostics of the test episodes
(:func:`slot_diagnostics`): what the policy commands, how far the UAVs get, whether the targets keep moving.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from lere.config import ScenarioConfig, with_flight_profile
from lere.record import EpisodeRecord

__all__ = ["CONDITIONS", "check_conditions", "condition_scenario", "slot_diagnostics", "baseline_of"]


def _flight(**changes: Any) -> Callable[[ScenarioConfig], ScenarioConfig]:
    return lambda sc: dataclasses.replace(sc, flight=dataclasses.replace(sc.flight, **changes))


def _scenario(**changes: Any) -> Callable[[ScenarioConfig], ScenarioConfig]:
    return lambda sc: dataclasses.replace(sc, **changes)


CONDITIONS: dict[str, tuple[str, Callable[[ScenarioConfig], ScenarioConfig]]] = {
    "im": ("im", lambda sc: sc),
    "fm": ("fm", lambda sc: sc),
    "fm_horizon200": ("fm", _flight(n_steps=200)),
    "fm_horizon400": ("fm", _flight(n_steps=400)),
    "fm_nocap": ("fm", _flight(speed_cap=False)),
    "fm_v0_0": ("fm", _scenario(max_initial_speed=0.0)),
    "fm_v0_15": ("fm", _scenario(max_initial_speed=15.0)),
    "im_v0_0": ("im", _scenario(max_initial_speed=0.0)),
    "im_v0_15": ("im", _scenario(max_initial_speed=15.0)),
    "fm_px4": ("fm", lambda sc: dataclasses.replace(sc, flight=with_flight_profile(sc.flight, "px4"))),
    "fm_hidden": ("fm", _scenario(observe_flight_state=False)),
}
"""condition name -> (motion model, the test scenario made from the training scenario)"""


def check_conditions(names: Sequence[str]) -> None:
    """Unknown condition names raise, listing the valid ones."""
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown:
        raise ValueError(f"eval_motions: unknown test condition(s) {unknown}; valid: {list(CONDITIONS)}")


def condition_scenario(scenario: ScenarioConfig, condition: str) -> tuple[str, ScenarioConfig]:
    """The motion model and the scenario of ``condition`` for a policy trained on ``scenario``."""
    check_conditions([condition])
    motion, change = CONDITIONS[condition]
    return motion, change(scenario)


def baseline_of(condition: str) -> str:
    """The IM condition whose S_ep is the reference of ``condition``'s Delta_drop: the IM test with the same
    initial states (``im_v0_15`` for ``fm_v0_15``), plain ``im`` for changes IM does not see (the flight)."""
    motion, _ = CONDITIONS[condition]
    twin = "im" + condition[len(motion):]
    return twin if twin in CONDITIONS else "im"


def slot_diagnostics(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """Per-slot means over the test episodes and UAVs, and quantiles of the commanded move.

    ``move``: ||q_tgt - q_start||, the move a slot commands [m]; ``per``: the PER; ``error``: ||q_act - q_tgt||
    [m]; ``drift``: ||q_tgt[t] - q_tgt[t-1]||, how far the target itself jumps (0 for t = 0) [m];
    ``move_quantiles``: the 10/50/90 % quantiles of the commanded move over all UAV-slots (``all``) and over the
    last 5 slots of every episode (``last5``).
    """
    if not records:
        raise ValueError("records: slot diagnostics need at least one test episode")
    move = np.stack([r.arrays["displacement"] for r in records])                       # (E, T, M)
    per = np.stack([r.arrays["per"] for r in records])
    error = np.stack([r.arrays["position_error"] for r in records])
    tgt = np.stack([r.arrays["q_tgt"] for r in records])                               # (E, T, M, 3)
    drift = np.zeros(move.shape)
    drift[:, 1:] = np.linalg.norm(np.diff(tgt, axis=1), axis=-1)
    quantiles = (10, 50, 90)
    return {"move": move.mean(axis=(0, 2)).tolist(), "per": per.mean(axis=(0, 2)).tolist(),
            "error": error.mean(axis=(0, 2)).tolist(), "drift": drift.mean(axis=(0, 2)).tolist(),
            "move_quantiles": {"all": np.percentile(move, quantiles).tolist(),
                               "last5": np.percentile(move[:, -5:], quantiles).tolist()}}
