"""Ctrl-C that lands inside a compiled call.

SIGINT raises KeyboardInterrupt wherever the interpreter next checks for signals. When that check happens inside a
numba dispatcher call, CPython reports "<dispatcher> returned a result with an exception set": a SystemError whose
cause is the KeyboardInterrupt. Long runs map it back, so that a Ctrl-C marks the run interrupted (and resumable)
instead of failed, whatever code it happened to land in.
"""

from __future__ import annotations

__all__ = ["caused_by_ctrl_c"]


def caused_by_ctrl_c(exc: BaseException) -> bool:
    """Whether ``exc`` is a KeyboardInterrupt, or an exception raised from one (its cause or context chain)."""
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return True
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return False
