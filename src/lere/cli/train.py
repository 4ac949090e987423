"""Train MADDPG with a reward under IM or FM execution; writes a run directory.

Examples::

    lere train --reward lere_opt --motion fm --episodes 300 --seed 0 --out runs/lere_fm
    lere train --reward-file my_reward.py --motion im --preset quick --out runs/mine_im
    lere train --preset smoke --out /tmp/smoke            # a few short episodes (CI)
    lere train --resume runs/lere_fm                      # continue a killed run from its checkpoint
    lere train --resume runs/lere_fm --episodes 500       # ... or extend it
    lere train --num-envs 4 --out runs/lere_fm4           # four training episodes per batched env step

The run directory holds config.toml (the resolved config), run.json, reward.py, metrics.csv /
metrics.jsonl (per episode: S_ep, PER_ep, return, steps/s, reward-component mean/var across agents,
losses), evaluations.jsonl (fixed test seeds), checkpoint.pt, learning_curve.png and TensorBoard
events in tb/ when the tensorboard package is installed. An existing run is never replaced unless
--force is given. run.json's status is running, complete, stopped, interrupted (Ctrl-C: exit 130,
resume with --resume) or failed (with the error; e.g. a reward step that overran its time limit).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from lere.cli import (EXIT_INTERRUPTED, UsageError, add_common_arguments, add_layout_arguments, at_least,
                      check_device, configured, seed_of)
from lere.config import FLIGHT_PROFILES
from lere.presets import PRESET_NAMES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common_arguments(parser, out_help="the run directory to write (required unless --resume)")
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--reward", default=None, help="named reward (e.g. lere_opt, human, eureka); default lere_opt")
    src.add_argument("--reward-file", metavar="FILE.py", default=None, help="reward code file to train with")
    parser.add_argument("--motion", choices=("fm", "im"), default=None, help="execution model (default fm)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="training episodes (default: the preset's, else maddpg.episodes)")
    parser.add_argument("--preset", choices=PRESET_NAMES, default=None,
                        help="budget preset applied on top of --config")
    parser.add_argument("--resume", metavar="RUN", default=None,
                        help="continue the run in RUN from its last checkpoint (uses its stored config)")
    parser.add_argument("--flight-profile", choices=tuple(FLIGHT_PROFILES), default=None,
                        help="flight-controller profile (default: the config's, else paper)")
    add_layout_arguments(parser)
    parser.add_argument("--force", action="store_true", help="replace an existing run in --out")
    parser.add_argument("--device", default="cpu", help="torch device: cpu or cuda (default cpu)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads (default 1: two jobs in parallel beat two threads)")
    parser.add_argument("--num-envs", type=int, default=None, metavar="E",
                        help="training episodes stepped together in one batched env (maddpg.num_envs; default 1)")


def _reward_file(name: str) -> object:
    """The screened reward of ``--reward-file``, every failure named with the file."""
    from lere.rewards import RewardRejected, load_reward

    path = Path(name)
    if path.is_dir():
        raise UsageError(f"--reward-file {name!r} is a directory; give a reward code file (.py)")
    if not path.is_file():
        raise UsageError(f"--reward-file {name!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"--reward-file {name!r} is not UTF-8 text (byte {exc.start}); a reward file is Python "
                         "source code") from None
    if not text.strip():
        raise UsageError(f"--reward-file {name!r} is empty; it must define WEIGHTS, global_terms(ctx) and "
                         "local_terms(ctx)")
    try:
        return load_reward(text, name=path.stem)  # the run, its messages and evolution reports name it so
    except RewardRejected as exc:
        raise UsageError(f"--reward-file {name!r}: {exc}") from None


def _check_out(out: Path, force: bool) -> None:
    """The trainer's own refusal speaks of ``force=True``; say it in flags."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not (out / "run.json").is_file():
            raise UsageError(f"--out {str(out)!r} is not empty and holds no LERE run; choose another --out "
                             "(--force replaces only LERE runs)")
        if not force:
            raise UsageError(f"--out {str(out)!r} already holds a run: add --force to replace it, or "
                             f"continue it with `lere train --resume {out}`")


def _interrupted(run_dir: Path) -> int:
    meta = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    print(f"lere train: interrupted in episode {meta.get('interrupted_in', '?')} (the checkpoint holds "
          f"{meta.get('episodes_done', 0)} episode(s)); resume with `lere train --resume {run_dir}`",
          file=sys.stderr)
    return EXIT_INTERRUPTED


def run(args: argparse.Namespace) -> int:
    from lere.marl import apply_preset, train

    at_least("--episodes", args.episodes)
    at_least("--threads", args.threads)
    at_least("--num-envs", args.num_envs)
    check_device(args.device)
    if args.resume is not None:
        given = [flag for flag, value in (("--config", args.config), ("--preset", args.preset),
                                          ("--reward", args.reward), ("--reward-file", args.reward_file),
                                          ("--force", args.force), ("--flight-profile", args.flight_profile),
                                          ("--ue-layout", args.ue_layout),
                                          ("--layout-seed", args.layout_seed is not None),
                                          ("--num-envs", args.num_envs is not None),
                                          ("--seed", args.seed is not None), ("--out", args.out)) if value]
        if given:
            raise UsageError(f"--resume RUN continues the stored run with its own config, reward and seed: drop "
                             f"{', '.join(given)}")
        run_dir = Path(args.resume)
        meta_path = run_dir / "run.json"
        if not meta_path.is_file():
            raise UsageError(f"--resume {args.resume!r}: not a LERE run directory (no run.json)")
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        if args.motion is not None and args.motion != meta["motion"]:
            raise UsageError(f"--motion {args.motion} differs from the run's motion {meta['motion']}")
        done = int(meta.get("episodes_done", 0))
        if meta.get("status") == "complete" and (args.episodes is None or args.episodes <= done):
            print(f"lere train: {run_dir} is already complete ({done} episodes); nothing to do. Train it longer "
                  f"with `lere train --resume {run_dir} --episodes N` (N > {done})")
            return 0
        try:
            result = train(None, None, motion=meta["motion"], episodes=args.episodes, seed=int(meta["seed"]),
                           out=run_dir, resume=True, progress=not args.no_progress, device=args.device,
                           threads=args.threads)
        except KeyboardInterrupt:
            return _interrupted(run_dir)
    else:
        if args.out is None:
            raise UsageError("--out DIR is required (the run directory to write)")
        _check_out(Path(args.out), args.force)
        config = configured(args)
        episodes = args.episodes  # None: the config's maddpg.episodes (a preset's)
        if args.preset is not None:
            config = apply_preset(config, args.preset)
        if args.num_envs is not None:
            config = dataclasses.replace(config, maddpg=dataclasses.replace(config.maddpg, num_envs=args.num_envs))
        if args.reward is not None:
            from lere.rewards import NAMED_REWARDS

            if args.reward not in NAMED_REWARDS:
                raise UsageError(f"--reward {args.reward!r} is not a named reward; valid: {sorted(NAMED_REWARDS)} "
                                 "(or give your own with --reward-file FILE.py)")
        reward = _reward_file(args.reward_file) if args.reward_file is not None else args.reward or "lere_opt"
        try:
            result = train(config, reward, motion=args.motion or "fm", episodes=episodes, seed=seed_of(args),
                           out=args.out, force=args.force, progress=not args.no_progress, device=args.device,
                           threads=args.threads)
        except KeyboardInterrupt:
            if not (Path(args.out) / "run.json").is_file():  # stopped before the run directory existed
                raise
            return _interrupted(Path(args.out))
    print(_summary(result))
    return 0


def _duration(seconds: float) -> str:
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes} min" if hours else f"{minutes} min {secs} s" if minutes else f"{secs} s"


def _summary(result) -> str:
    """What a person reads when a training ends; the full record stays in the run's run.json / metrics.csv."""
    lines = [f"train {result.reward_name} ({result.motion.upper()}), seed {result.seed}: "
             f"{'stopped early' if result.stopped_early else 'complete'}, {len(result.history)} episodes "
             f"({result.env_steps} env steps), {_duration(result.wall_time)} wall in this call"]
    if result.history:
        last = result.history[-1]
        lines.append(f"  last training episode: S_ep {last['S_ep']:.3f} bit/s/Hz, PER_ep {last['PER_ep']:.4f}")
    if result.evaluations:
        ev = result.evaluations[-1]
        ci = ev.get("S_ep_ci95")
        ci_text = f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else ""
        lines.append(f"  test seeds at episode {ev['episode']}: S_ep {ev['S_ep_mean']:.3f}{ci_text} bit/s/Hz, "
                     f"PER_ep {ev['PER_ep_mean']:.4f}")
    if result.run_dir is not None:
        lines.append(f"  run: {result.run_dir} (run.json, metrics.csv, learning_curve.png, checkpoint.pt)")
    return "\n".join(lines)
