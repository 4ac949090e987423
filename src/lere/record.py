"""The step record: everything one slot produced, the single input of every reward.

The environment fills one :class:`StepRecord` per slot and hands it to the reward; RLAC and micro
feedback re-score logged episodes offline from the same records (:class:`EpisodeRecord`), and a
replay buffer can be relabelled under another reward. All arrays are float64 and read-only.

Shapes use M = UAVs, K = UEs. Powers are in watts, distances in metres, angles in radians.
"""

from __future__ import annotations

import dataclasses
import io
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from lere.io import atomic_write

__all__ = ["StepRecord", "EpisodeRecord", "STEP_ARRAY_FIELDS"]


@dataclass(frozen=True)
class StepRecord:
    """One slot: commanded and realized geometry, flight state, channel, SE and power allocation."""

    t: int
    """slot index in the episode, 0..T-1"""
    n_slots: int
    """T: slots per episode"""
    q_start: np.ndarray
    """(M,3) realized position at the start of the slot (q_0 of Algorithm 1)"""
    v_start: np.ndarray
    """(M,3) velocity at the start of the slot [m/s]"""
    q_tgt: np.ndarray
    """(M,3) commanded target position q^tgt (inside Q)"""
    q_act: np.ndarray
    """(M,3) realized position q^act after execution (IM: = q_tgt)"""
    v: np.ndarray
    """(M,3) velocity at the end of the slot [m/s] (IM: 0)"""
    attitude: np.ndarray
    """(M,3) Euler angles [roll, pitch, yaw] at the end of the slot [rad]"""
    omega: np.ndarray
    """(M,3) body angular rate at the end of the slot [rad/s]"""
    position_error: np.ndarray
    """(M,) ||q_act - q_tgt|| [m]"""
    displacement: np.ndarray
    """(M,) commanded move ||q_tgt - q_start|| [m]"""
    per: np.ndarray
    """(M,) PER = position_error / max(displacement, per_min_displacement)"""
    speed: np.ndarray
    """(M,) ||v|| at the end of the slot [m/s]"""
    start_speed: np.ndarray
    """(M,) ||v_start|| [m/s]"""
    cos_theta_v: np.ndarray
    """(M,) cos of the angle between v_start and the commanded direction (1 when either is ~0)"""
    ue_pos: np.ndarray
    """(K,3) UE positions [m]"""
    distance: np.ndarray
    """(M,K) UAV-UE distance at the realized positions [m]"""
    beta: np.ndarray
    """(M,K) large-scale fading gain beta_mk (linear)"""
    kappa: np.ndarray
    """(M,K) Rician factor kappa_mk (linear)"""
    p_los: np.ndarray
    """(M,K) LoS probability"""
    se: np.ndarray
    """(K,) UatF downlink SE per UE [bit/s/Hz]"""
    sinr: np.ndarray
    """(K,) effective DL SINR (linear)"""
    signal: np.ndarray
    """(K,) desired-signal power |sum_m E{f_mk^H g_mk}|^2 [W]"""
    interference: np.ndarray
    """(K,) I_k = sum_{l != k} E{|sum_m f_ml^H g_mk|^2} [W] (paper's P_interf term)"""
    total_interference: np.ndarray
    """(K,) all non-noise terms of the SINR denominator [W] (paper's I_k^dl), >= interference"""
    noise_power: float
    """sigma^2 [W]"""
    rho: np.ndarray
    """(M,K) power-allocation ratios, rows sum to <= 1"""
    p_dl: np.ndarray
    """(M,K) p_mk^dl = rho_mk p_m [W]"""
    tx_power: np.ndarray
    """(M,) total transmit power per UAV [W]"""
    boundary_distance: np.ndarray
    """(M,6) signed distance of q_act to the faces of Q: x-x_lo, x_hi-x, y-y_lo, y_hi-y, z-z_lo, z_hi-z
    (negative = outside) [m]"""
    pair_distance: np.ndarray
    """(M,M) realized UAV-UAV distances, +inf on the diagonal [m]"""
    region_low: np.ndarray
    """(3,) lower corner of Q [m]"""
    region_high: np.ndarray
    """(3,) upper corner of Q [m]"""
    d_min: float
    """minimum separation d_min [m]"""
    max_speed: float
    """v_max used to normalise speeds (the horizontal speed cap) [m/s]"""
    se_mean: float
    """S_dl = mean_k se [bit/s/Hz]"""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                arr = np.array(value, dtype=np.float64, copy=True)
                arr.setflags(write=False)
                object.__setattr__(self, f.name, arr)

    @property
    def n_uavs(self) -> int:
        """M"""
        return int(self.q_act.shape[0])

    @property
    def n_ues(self) -> int:
        """K"""
        return int(self.se.shape[0])


STEP_ARRAY_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(StepRecord) if f.name not in ("t", "n_slots"))


@dataclass(frozen=True)
class EpisodeRecord:
    """A whole logged episode: every field of :class:`StepRecord` stacked over the T slots."""

    arrays: Mapping[str, np.ndarray]
    """field name -> array with a leading slot axis (scalars become (T,))"""
    meta: Mapping[str, Any]
    """free-form, JSON-compatible description (policy, seed, motion, S_ep, PER_ep, ...)"""

    @classmethod
    def from_steps(cls, steps: list[StepRecord], meta: Mapping[str, Any] | None = None) -> EpisodeRecord:
        """Stack a list of step records (one episode, in order)."""
        if not steps:
            raise ValueError("steps: an episode record needs at least one step")
        arrays = {name: np.stack([np.asarray(getattr(s, name), dtype=np.float64) for s in steps])
                  for name in STEP_ARRAY_FIELDS}
        arrays["t"] = np.array([s.t for s in steps], dtype=np.int64)
        arrays["n_slots"] = np.array([s.n_slots for s in steps], dtype=np.int64)
        return cls(arrays=arrays, meta=dict(meta or {}))

    def __len__(self) -> int:
        return int(self.arrays["t"].shape[0])

    def step(self, index: int) -> StepRecord:
        """The record of slot ``index`` (0-based position in the log)."""
        kwargs: dict[str, Any] = {}
        for name in STEP_ARRAY_FIELDS:
            value = self.arrays[name][index]
            kwargs[name] = float(value) if np.ndim(value) == 0 else value
        return StepRecord(t=int(self.arrays["t"][index]), n_slots=int(self.arrays["n_slots"][index]), **kwargs)

    def steps(self) -> Iterator[StepRecord]:
        """All step records in order."""
        for i in range(len(self)):
            yield self.step(i)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write a compressed ``.npz`` atomically (meta stored as JSON)."""
        import json

        payload = {name: np.asarray(arr) for name, arr in self.arrays.items()}
        payload["__meta__"] = np.frombuffer(json.dumps(dict(self.meta)).encode("utf-8"), dtype=np.uint8)

        def write(fh: Any) -> None:
            buf = io.BytesIO()
            np.savez_compressed(buf, **payload)
            fh.write(buf.getvalue())

        atomic_write(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> EpisodeRecord:
        """Read an episode written by :meth:`save`."""
        import json

        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(bytes(data["__meta__"]).decode("utf-8"))
            arrays = {name: data[name] for name in data.files if name != "__meta__"}
        missing = set(STEP_ARRAY_FIELDS) - set(arrays)
        if missing:
            raise ValueError(f"{path}: not an episode record, missing fields {sorted(missing)}")
        return cls(arrays=arrays, meta=meta)
