"""``ctx``: the read-only view of one step record that reward code receives.

``ctx.<field>`` is every field of :class:`~lere.record.StepRecord` (read-only arrays, floats),
``ctx.M`` / ``ctx.K`` the numbers of UAVs and UEs, and ``ctx.c.<name>`` the ready components of
:mod:`lere.rewards.components`, computed on first use and cached for the step (so ``B^exec-SE`` and
``P^C-F`` share one ``chi`` and one ``P^C-F``).
"""

from __future__ import annotations

import ast
import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np

from lere.record import STEP_ARRAY_FIELDS, StepRecord
from lere.rewards import components as _c

__all__ = ["RewardContext", "ComponentLibrary", "COMPONENT_NAMES", "describe_context"]

_SCALAR_FIELDS = ("noise_power", "d_min", "max_speed", "se_mean")


class _cached:
    """A lock-free cached attribute (functools.cached_property takes a lock per access on Python 3.11)."""

    def __init__(self, fn: Any) -> None:
        self.fn = fn
        self.name = fn.__name__
        self.__doc__ = fn.__doc__

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        value = self.fn(obj)
        obj.__dict__[self.name] = value
        return value


def _frozen(value: np.ndarray) -> np.ndarray:
    value.setflags(write=False)
    return value


class ComponentLibrary:
    """The paper's reward components for one step, as cached read-only attributes (``ctx.c.<name>``)."""

    def __init__(self, ctx: RewardContext) -> None:
        self.__dict__["_ctx"] = ctx

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ctx.c is read-only")

    @_cached
    def se_mean(self) -> float:
        """S^dl: mean downlink SE over the UEs [bit/s/Hz] (global)."""
        return _c.se_mean(self._ctx)

    @_cached
    def interference_penalty(self) -> float:
        """P^interf = mean_k log10(1 + I_k / sigma^2) (global)."""
        return _c.interference_penalty(self._ctx)

    @_cached
    def effective_interference_penalty(self) -> float:
        """I^dl penalty = mean_k log10(1 + I_k^dl / sigma^2), all non-noise SINR-denominator terms (global)."""
        return _c.effective_interference_penalty(self._ctx)

    @_cached
    def effective_interference_mean(self) -> float:
        """I^dl (bar) = mean_k I_k^dl, raw [W] (global; ~1e-12, normalise before use)."""
        return _c.effective_interference_mean(self._ctx)

    @_cached
    def beta_bar(self) -> float:
        """beta (bar) = mean_{m,k} beta_mk, raw linear gain (global; ~1e-9, normalise before use)."""
        return _c.beta_bar(self._ctx)

    @_cached
    def channel_gain_incentive(self) -> float:
        """log10(1 + beta_bar / sigma^2): the EUREKA channel-gain incentive (global)."""
        return _c.channel_gain_incentive(self._ctx)

    @_cached
    def chi(self) -> np.ndarray:
        """chi_mk: UAV m's share of UE k's received power p_mk beta_mk, (M,K), columns sum to ~1."""
        return _frozen(_c.chi(self._ctx))

    @_cached
    def local_se_share(self) -> np.ndarray:
        """B^L-SE_m = sum_k chi_mk S_k / (sum_k S_k + eps), (M,) (local)."""
        return _frozen(_c.local_se_share(self._ctx, self.chi))

    @_cached
    def per_penalty(self) -> np.ndarray:
        """P^F_m = PER_m, (M,) (local)."""
        return self._ctx.per

    @_cached
    def coupled_flight_penalty(self) -> np.ndarray:
        """P^C-F_m = PER_m (1 + eta_v ||v_m|| / v_max + eta_theta (1 - cos theta_v,m)), (M,) (local)."""
        return _frozen(_c.coupled_flight_penalty(self._ctx))

    @_cached
    def exec_se_share(self) -> np.ndarray:
        """B^exec-SE_m = B^L-SE_m exp(-eta_F P^C-F_m), (M,) (local)."""
        return _frozen(_c.exec_se_share(self._ctx, self.local_se_share, self.coupled_flight_penalty))

    @_cached
    def boundary_penalty(self) -> np.ndarray:
        """P^bou_m (hard): 1 when q_act,m is outside Q or within 1 m of a face, else 0, (M,) (local)."""
        return _frozen(_c.boundary_penalty(self._ctx))

    @_cached
    def barrier_penalty(self) -> np.ndarray:
        """P^bar_m: quadratic barrier over the outer 5 % of each axis of Q (1 on a face), (M,) (local)."""
        return _frozen(_c.barrier_penalty(self._ctx))

    @_cached
    def collision_penalty(self) -> np.ndarray:
        """P^c_m: sum over neighbours closer than d_min of (2 - d/d_min), (M,) (local)."""
        return _frozen(_c.collision_penalty(self._ctx))

    @_cached
    def collision_indicator(self) -> np.ndarray:
        """P^col,H_m (Human): 1 when UAV m is closer than d_min to another UAV, (M,) (local)."""
        return _frozen(_c.collision_indicator(self._ctx))

    @_cached
    def position_error_penalty(self) -> np.ndarray:
        """Human's ||q_act,m - q_tgt,m|| / 10 m, (M,) (local)."""
        return _frozen(_c.position_error_penalty(self._ctx))


COMPONENT_NAMES: tuple[str, ...] = tuple(
    name for name, value in vars(ComponentLibrary).items() if isinstance(value, _cached))
"""every name available as ``ctx.c.<name>``"""


class RewardContext:
    """Read-only view of one step record for reward code: fields as attributes, ``M``, ``K``, ``c``."""

    def __init__(self, fields: Mapping[str, Any]) -> None:
        # Attributes live in __dict__ for plain-lookup speed; __setattr__ below keeps them read-only.
        self.__dict__.update(fields)
        self.__dict__["M"] = int(fields["q_act"].shape[0])
        self.__dict__["K"] = int(fields["se"].shape[0])
        self.__dict__["c"] = ComponentLibrary(self)

    @classmethod
    def from_record(cls, record: StepRecord) -> RewardContext:
        """The context of a :class:`StepRecord` (its arrays are already read-only)."""
        if not isinstance(record, StepRecord):
            raise ValueError(f"record must be a StepRecord, got {type(record).__name__}")
        return cls(vars(record))

    @classmethod
    def from_episode_arrays(cls, arrays: Mapping[str, np.ndarray], index: int) -> RewardContext:
        """The context of slot ``index`` of an episode's stacked arrays, without copying them."""
        fields: dict[str, Any] = {"t": int(arrays["t"][index]), "n_slots": int(arrays["n_slots"][index])}
        for name in STEP_ARRAY_FIELDS:
            if name in _SCALAR_FIELDS:
                fields[name] = float(arrays[name][index])
            else:
                fields[name] = _frozen(arrays[name][index].view())
        return cls(fields)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ctx is read-only")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("ctx is read-only")

    def __repr__(self) -> str:
        return f"RewardContext(t={self.__dict__.get('t')}, M={self.M}, K={self.K})"


def _field_docs() -> dict[str, str]:
    """StepRecord's attribute docstrings (the string under each field), read from its source."""
    tree = ast.parse(inspect.getsource(StepRecord))
    body = tree.body[0].body
    docs: dict[str, str] = {}
    for stmt, nxt in zip(body, body[1:]):
        if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            docs[stmt.target.id] = " ".join(nxt.value.value.split())
    return docs


def describe_context() -> str:
    """The reward-code interface as text (for prompts and users): ``ctx`` fields and ``ctx.c`` components."""
    docs = _field_docs()
    lines = ["ctx fields (read-only; M = ctx.M UAVs, K = ctx.K UEs):"]
    lines += [f"- ctx.{name}: {docs.get(name, '')}" for name in ("t", "n_slots", *STEP_ARRAY_FIELDS)]
    lines += ["- ctx.M, ctx.K: numbers of UAVs and UEs", "", "ctx.c components (computed once per step):"]
    lines += [f"- ctx.c.{name}: {getattr(ComponentLibrary, name).__doc__}" for name in COMPONENT_NAMES]
    lines += ["", f"shaping constants: eta_F = {_c.ETA_F}, eta_v = {_c.ETA_V}, eta_theta = {_c.ETA_THETA}, "
              "v_max = ctx.max_speed; penalties are magnitudes (>= 0), the weights carry the sign."]
    return "\n".join(lines) + "\n"
