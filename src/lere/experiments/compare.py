"""Trained runs and baselines on the same held-out test layouts: S_ep, PER_ep, stacking, paired differences.

The learner claims of the README come from here. Every policy is tested under the same execution
model on the same test seeds (UE layout, initial UAV states and radio draws of each seed), so the
difference between two policies on one seed is a paired sample. Runs that share a ``label`` are
training seeds of one variant: their per-seed S_ep are averaged per layout before the paired
difference against the reference is taken (95 % Student-t interval over layouts), and the spread over
training seeds is reported beside it.

    python -m lere.experiments.compare --run default=runs/s0 --run default=runs/s1 --run default=runs/s2 \\
        --baseline kmeans-ppa --baseline lloyd-ppa --motion fm --test-seed 20000 --episodes 20 --out cmp

writes ``comparison.json`` (rows and per-layout S_ep), ``per_layout.csv``, ``comparison.md`` and ``comparison.png``.
"""

from __future__ import annotations

import argparse
import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lere.io import atomic_write_json, atomic_write_text
from lere.marl.evaluation import EvalResult, evaluate, t_interval

__all__ = ["compare", "paired_difference", "markdown", "plot", "main"]


def paired_difference(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """Mean of a - b over paired samples with its 95 % t-interval (null with fewer than two pairs)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"paired samples must be two equal-length 1-D sequences, got {a.shape} and {b.shape}")
    lo, hi = t_interval(a - b)
    return {"mean": float(np.mean(a - b)), "ci95": None if np.isnan(lo) else [lo, hi], "pairs": int(a.size)}


def _evaluate_runs(runs: Sequence[str | Path], motion: str, seeds: Sequence[int],
                   realizations: int | None) -> list[EvalResult]:
    from lere.marl import load_run

    results = []
    for run in runs:
        config, agent, meta = load_run(run)
        results.append(evaluate(agent.policy(name=str(run)), config.scenario, motion=motion, seeds=seeds,
                                realizations=realizations))
    return results


def compare(runs: Mapping[str, Sequence[str | Path]], baselines: Sequence[str], scenario: Any, motion: str = "fm",
            seeds: Sequence[int] = tuple(range(20_000, 20_020)), reference: str = "kmeans-ppa",
            realizations: int | None = None) -> dict[str, Any]:
    """Evaluate each variant (label -> run directories, one per training seed) and each baseline on
    ``seeds``; rows with S_ep, PER_ep, stacking and the paired difference against ``reference``.

    ``scenario`` is the ScenarioConfig of the baselines; every run is evaluated with its own stored one.
    """
    from lere.baselines import make_policy

    per_layout: dict[str, np.ndarray] = {}
    per_layout_per: dict[str, np.ndarray] = {}
    rows: list[dict[str, Any]] = []
    for name in baselines:
        res = evaluate(make_policy(name), scenario, motion=motion, seeds=seeds, realizations=realizations)
        per_layout[name], per_layout_per[name] = res.S_ep, res.PER_ep
        rows.append({"policy": name, "training_seeds": 0, "S_ep": res.S_ep_mean, "S_ep_ci95": list(res.S_ep_ci),
                     "PER_ep": res.PER_ep_mean, "PER_ep_ci95": list(res.PER_ep_ci),
                     "stacked_fraction": res.summary()["stacked_fraction"],
                     "closest_pair_median": res.summary()["closest_pair_median"], "per_seed_S_ep": None})
    for label, dirs in runs.items():
        results = _evaluate_runs(dirs, motion, seeds, realizations)
        s = np.stack([r.S_ep for r in results])                         # (training seeds, layouts)
        closest = np.concatenate([r.closest_pair for r in results])
        per_layout[label] = s.mean(axis=0)
        per_layout_per[label] = np.stack([r.PER_ep for r in results]).mean(axis=0)
        seed_means = s.mean(axis=1)
        rows.append({"policy": label, "training_seeds": len(results), "S_ep": float(s.mean()),
                     "S_ep_ci95": list(t_interval(per_layout[label])),
                     "PER_ep": float(np.mean([r.PER_ep_mean for r in results])),
                     "PER_ep_ci95": list(t_interval(per_layout_per[label])),
                     "stacked_fraction": float(np.mean(closest < 50.0)),
                     "closest_pair_median": float(np.median(closest)),
                     "per_seed_S_ep": seed_means.tolist(),
                     "seed_ci95": list(t_interval(seed_means)) if len(results) > 1 else None})
    if reference in per_layout:
        for row in rows:
            row[f"diff_vs_{reference}"] = paired_difference(per_layout[row["policy"]], per_layout[reference])
    return {"motion": motion, "seeds": [int(s) for s in seeds], "reference": reference, "rows": rows,
            "per_layout_S_ep": {k: v.tolist() for k, v in per_layout.items()},
            "per_layout_PER_ep": {k: v.tolist() for k, v in per_layout_per.items()}}


def _fmt(pair: Any, digits: int = 2) -> str:
    return "--" if pair is None or any(np.isnan(pair)) else f"[{pair[0]:.{digits}f}, {pair[1]:.{digits}f}]"


def markdown(result: Mapping[str, Any]) -> str:
    """The comparison as a markdown table."""
    ref = result["reference"]
    lines = [f"| policy | training seeds | S_ep {result['motion'].upper()} [95 % CI over layouts] | per-seed S_ep | "
             f"PER_ep [95 % CI] | stacked (< 50 m) | median closest pair [m] | paired diff vs {ref} [95 % CI] |",
             "|---|---|---|---|---|---|---|---|"]
    for row in result["rows"]:
        diff = row.get(f"diff_vs_{ref}")
        seeds = "--" if row["per_seed_S_ep"] is None else ", ".join(f"{v:.2f}" for v in row["per_seed_S_ep"])
        diff_text = "--" if diff is None else f"{diff['mean']:+.2f} {_fmt(diff['ci95'])}"
        lines.append(f"| {row['policy']} | {row['training_seeds']} | {row['S_ep']:.2f} {_fmt(row['S_ep_ci95'])} | "
                     f"{seeds} | {row['PER_ep']:.3f} {_fmt(row.get('PER_ep_ci95'), 3)} | {100 * row['stacked_fraction']:.0f} % | "
                     f"{row['closest_pair_median']:.0f} | {diff_text} |")
    return "\n".join(lines) + "\n"


def plot(result: Mapping[str, Any], path: str | Path) -> None:
    """Per-layout S_ep of every policy (layouts sorted by the reference's S_ep), written atomically as PNG."""
    import matplotlib
    import matplotlib.pyplot as plt  # the user's backend: the ``lere`` command picks Agg for itself

    from lere.io import atomic_write

    per_layout = {k: np.asarray(v) for k, v in result["per_layout_S_ep"].items()}
    ref = result["reference"]
    order = np.argsort(per_layout[ref]) if ref in per_layout else np.arange(len(result["seeds"]))
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for name, values in per_layout.items():
        ax.plot(np.arange(len(order)), values[order], marker="o", ms=4, lw=1, label=name)
    ax.set_xlabel(f"test layout (sorted by {ref} S_ep)" if ref in per_layout else "test layout")
    ax.set_ylabel(f"S_ep under {result['motion'].upper()} [bit/s/Hz]")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    atomic_write(Path(path), lambda fh: fig.savefig(fh, format="png", dpi=120))
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", action="append", default=[], metavar="LABEL=DIR",
                        help="a trained run; repeat a label for the training seeds of one variant")
    parser.add_argument("--baseline", action="append", default=[], help="a baseline policy (lere.baselines)")
    parser.add_argument("--motion", choices=("fm", "im"), default="fm")
    parser.add_argument("--test-seed", type=int, default=20_000, help="first held-out test seed (default 20000)")
    parser.add_argument("--episodes", type=int, default=20, help="test layouts (default 20)")
    parser.add_argument("--config", default=None, help="TOML config of the baselines' scenario (default: defaults)")
    parser.add_argument("--reference", default="kmeans-ppa", help="policy the paired differences are taken against")
    parser.add_argument("--out", required=True, help="directory for comparison.json, .csv and .md")
    args = parser.parse_args(argv)
    from lere.config import load_config

    runs: dict[str, list[str]] = {}
    for item in args.run:
        label, sep, path = item.partition("=")
        if not sep or not label or not path:
            raise SystemExit(f"--run must be LABEL=DIR, got {item!r}")
        runs.setdefault(label, []).append(path)
    if args.episodes < 2:
        raise SystemExit(f"--episodes must be >= 2 for an interval, got {args.episodes}")
    seeds = tuple(range(args.test_seed, args.test_seed + args.episodes))
    result = compare(runs, args.baseline, load_config(args.config).scenario, motion=args.motion, seeds=seeds,
                     reference=args.reference)
    out = Path(args.out)
    atomic_write_json(out / "comparison.json", result)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["policy", "layout_seed", "S_ep"])
    for name, values in result["per_layout_S_ep"].items():
        writer.writerows([name, s, v] for s, v in zip(seeds, values))
    atomic_write_text(out / "per_layout.csv", buf.getvalue())
    table = markdown(result)
    atomic_write_text(out / "comparison.md", table)
    plot(result, out / "comparison.png")
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
