"""Train MADDPG with a reward under IM or FM execution; writes a run directory.

Examples::

    lere train --reward lere_opt --motion fm --episodes 300 --seed 0 --out runs/lere_fm
    lere train --reward-file my_reward.py --motion im --preset quick --out runs/mine_im
    lere train --preset smoke --out /tmp/smoke            # a few short episodes (CI)
    lere train --resume runs/lere_fm                      # continue a killed run from its checkpoint
    lere train --resume runs/lere_fm --episodes 500       # ... or extend it

The run directory holds config.toml (the resolved config), run.json, reward.py, metrics.csv /
metrics.jsonl (per episode: S_ep, PER_ep, return, steps/s, reward-component mean/var across agents,
losses), evaluations.jsonl (fixed test seeds), checkpoint.pt, learning_curve.png and TensorBoard
events in tb/ when the tensorboard package is installed. An existing run is never replaced unless
--force is given.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lere.cli import add_common_arguments
from lere.config import FLIGHT_PROFILES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser)
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--reward", default=None, help="named reward (e.g. lere_opt, human, eureka); default lere_opt")
    src.add_argument("--reward-file", metavar="FILE.py", default=None, help="reward code file to train with")
    parser.add_argument("--motion", choices=("fm", "im"), default=None, help="execution model (default fm)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="training episodes (default: the preset's, else maddpg.episodes)")
    parser.add_argument("--preset", choices=("smoke", "quick", "paper"), default=None,
                        help="budget preset applied on top of --config")
    parser.add_argument("--resume", metavar="RUN", default=None,
                        help="continue the run in RUN from its last checkpoint (uses its stored config)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile (default: the config's, else paper)")
    parser.add_argument("--force", action="store_true", help="replace an existing run in --out")
    parser.add_argument("--device", default="cpu", help="torch device: cpu or cuda (default cpu)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads (default 1: two jobs in parallel beat two threads)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from lere.config import apply_flight_profile, load_config
    from lere.marl import apply_preset, train

    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.resume is not None:
        if args.config or args.preset or args.reward or args.reward_file or args.force or args.flight_profile:
            raise ValueError("--resume RUN continues the stored run: do not combine it with --config, --preset, "
                             "--reward, --reward-file, --flight-profile or --force")
        run_dir = Path(args.resume)
        meta_path = run_dir / "run.json"
        if not meta_path.is_file():
            raise FileNotFoundError(f"--resume {args.resume!r}: not a LERE run directory (no run.json)")
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        if args.motion is not None and args.motion != meta["motion"]:
            raise ValueError(f"--motion {args.motion} differs from the run's motion {meta['motion']}")
        result = train(None, None, motion=meta["motion"], episodes=args.episodes, seed=int(meta["seed"]),
                       out=run_dir, resume=True, progress=not args.no_progress, device=args.device,
                       threads=args.threads)
    else:
        if args.out is None:
            raise ValueError("--out DIR is required (the run directory to write)")
        config = apply_flight_profile(load_config(args.config), args.flight_profile)
        episodes = args.episodes
        if args.preset is not None:
            config, preset_episodes = apply_preset(config, args.preset)
            episodes = preset_episodes if episodes is None else episodes
        if args.reward_file is not None:
            path = Path(args.reward_file)
            if not path.is_file():
                raise FileNotFoundError(f"--reward-file {args.reward_file!r} does not exist")
            reward = path.read_text(encoding="utf-8")
        else:
            reward = args.reward or "lere_opt"
        result = train(config, reward, motion=args.motion or "fm", episodes=episodes, seed=args.seed,
                       out=args.out, force=args.force, progress=not args.no_progress, device=args.device,
                       threads=args.threads)
    last = result.history[-1] if result.history else {}
    print(json.dumps({"run_dir": str(result.run_dir), "episodes": len(result.history),
                      "env_steps": result.env_steps, "wall_time_s": round(result.wall_time, 1),
                      "S_ep": last.get("S_ep"), "PER_ep": last.get("PER_ep"),
                      "eval": result.evaluations[-1] if result.evaluations else None}, indent=2))
    return 0

