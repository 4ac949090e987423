"""Run a benchmark of a hot path and print its timings beside a plain reference implementation.

Benchmarks live in the source checkout's ``benchmarks/`` folder (they are not installed with the
package). Example::

    lere bench flight        # same as: python benchmarks/bench_flight.py
    lere bench all
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

BENCHMARKS = ("flight", "radio", "env", "marl")


def _benchmark_dir() -> Path:
    here = Path(__file__).resolve()
    for candidate in (Path.cwd() / "benchmarks", here.parents[3] / "benchmarks"):
        if (candidate / "bench_flight.py").is_file():
            return candidate
    raise FileNotFoundError("benchmarks/ not found: run `lere bench` from a source checkout of LERE")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=(*BENCHMARKS, "all"), help="which hot path to benchmark")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (for a smoke check)")


def run(args: argparse.Namespace) -> int:
    folder = _benchmark_dir()
    names = BENCHMARKS if args.name == "all" else (args.name,)
    for name in names:
        script = folder / f"bench_{name}.py"
        saved = sys.argv
        sys.argv = [str(script), *(["--quick"] if args.quick else [])]
        try:
            runpy.run_path(str(script), run_name="__main__")
        except SystemExit as exc:  # a script ending in sys.exit(main()) must not end the others
            if exc.code not in (None, 0):
                return int(exc.code) if isinstance(exc.code, int) else 1
        finally:
            sys.argv = saved
    return 0
