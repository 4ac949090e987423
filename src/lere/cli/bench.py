"""Run a benchmark of a hot path and print its timings beside a plain reference implementation.

Benchmarks live in the source checkout's ``benchmarks/`` folder (they are not installed with the
package). They time fixed cases (the paper's M = 4, K = 10, N = 6 with fixed seeds) so that timings
compare across machines and commits: they take no --config and no --seed. --out DIR also writes
each benchmark's output to DIR/bench_NAME.txt. Example::

    lere bench flight        # same as: python benchmarks/bench_flight.py
    lere bench all --out bench-results
"""

from __future__ import annotations

import argparse
import contextlib
import io
import runpy
import sys
from pathlib import Path

from lere.cli import UsageError, add_common_arguments

BENCHMARKS = ("flight", "radio", "env", "marl")


def _benchmark_dir() -> Path:
    here = Path(__file__).resolve()
    for candidate in (Path.cwd() / "benchmarks", here.parents[3] / "benchmarks"):
        if (candidate / "bench_flight.py").is_file():
            return candidate
    raise UsageError("benchmarks/ not found: run `lere bench` from a source checkout of LERE")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=(*BENCHMARKS, "all"), help="which hot path to benchmark")
    add_common_arguments(parser, out_help="also write each benchmark's output to DIR/bench_NAME.txt "
                                          "(default: print only)", computes=False)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (for a smoke check)")


class _Tee(io.TextIOBase):
    """Print as usual and keep a copy for --out."""

    def __init__(self, stream: io.TextIOBase) -> None:
        self.stream = stream
        self.copy = io.StringIO()

    def write(self, text: str) -> int:
        self.copy.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


def run(args: argparse.Namespace) -> int:
    from lere.io import atomic_write_text

    folder = _benchmark_dir()
    names = BENCHMARKS if args.name == "all" else (args.name,)
    for k, name in enumerate(names, 1):
        script = folder / f"bench_{name}.py"
        if not args.no_progress:  # a benchmark runs for a minute or more before its first line
            print(f"[{k}/{len(names)}] bench {name}: {script}", file=sys.stderr, flush=True)
        saved = sys.argv
        sys.argv = [str(script), *(["--quick"] if args.quick else [])]
        tee = _Tee(sys.stdout)
        try:
            with contextlib.redirect_stdout(tee):
                runpy.run_path(str(script), run_name="__main__")
        except SystemExit as exc:  # a script ending in sys.exit(main()) must not end the others
            if exc.code not in (None, 0):
                return int(exc.code) if isinstance(exc.code, int) else 1
        finally:
            sys.argv = saved
        if args.out is not None:
            atomic_write_text(Path(args.out) / f"bench_{name}.txt", tee.copy.getvalue())
    if args.out is not None:
        print(f"output: {args.out}/bench_*.txt", file=sys.stderr)
    return 0
