"""Reproduce the flight-execution-error study of Section IV (the data of Fig. 4 (a)-(c)).

Writes CSV tables, PNG plots, summary.json and summary.txt (which says, for each trend the paper
states, whether this flight model shows it) to --out (required). An --out that
already holds files is refused unless --force; a training or evolution run's folder always is.
Flight parameters come from the config's [scenario.flight]; the study runs with the disturbances
off. Examples::

    lere flight-errors --preset quick --out flight-errors-quick      # < 1 min
    lere flight-errors --preset paper --config my.toml --out fe-paper --seed 3
    lere flight-errors --flight-profile px4 --out fe-px4             # PX4-like attitude loop
"""

from __future__ import annotations

import argparse

from lere.cli import UsageError, add_common_arguments, check_free_out, seed_of
from lere.config import FLIGHT_PROFILES
from lere.presets import PRESET_NAMES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, out_required=True, out_help="output directory of the study")
    parser.add_argument("--preset", default="quick", choices=PRESET_NAMES,
                        help="study size: smoke (seconds, CI), quick (< 1 min, the default), paper (many "
                             "directions per point)")
    parser.add_argument("--force", action="store_true", help="write over the files of an earlier study in --out")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile (default: the config's, else paper)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from lere.config import apply_flight_profile, load_config
    from lere.experiments.flight_errors import run_flight_error_study

    out = Path(args.out)
    if (out / "run.json").is_file():
        raise UsageError(f"--out {str(out)!r} holds a training or evolution run (run.json); the study needs "
                         "a folder of its own")
    check_free_out(out, "the study", args.force)
    params = apply_flight_profile(load_config(args.config), args.flight_profile).scenario.flight
    run_flight_error_study(params, args.preset, out, seed=seed_of(args), progress=not args.no_progress)
    print((out / "summary.txt").read_text(encoding="utf-8"), end="")
    print(f"files: {out}")
    return 0
