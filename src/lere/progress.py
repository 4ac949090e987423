"""Progress bars: tqdm's on a terminal, plain lines in a log, and the episode bar of a training.

Every bar of the package comes from :func:`progress_bar`. On a terminal it is tqdm's own; where stderr is
not a terminal (a log file, CI, ``nohup``) tqdm's carriage-return frames would pile up as one endless line,
so the bar writes whole lines instead, at most one every :data:`PLAIN_INTERVAL_S` seconds and the final one.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from tqdm import tqdm
from tqdm.std import EMA

__all__ = ["progress_bar", "LineBar", "TrainingBar", "kernels_to_compile", "PLAIN_INTERVAL_S"]

PLAIN_INTERVAL_S = 30.0
"""seconds between two lines of a bar written to a log (a terminal's bar redraws every 0.1 s)"""


class LineBar(tqdm):
    """A tqdm bar that writes whole lines (no carriage returns, no redraws), for output that is not a terminal."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("mininterval", PLAIN_INTERVAL_S)
        kwargs.setdefault("ascii", True)
        kwargs["dynamic_ncols"] = False
        self._last_line = ""
        super().__init__(*args, **kwargs)

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        line = self.__str__() if msg is None else msg
        if not line or line == self._last_line:
            return False  # tqdm clears a bar by displaying '' (and then writes '\r' unless told nothing was shown)
        self._last_line = line
        self.fp.write(line + "\n")
        self.fp.flush()
        return True

    def clear(self, nolock: bool = False) -> None:
        """Nothing to clear: a written line stays (tqdm.write() calls this before its message)."""

    def close(self) -> None:
        if not self.disable and self._last_line:  # a bar never shown (tqdm's delay) ends without a line, as tqdm's
            self._ema_dt = lambda: None  # the final line shows the overall rate, as tqdm's own does
            self.display()
        self.leave = False  # tqdm's leave=True redraws the bar and ends it with a newline: a blank line here
        super().close()


def _stream_is_terminal(stream: Any) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def progress_bar(*args: Any, **kwargs: Any) -> tqdm:
    """A tqdm bar (the same arguments) suited to where it is written: tqdm's own on a terminal and in a notebook,
    :class:`LineBar` elsewhere."""
    stream = kwargs.get("file") or sys.stderr
    if _stream_is_terminal(stream):
        return tqdm(*args, **kwargs)
    if "ipykernel" in sys.modules and os.environ.get("TERM") != "dumb":
        from tqdm.auto import tqdm as auto_tqdm  # a notebook's widget, not lines

        return auto_tqdm(*args, **kwargs)
    return LineBar(*args, **kwargs)


def kernels_to_compile() -> bool:
    """Whether a compiled kernel of the loaded lere modules is neither compiled in this process nor cached on disk,
    so that its first call compiles it (tens of seconds; numba caches the result for later runs)."""
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    for name, module in list(sys.modules.items()):
        if not name.startswith("lere.") or module is None:
            continue
        for value in vars(module).values():
            if not isinstance(value, CPUDispatcher) or value.signatures:
                continue
            # numba's cache index (internal, hence the guard): no index file means nothing was cached yet
            index = getattr(getattr(getattr(value, "_cache", None), "_cache_file", None), "_index_path", None)
            if index is not None and not os.path.exists(index):
                return True
    return False


class TrainingBar:
    """The episode bar of a training, whose rate and ETA are those of the episodes still to come.

    The first episode of a fresh install compiles the kernels (said beforehand): the bar's clock starts after that
    episode, so its elapsed time and s/episode leave the compile out (the run's wall time in the summary keeps it).
    The warm-up episodes make no updates and are quicker than the learning episodes that follow: the bar shows no
    ETA during the warm-up, and its rate estimate restarts when the updates begin.
    """

    def __init__(self, total: int, initial: int, desc: str, enabled: bool, warm: bool) -> None:
        self._warm = warm
        self._compiling = enabled and kernels_to_compile()
        self._restart_next = False
        if self._compiling:
            print("compiling kernels (first run only; numba caches them): the first episode takes a minute or so",
                  file=sys.stderr, flush=True)
        self.bar = progress_bar(total=total, initial=initial, disable=not enabled, unit="ep", desc=desc,
                                dynamic_ncols=True, bar_format=None if warm else _WARMUP_FORMAT)

    def update(self, episodes: int, learning: bool, **postfix: str) -> None:
        """``episodes`` more done; ``learning``: the updates have started (the warm-up is over)."""
        self.bar.set_postfix(refresh=False, **postfix)
        self.bar.update(episodes)
        if self.bar.disable:  # a bar without output (or closed) keeps no clock to restart
            return
        if learning and not self._warm:
            self._warm = True
            self.bar.bar_format = None
            self._restart_next = True
        now = self.bar._time()
        if self._compiling:
            # the compile is no episode's cost: the bar's clock (its elapsed time and overall rate, which its last
            # line shows) starts after it
            self._compiling, self._restart_next = False, True
            self.bar.initial, self.bar.start_t = self.bar.n, now
        if self._restart_next:
            self._restart_next = False
            # tqdm's rate is a moving average over the intervals between redraws: start it afresh from here
            self.bar._ema_dn, self.bar._ema_dt = EMA(self.bar.smoothing), EMA(self.bar.smoothing)
            self.bar.last_print_n, self.bar.last_print_t = self.bar.n, now

    def close(self) -> None:
        self.bar.close()


_WARMUP_FORMAT = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}, warm-up: no ETA yet{postfix}]"
