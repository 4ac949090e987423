"""The field machinery of every config dataclass: ``param`` (a field with its doc and range) and validation, and
the argument checks every other module uses (:func:`is_integer`, :func:`is_real`).

Shared by :mod:`lere.config_scenario` and :mod:`lere.config`; users import from :mod:`lere.config`.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import field
from typing import Any

import numpy as np

__all__ = ["ConfigError", "param", "is_integer", "is_real"]


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type, non-finite or outside its allowed range.

    A check of one field also records ``field`` (``"RadioParams.n_antennas"``), the ``value`` it got and the
    ``reason``, so that the command line can say the flag the user typed and a TOML file its own key
    (:meth:`named`) instead of the dataclass field.
    """

    def __init__(self, message: str, *, field: str | None = None, value: Any = None, reason: str | None = None) -> None:
        super().__init__(message)
        self.field, self.value, self.reason = field, value, reason

    def named(self, name: str, value_text: str | None = None) -> ConfigError:
        """The same error told of ``name`` (a flag, ``--antennas``, or a TOML key, ``[scenario.radio] n_antennas``),
        with the value written as ``value_text`` (default: ``= <value>``); an error without a field is returned
        as it is."""
        if self.reason is None:
            return self
        shown = f"= {self.value!r}" if value_text is None else value_text
        return ConfigError(f"{name} {shown} {self.reason}")  # named once: no field left to rename again


def _invalid(where: str, value: Any, reason: str) -> ConfigError:
    return ConfigError(f"{where} = {value!r} {reason}", field=where, value=value, reason=reason)


def param(default: Any, doc: str, lo: float | None = None, hi: float | None = None,
          *, lo_open: bool = False, hi_open: bool = False, choices: tuple[str, ...] | None = None,
          length: int | None = None) -> Any:
    """A dataclass field with its documentation and the range ``__post_init__`` enforces."""
    return field(default=default, metadata={
        "doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
        "choices": choices, "length": length})


def is_integer(value: Any, lo: int | None = None, hi: int | None = None) -> bool:
    """Whether ``value`` is an integer (python or numpy) in [lo, hi] (None: unbounded); a bool is not one,
    although Python counts it as an int, so ``True`` never passes for a seed or a count."""
    return (isinstance(value, (int, np.integer)) and not isinstance(value, bool)
            and (lo is None or value >= lo) and (hi is None or value <= hi))


def is_real(value: Any) -> bool:
    """Whether ``value`` is a finite real number (python or numpy); a bool is not one."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _range_text(meta: dict) -> str:
    lo, hi = meta["lo"], meta["hi"]
    # an unbounded side is open: infinities are never allowed (every value must be finite)
    left = "(" if meta["lo_open"] or lo is None else "["
    right = ")" if meta["hi_open"] or hi is None else "]"
    return f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def _check_scalar(owner: str, name: str, value: Any, kind: type, meta: dict) -> None:
    where = f"{owner}.{name}"
    if kind is bool:
        if not isinstance(value, bool):
            raise _invalid(where, value, "must be a bool (true or false)")
        return
    if kind is str:
        if not isinstance(value, str):
            raise _invalid(where, value, "must be a string")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise _invalid(where, value, f"is not one of {list(meta['choices'])}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _invalid(where, value, f"must be a number; allowed range {_range_text(meta)}")
    if kind is int and not isinstance(value, int):
        raise _invalid(where, value, f"must be an integer; allowed range {_range_text(meta)}")
    if not math.isfinite(value):
        raise _invalid(where, value, f"must be finite; allowed range {_range_text(meta)}")
    lo, hi = meta["lo"], meta["hi"]
    bad_lo = lo is not None and (value <= lo if meta["lo_open"] else value < lo)
    bad_hi = hi is not None and (value >= hi if meta["hi_open"] else value > hi)
    if bad_lo or bad_hi:
        raise _invalid(where, value, f"is outside the allowed range {_range_text(meta)}")


def _hints(cls: type) -> dict[str, Any]:
    """Field types of a parameter dataclass, ``X | None`` read as ``X`` (None only ever means "take the
    profile's value", resolved in ``__post_init__`` before validation)."""
    out = {}
    for name, kind in typing.get_type_hints(cls).items():
        args = typing.get_args(kind)
        if isinstance(kind, types.UnionType) and type(None) in args:
            kind = next(a for a in args if a is not type(None))
        out[name] = kind
    return out


def _validate(obj: Any) -> None:
    """Check every field of a parameter dataclass against its type and metadata."""
    owner = type(obj).__name__
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            if not isinstance(value, kind):
                raise ConfigError(f"{owner}.{f.name} must be a {kind.__name__}, got {type(value).__name__}")
            continue
        meta = f.metadata
        if typing.get_origin(kind) is tuple:
            elem = typing.get_args(kind)[0]
            if not isinstance(value, tuple):
                raise ConfigError(f"{owner}.{f.name} must be a tuple, got {value!r}")
            if meta.get("length") is not None and len(value) != meta["length"]:
                raise ConfigError(f"{owner}.{f.name} must have {meta['length']} entries, got {len(value)}")
            for i, v in enumerate(value):
                _check_scalar(owner, f"{f.name}[{i}]", v, elem, meta)
        else:
            _check_scalar(owner, f.name, value, kind, meta)
