"""The ``lere`` command: thin argument parsing over plain functions that tests and notebooks use too.

Each subcommand lives in its own module of this package and provides ``add_arguments(parser)``
and ``run(args) -> int``; its module docstring is the help text (with an example). Every
subcommand accepts ``--config FILE.toml`` (the source of truth; flags override it), ``--out DIR``
and ``--seed``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from lere.config import ConfigError

__all__ = ["main", "COMMANDS"]

# subcommand -> module. Only the module of the command being run is imported, and each imports its
# heavy dependencies (torch, numba) inside ``run``, so one command never pays for another's.
COMMANDS: dict[str, str] = {
    "flight-errors": "lere.cli.flight_errors",
    "train": "lere.cli.train",
    "evaluate": "lere.cli.evaluate",
    "evolve": "lere.cli.evolve",
    "reproduce": "lere.cli.reproduce",
    "bench": "lere.cli.bench",
}


def add_common_arguments(parser: argparse.ArgumentParser, *, out_required: bool = False) -> None:
    """The flags every subcommand shares."""
    parser.add_argument("--config", metavar="FILE.toml", default=None,
                        help="TOML configuration (sections scenario, scenario.flight, scenario.radio, maddpg, "
                             "evolution); flags override it")
    parser.add_argument("--out", metavar="DIR", default=None, required=out_required,
                        help="output directory")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full parser, or (``only``) one with just that subcommand's module imported."""
    parser = argparse.ArgumentParser(
        prog="lere",
        description="LERE: flight-executable multi-UAV deployment for cell-free massive MIMO with "
                    "LLM-evolved hybrid rewards.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        if only is not None and name != only:
            continue
        module = importlib.import_module(module_name)
        doc = (module.__doc__ or "").strip()
        summary = doc.splitlines()[0] if doc else name
        p = sub.add_parser(name, help=summary, description=doc,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lere`` console script; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args._module.run(args) or 0)
    except (ConfigError, FileNotFoundError, FileExistsError, ValueError) as exc:
        print(f"lere {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
