"""The ``lere`` command: thin argument parsing over plain functions that tests and notebooks use too.

Each subcommand lives in its own module of this package and provides ``add_arguments(parser)``
and ``run(args) -> int``; its module docstring is the help text (with an example), its first paragraph
the one-line summary. Every subcommand accepts ``--out DIR``, ``--no-progress`` (``-q``/``--quiet``) and
``-v``/``--verbose``; every one that computes something of its own also ``--config FILE.toml`` (the source
of truth; flags override it) and ``--seed`` (``bench`` times fixed cases and takes neither). ``--out`` follows
one rule: a command that starts a new result folder requires it; one that reads or continues a RUN writes
into it (``evaluate RUN``: ``RUN/eval``; ``--resume RUN``); ``bench`` prints unless given one.

Exit codes: 0 success, 1 a run that finished without a result (failed or incomplete) or a bug (with the
traceback and a line saying so), 2 bad input (the message names the flag, or the TOML key), 130 interrupted
(Ctrl-C; the message says how to resume). Input is checked before any work starts.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from lere import __version__
from lere.config import ConfigError, LereConfig
from lere.interrupts import caused_by_ctrl_c
from lere.io import FolderInUse, NotARunFolder

__all__ = ["main", "COMMANDS", "EXIT_INTERRUPTED", "EXIT_BAD_INPUT", "UsageError"]

EXIT_BAD_INPUT = 2
"""exit status of input the command refused (argparse's own for a bad flag)"""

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


class UsageError(ValueError):
    """Input the command refuses (a flag, a file or a folder it names); ``lere`` exits 2 with the message."""


# config field -> (argparse dest, flag) of the flags that set it, so that a range error names what the user typed
FLAG_FIELDS: dict[str, tuple[str, str]] = {
    "RadioParams.n_antennas": ("antennas", "--antennas"),
    "RadioParams.eval_realizations": ("realizations", "--realizations"),
    "ScenarioConfig.layout_seed": ("layout_seed", "--layout-seed"),
    "MaddpgConfig.num_envs": ("num_envs", "--num-envs"),
    "EvolutionConfig.workers": ("workers", "--workers"),
    "EvolutionConfig.iterations": ("iterations", "--iterations"),
    "EvolutionConfig.eureka_iterations": ("iterations", "--iterations"),
    "EvolutionConfig.candidates": ("candidates", "--candidates"),
    "EvolutionConfig.eureka_candidates": ("candidates", "--candidates"),
    "EvolutionConfig.train_episodes": ("train_episodes", "--train-episodes"),
}


def add_common_arguments(parser: argparse.ArgumentParser, *, out_required: bool = False,
                         out_help: str = "output directory", computes: bool = True,
                         seed_help: str = "random seed (default 0)") -> None:
    """The flags every subcommand shares (``--config`` and ``--seed`` where it ``computes`` something of its
    own). ``--seed`` defaults to None so that a command can tell a given seed from the default (``--resume``
    rejects one); :func:`seed_of` reads it."""
    if computes:
        parser.add_argument("--config", metavar="FILE.toml", default=None,
                            help="TOML configuration (sections scenario, scenario.flight, scenario.radio, maddpg, "
                                 "evolution); flags override it")
    parser.add_argument("--out", metavar="DIR", default=None, required=out_required, help=out_help)
    if computes:
        parser.add_argument("--seed", type=int, default=None, help=seed_help)
    parser.add_argument("--no-progress", "-q", "--quiet", dest="no_progress", action="store_true",
                        help="no progress bars")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="show lere's log messages (-v: INFO, -vv: DEBUG; default: warnings only)")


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
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    return args.seed


def at_least(flag: str, value: int | None, low: int = 1) -> None:
    """Refuse a count flag below ``low`` (None: not given)."""
    if value is not None and value < low:
        raise UsageError(f"{flag} must be >= {low}, got {value}")


def check_backend_and_key(config: LereConfig, backend: str | None = None) -> None:
    """The training backend's extra and the LLM designer's API key, checked before any work (the library's own
    checks would fire mid-run, and their ValueError is no flag error to the CLI)."""
    from lere.jobs import check_backend

    try:
        check_backend(backend or config.evolution.backend)
        if config.evolution.designer == "openai":
            from lere.evolution.designers import openai_api_key

            openai_api_key(config.evolution)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if config.evolution.designer == "openai" and importlib.util.find_spec("openai") is None:
        raise UsageError("--designer openai needs the openai SDK: pip install -e '.[llm]'")


def check_device(device: str) -> str:
    """``--device`` checked in command-line words (the API's own check speaks of ``device=``)."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise UsageError(f"--device must be cpu, cuda or cuda:INDEX, got {device!r}") from None
    if dev.type not in ("cpu", "cuda"):
        raise UsageError(f"--device must be cpu, cuda or cuda:INDEX, got {device!r}")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise UsageError(f"--device {device}: no CUDA GPU is available here; use --device cpu")
    return device


def check_free_out(out: Path, what: str, force: bool) -> None:
    """Refuse an ``--out`` that already holds files unless ``--force`` (then they are replaced one by one,
    never the whole folder: it may be a training run's)."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise UsageError(f"--out {str(out)!r} already holds files; {what} would overwrite them: choose "
                         "another --out, or add --force to write over them")


def _summary(doc: str, name: str) -> str:
    """A command's one-line summary: its docstring's first paragraph (which may wrap), whole."""
    first = " ".join(doc.split("\n\n")[0].split()) if doc else name
    return first.replace("%", "%%")  # argparse %-formats help strings (for %(default)s): a literal '%' is doubled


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
        p = sub.add_parser(name, help=_summary(doc, name), description=doc,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_module=module, _parser=p)
    return parser


def _flag_words(exc: ConfigError, args: argparse.Namespace) -> ConfigError:
    """A field's range error told of the flag that set it, when the user gave that flag."""
    dest, flag = FLAG_FIELDS.get(exc.field or "", (None, None))
    if dest is None or getattr(args, dest, None) is None:
        return exc
    return exc.named(flag, str(exc.value))


def _bad_input(exc: BaseException) -> bool:
    """Whether ``exc`` refuses the user's input (exit 2) rather than reports a bug (exit 1)."""
    if isinstance(exc, (ConfigError, UsageError, FolderInUse, NotARunFolder)):
        return True
    # a reward file the user wrote that screening rejects, or that misbehaves in training, is their input too;
    # looked up only when loaded: without lere.rewards imported, neither can have been raised
    screening, hybrid = sys.modules.get("lere.rewards.screening"), sys.modules.get("lere.rewards.hybrid")
    return ((screening is not None and isinstance(exc, screening.RewardRejected))
            or (hybrid is not None and isinstance(exc, hybrid.RewardEvaluationError)))


def _set_up_logging(verbose: int) -> None:
    """``-v``: lere's INFO messages on stderr, ``-vv`` DEBUG; without it Python's last-resort handler shows
    warnings only."""
    if verbose <= 0:
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    log = logging.getLogger("lere")
    log.addHandler(handler)
    log.setLevel(logging.INFO if verbose == 1 else logging.DEBUG)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lere`` console script; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the top-level parser would print its own usage; the command's says which flags it has
        (getattr(args, "_parser", None) or parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    # The command only writes files: plots render off-screen, in its worker processes too (which inherit the
    # environment). Library code never picks a backend, so a notebook keeps its own.
    os.environ["MPLBACKEND"] = "Agg"
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    _set_up_logging(args.verbose)
    try:
        return int(args._module.run(args) or 0)
    except (KeyboardInterrupt, SystemError) as exc:  # a command with something to resume says how in its own run()
        if not caused_by_ctrl_c(exc):  # a Ctrl-C inside a compiled call arrives as a SystemError (lere.interrupts)
            return _bug(args.command, exc)
        print(f"lere {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if not _bad_input(exc):
            return _bug(args.command, exc)
        if isinstance(exc, ConfigError):
            exc = _flag_words(exc, args)
        print(f"lere {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _bug(command: str, exc: BaseException) -> int:
    """An error that is not the user's input: the traceback, and a line saying it is a bug."""
    traceback.print_exception(exc, file=sys.stderr)
    print(f"lere {command}: internal error ({type(exc).__name__}): this is a bug, please report it with the "
          f"traceback above and the command line (lere {__version__})", file=sys.stderr)
    return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
