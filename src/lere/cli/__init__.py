"""The ``lere`` command: thin argument parsing over plain functions that tests and notebooks use too.

Each subcommand lives in its own module of this package and provides ``add_arguments(parser)``
and ``run(args) -> int``; its module docstring is the help text (with an example). Every
subcommand accepts ``--config FILE.toml`` (the source of truth; flags override it), ``--out DIR``,
``--seed`` and ``--no-progress``.

Exit codes: 0 success, 1 a run that finished without a result (failed or incomplete), 2 bad input
(the message names the flag), 130 interrupted (Ctrl-C; the message says how to resume).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from pathlib import Path

from lere import __version__
from lere.config import ConfigError, LereConfig
from lere.interrupts import caused_by_ctrl_c

__all__ = ["main", "COMMANDS", "EXIT_INTERRUPTED"]

EXIT_INTERRUPTED = 130
"""exit status after Ctrl-C: 128 + SIGINT, what a shell reports for a process killed by it"""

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


def add_common_arguments(parser: argparse.ArgumentParser, *, out_required: bool = False,
                         out_help: str = "output directory", config_help: str | None = None,
                         seed_help: str = "random seed (default 0)") -> None:
    """The flags every subcommand shares. ``--seed`` defaults to None so that a command can tell a
    given seed from the default (``--resume`` rejects one); :func:`seed_of` reads it."""
    parser.add_argument("--config", metavar="FILE.toml", default=None,
                        help=config_help or "TOML configuration (sections scenario, scenario.flight, scenario.radio, "
                                            "maddpg, evolution); flags override it")
    parser.add_argument("--out", metavar="DIR", default=None, required=out_required, help=out_help)
    parser.add_argument("--seed", type=int, default=None, help=seed_help)
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def add_layout_arguments(parser: argparse.ArgumentParser) -> None:
    """``--ue-layout`` and ``--layout-seed`` (ScenarioConfig.ue_layout / layout_seed; docs/design.md "User layout")."""
    parser.add_argument("--ue-layout", choices=("episode", "fixed"), default=None,
                        help="user layout: a new one every episode, or one fixed layout for training and testing "
                             "(default: the config's, else episode)")
    parser.add_argument("--layout-seed", type=int, default=None, metavar="N",
                        help="seed of the fixed layout (default: the config's, else 0)")


def add_designer_arguments(parser: argparse.ArgumentParser) -> None:
    """``--designer``, ``--base-url`` and ``--model`` (EvolutionConfig.designer / base_url / model); read them
    with :func:`designer_changes`."""
    from lere.config import EvolutionConfig

    d = EvolutionConfig()
    parser.add_argument("--designer", choices=("offline", "openai"), default=None,
                        help="who writes reward code (offline: deterministic rules, not an LLM; default: "
                             f"evolution.designer, {d.designer}; openai when --base-url is given)")
    parser.add_argument("--base-url", default=None,
                        help="OpenAI-compatible endpoint (key from OPENAI_API_KEY; default: the SDK's)")
    parser.add_argument("--model", default=None, help=f"chat model name (default: evolution.model, {d.model})")


def designer_changes(args: argparse.Namespace) -> dict[str, str]:
    """The EvolutionConfig fields the designer flags set; ``--base-url`` alone means the openai designer."""
    changes = {key: getattr(args, key) for key in ("designer", "base_url", "model") if getattr(args, key) is not None}
    if args.base_url and "designer" not in changes:
        changes["designer"] = "openai"
    return changes


def configured(args: argparse.Namespace) -> LereConfig:
    """``--config`` with the scenario flags (``--flight-profile``, ``--ue-layout``, ``--layout-seed``) applied."""
    from lere.config import apply_flight_profile, apply_ue_layout, load_config

    config = apply_flight_profile(load_config(args.config), getattr(args, "flight_profile", None))
    return apply_ue_layout(config, getattr(args, "ue_layout", None), getattr(args, "layout_seed", None))


def seed_of(args: argparse.Namespace) -> int:
    """The ``--seed`` given, else 0; a negative seed is a flag error."""
    if args.seed is None:
        return 0
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    return args.seed


def check_device(device: str) -> str:
    """``--device`` checked in command-line words (the API's own check speaks of ``device=``)."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"--device must be cpu, cuda or cuda:INDEX, got {device!r}") from None
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"--device must be cpu, cuda or cuda:INDEX, got {device!r}")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {device}: no CUDA GPU is available here; use --device cpu")
    return device


def check_free_out(out: Path, what: str, force: bool) -> None:
    """Refuse an ``--out`` that already holds files unless ``--force`` (then they are replaced one by one,
    never the whole folder: it may be a training run's)."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {str(out)!r} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise FileExistsError(f"--out {str(out)!r} already holds files; {what} would overwrite them: choose "
                              "another --out, or add --force to write over them")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full parser, or (``only``) one with just that subcommand's module imported."""
    parser = argparse.ArgumentParser(
        prog="lere",
        description="LERE: flight-executable multi-UAV deployment for cell-free massive MIMO with "
                    "LLM-evolved hybrid rewards.",
        epilog="Run `lere COMMAND --help` for a command's flags and examples.")
    parser.add_argument("--version", action="version", version=f"lere {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        if only is not None and name != only:
            continue
        module = importlib.import_module(module_name)
        doc = (module.__doc__ or "").strip()
        # argparse %-formats help strings (for %(default)s); a literal '%' in a docstring must be doubled
        summary = (doc.splitlines()[0] if doc else name).replace("%", "%%")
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
    except (ConfigError, FileNotFoundError, FileExistsError, IsADirectoryError, ValueError) as exc:
        print(f"lere {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, SystemError) as exc:  # a command with something to resume says how in its own run()
        if not caused_by_ctrl_c(exc):  # a Ctrl-C inside a compiled call arrives as a SystemError (lere.interrupts)
            raise
        print(f"lere {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
