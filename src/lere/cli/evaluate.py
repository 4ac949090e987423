"""Evaluate a trained run or a baseline policy on fixed test seeds: S_ep and PER_ep (mean, 95 % CI).

Examples::

    lere evaluate runs/lere_fm --episodes 10                 # matched (FM) and mismatched (IM) tests
    lere evaluate runs/lere_im --motion fm --episodes 10     # IM-trained policy under FM execution
    lere evaluate --policy kmeans-ppa --motion fm --episodes 10 --out results/kmeans
    lere evaluate --policy lloyd-ppa --motion fm --episodes 10 --out results/lloyd   # decentralized Lloyd rule
    lere evaluate --policy random --antennas 8 --out results/random_N8

Test episode i uses env seed test_seed + i (default 10000, 10001, ...): every policy and both
execution models see the same UE layouts and initial states. Writes results_N<n>.json and a 3D
trajectory figure (targets vs realized, UEs on the ground; the first four test episodes) per motion
into --out (default RUN/eval; required with --policy). An --out that holds an earlier evaluation is
refused unless --force, which replaces it: the earlier results_*.json and trajectory_*.png that this
evaluation did not rewrite are removed after it succeeded (so no plot outlives its results). A run
is re-evaluated only at the antenna number N it was trained at (train per N).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from lere.cli import UsageError

_RESULT_FILES = ("results_N*.json", "trajectory_*_N*.png")
BASELINES = ("kmeans-ppa", "lloyd-ppa", "random", "hover")
"""the names of lere.baselines.POLICIES (a test holds them equal), spelled here so that --help imports no numba"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from lere.cli import add_common_arguments, add_layout_arguments
    from lere.config import FLIGHT_PROFILES

    parser.add_argument("run", nargs="?", default=None, metavar="RUN", help="a run directory written by lere train")
    parser.add_argument("--policy", default=None, choices=BASELINES,
                        help=f"a baseline instead of a run: {', '.join(BASELINES)}")
    add_common_arguments(parser, out_help="output directory (default RUN/eval; required with --policy)")
    parser.add_argument("--motion", choices=("fm", "im"), default=None,
                        help="execution model of the test (default: both, matched and mismatched)")
    parser.add_argument("--episodes", type=int, default=10, help="test episodes (default 10)")
    parser.add_argument("--test-seed", type=int, default=10_000, help="first test seed (default 10000)")
    parser.add_argument("--antennas", type=int, default=None,
                        help="N antennas per UAV (a run: must equal its trained N; a baseline: any N)")
    parser.add_argument("--realizations", type=int, default=None,
                        help="Monte Carlo realizations per slot (default scenario.radio.eval_realizations, 1000)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile of a baseline's test (default: the config's, else paper; "
                             "a run keeps the profile it was trained with)")
    add_layout_arguments(parser)
    parser.add_argument("--force", action="store_true", help="replace an earlier evaluation in --out")
    parser.add_argument("--device", default="cpu", help="torch device of a run's policy: cpu or cuda (default cpu)")


def _earlier(out: Path, force: bool) -> list[Path]:
    """The files of an earlier evaluation in ``out``; refused unless ``force``."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} exists and is not a directory")
    earlier = sorted(p for pattern in _RESULT_FILES for p in out.glob(pattern)) if out.is_dir() else []
    if earlier and not force:
        more = f" and {len(earlier) - 1} more" if len(earlier) > 1 else ""
        raise UsageError(f"--out {str(out)!r} already holds an evaluation ({earlier[0].name}{more}): choose "
                         "another --out, or add --force to replace it")
    return earlier


def _episodes(n: int) -> str:
    return f"{n} episode" if n == 1 else f"{n} episodes"


def _checked_radio(args: argparse.Namespace, config) -> None:
    """``--antennas`` and ``--realizations`` against the radio config's ranges (and a run's trained N), before
    any episode runs; a range error names the flag (lere.cli.FLAG_FIELDS)."""
    radio = config.scenario.radio
    if args.run is not None and args.antennas is not None and args.antennas != radio.n_antennas:
        raise UsageError(f"--antennas {args.antennas}: the policy in {args.run!r} was trained at N = "
                         f"{radio.n_antennas}; it is re-evaluated only at that N (train one policy per N)")
    changes = {key: value for key, value in (("n_antennas", args.antennas), ("eval_realizations", args.realizations))
               if value is not None}
    dataclasses.replace(radio, **changes)


def run(args: argparse.Namespace) -> int:
    from lere.cli import check_device, configured, seed_of
    from lere.config import load_config
    from lere.marl.assess import assess

    if (args.run is None) == (args.policy is None):
        raise UsageError("give a RUN directory or --policy NAME (exactly one)")
    if args.episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {args.episodes}")
    if args.test_seed < 0:
        raise UsageError(f"--test-seed must be >= 0, got {args.test_seed}")
    scenario_flags = (args.config, args.flight_profile, args.ue_layout, args.layout_seed)
    if args.run is not None and any(flag is not None for flag in scenario_flags):
        raise UsageError("--config / --flight-profile / --ue-layout / --layout-seed: a run is evaluated with its own "
                         "stored config.toml (a fixed-layout run on its own layout)")
    if args.policy is not None and args.out is None:
        raise UsageError("--out DIR is required with --policy (a baseline has no run directory)")
    check_device(args.device)
    if args.run is not None and not (Path(args.run) / "run.json").is_file():
        raise UsageError(f"RUN {args.run!r} is not a run directory written by lere train (no run.json)")
    config = configured(args) if args.policy is not None else None
    _checked_radio(args, config if config is not None else load_config(Path(args.run) / "config.toml"))
    out = Path(args.out) if args.out is not None else Path(args.run) / "eval"
    earlier = _earlier(out, args.force)
    motions = (args.motion,) if args.motion else ("fm", "im")
    summary = assess(run_dir=args.run, policy=args.policy, config=config, motions=motions, episodes=args.episodes,
                     test_seed=args.test_seed, policy_seed=seed_of(args), antennas=args.antennas,
                     realizations=args.realizations, out=out, progress=not args.no_progress, device=args.device)
    n = summary["n_antennas"]
    written = {f"results_N{n}.json", *(f"trajectory_{m}_N{n}.png" for m in motions)}
    for path in earlier:
        if path.name not in written:
            path.unlink()
    for motion, res in summary["results"].items():
        ci = res["S_ep_ci95"]
        ci_text = f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "n/a (one episode)"
        tag = ""
        if "matched" in summary:
            tag = " (matched)" if motion == summary["matched"] else " (mismatched)"
        print(f"{res['policy']} {motion.upper()}{tag}: S_ep = {res['S_ep_mean']:.3f} bit/s/Hz, 95% CI {ci_text}; "
              f"PER_ep = {res['PER_ep_mean']:.4f}  ({_episodes(res['episodes'])}, N = {summary['n_antennas']})")
    print(f"results: {out / f'results_N{n}.json'} and trajectory plots in {out}")
    return 0
