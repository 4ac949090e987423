"""Evaluate a trained run or a baseline policy on fixed test seeds: S_ep and PER_ep (mean, 95 % CI).

Examples::

    lere evaluate runs/lere_fm --episodes 10                 # matched (FM) and mismatched (IM) tests
    lere evaluate runs/lere_im --motion fm --episodes 10     # IM-trained policy under FM execution
    lere evaluate --policy kmeans-ppa --motion fm --episodes 10 --out results/kmeans
    lere evaluate --policy random --antennas 8 --out results/random_N8

Test episode i uses env seed test_seed + i (default 10000, 10001, ...): every policy and both
execution models see the same UE layouts and initial states. Writes results_N<n>.json and a 3D
trajectory plot (targets vs realized, UEs on the ground) per motion into --out (default RUN/eval).
A run is re-evaluated only at the antenna number N it was trained at (train per N).
"""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from lere.cli import add_common_arguments
    from lere.config import FLIGHT_PROFILES

    parser.add_argument("run", nargs="?", default=None, metavar="RUN", help="a run directory written by lere train")
    parser.add_argument("--policy", default=None, help="a baseline instead of a run: kmeans-ppa, random or hover")
    add_common_arguments(parser)
    parser.add_argument("--motion", choices=("fm", "im"), default=None,
                        help="execution model of the test (default: both, matched and mismatched)")
    parser.add_argument("--episodes", type=int, default=10, help="test episodes (default 10)")
    parser.add_argument("--test-seed", type=int, default=10_000, help="first test seed (default 10000)")
    parser.add_argument("--antennas", type=int, default=None,
                        help="N antennas per UAV (a run: must equal its trained N; a baseline: any N)")
    parser.add_argument("--realizations", type=int, default=None,
                        help="Monte Carlo realizations per slot (default scenario.radio.eval_realizations)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile of a baseline's test (default: the config's, else paper; "
                             "a run keeps the profile it was trained with)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from lere.config import apply_flight_profile, load_config
    from lere.marl.assess import assess

    if (args.run is None) == (args.policy is None):
        raise ValueError("give a RUN directory or --policy NAME (exactly one)")
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.test_seed < 0:
        raise ValueError(f"--test-seed must be >= 0, got {args.test_seed}")
    if args.run is not None and (args.config is not None or args.flight_profile is not None):
        raise ValueError("--config / --flight-profile: a run is evaluated with its own stored config.toml")
    config = apply_flight_profile(load_config(args.config), args.flight_profile) if args.policy is not None else None
    motions = (args.motion,) if args.motion else ("fm", "im")
    summary = assess(run_dir=args.run, policy=args.policy, config=config, motions=motions, episodes=args.episodes,
                     test_seed=args.test_seed, policy_seed=args.seed, antennas=args.antennas,
                     realizations=args.realizations, out=args.out, progress=not args.no_progress)
    for motion, res in summary["results"].items():
        ci = res["S_ep_ci95"]
        ci_text = f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "n/a"
        tag = ""
        if "matched" in summary:
            tag = " (matched)" if motion == summary["matched"] else " (mismatched)"
        print(f"{res['policy']} {motion.upper()}{tag}: S_ep = {res['S_ep_mean']:.3f} bit/s/Hz, 95% CI {ci_text}; "
              f"PER_ep = {res['PER_ep_mean']:.4f}  ({res['episodes']} episodes, N = {summary['n_antennas']})")
    print(json.dumps({k: v for k, v in summary.items() if k != "results"}))
    return 0
