"""``reproduce``: run every experiment of Section VIII (or a selection) and write the report.

Each experiment's output is stored in ``<out>/experiments/<key>.json`` when it finishes; a rerun
with the same preset loads finished experiments instead of repeating them, and unfinished
training jobs and evolution runs resume from their checkpoints, so an interrupted reproduction
continues where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any
from datetime import datetime, timezone
from pathlib import Path

import tomli_w

from lere.config import LereConfig, config_to_dict, flat_config_dict, is_integer
from lere.experiments import (ablation, antennas, convergence, cross_eval, efficiency, flight_study, imfm, oracle,
                              trajectories, transfer)
from lere.experiments.claims import below_baselines_verdict, compute_claims, flight_trend_counts
from lere.experiments.core import ExperimentOutput, ReproContext
from lere.experiments.layouts import EPISODE_FOLDER, LAYOUT_FREE, READINGS, layout_folder, pool, reading_config
from lere.experiments.presets import PRESETS, ReproducePreset, get_preset
from lere.experiments.report import environment_info, write_report
from lere.io import FolderInUse, atomic_write_json
from lere.jobs import check_backend

__all__ = ["EXPERIMENTS", "OPT_IN", "BEYOND", "reproduce", "discussion", "beyond_the_paper"]

# key -> the function that runs it; the paper's order (Section IV, then VIII-B..E), then ours.
EXPERIMENTS: dict[str, Callable[[ReproContext], ExperimentOutput]] = {
    "flight_errors": flight_study.run,
    "convergence": convergence.run,
    "antennas": antennas.run,
    "cross_eval": cross_eval.run,
    "trajectories": trajectories.run,
    "ablation": ablation.run,
    "efficiency": efficiency.run,
    "transfer": transfer.run,
    "oracle": oracle.run,
    "imfm": imfm.run,
}
OPT_IN = ("imfm",)
"""experiments a run without ``only`` leaves out: the IM -> FM study trains its own 70-odd policies"""
BEYOND = "cross_eval_episode"
"""key of the report's "beyond the paper" section: Table cross_eval with a new user layout every episode"""


def _table(outputs: dict[str, ExperimentOutput], key: str, name: str):
    exp = outputs.get(key)
    if exp is None:
        return None
    return next((t for t in exp.tables if t.name == name), None)


def discussion(outputs: dict[str, ExperimentOutput], preset: str, designer: str, learner: str = "shared",
               readings: Sequence[str] = (), learner_overrides: Mapping[str, Any] | None = None) -> list[str]:
    """Plain statements of how our setting differs from the paper's (the claims themselves are judged in the
    claims table, :mod:`lere.experiments.claims`); ``readings``: the passes' folders (``layout_<seed>`` or
    ``episode``)."""
    lines = []
    fixed = [r for r in readings if r != EPISODE_FOLDER]
    if fixed:
        pooled = (" Tables are means over the layouts; the claims pool every layout's test seeds, paired per layout, "
                  "training seed and test seed.") if len(fixed) > 1 else ""
        lines.append(f"User layouts: the paper's reading, {len(fixed)} fixed layout(s) ({', '.join(fixed)}), each "
                     "kept for training and testing (test episodes vary the initial UAV states and the radio draws; "
                     f"the paper only says the UEs are randomly distributed).{pooled}")
    elif readings:
        lines.append("User layouts: a new layout every training and test episode (generalisation over layouts, "
                     "beyond the paper's setting).")
    if learner == "paper":
        lines.append("Learner: the paper's MADDPG (Section VI-B: one actor and one centralized critic per UAV, the "
                     "Table's gamma, tau, batch and buffer).")
    else:
        lines.append("Learner: LERE's default shared learner, not the paper's literal MADDPG: one actor and one "
                     "agent-centred twin critic shared by the UAVs (TD3 target), actions as residuals on a "
                     "decentralized K-means-PPA rule each UAV computes from its own observation, which an anchor "
                     "keeps them near (docs/design.md \"Learner\"). The 'paper' preset trains the paper's MADDPG.")
        if learner_overrides:
            settings = {k: v for key, value in learner_overrides.items()
                        for k, v in (value.items() if isinstance(value, Mapping) else [(key, value)])}
            lines.append(f"This preset sets {', '.join(f'{k} = {v}' for k, v in settings.items())} on that "
                         "learner (lere.experiments.presets says why).")
    if preset != "paper":
        what = f"a '{preset}' preset result" if preset in PRESETS else f"a result of the budget '{preset}'"
        lines.append(f"This is {what}: small training budgets, shorter episodes and fewer Monte "
                     "Carlo realizations than the paper (see the preset in the configuration section). Absolute "
                     "S_ep values are not comparable with the paper's; trends are indicative at best.")
    lines.append("The paper does not state the airframe mass, arm length, motor time constant, mixer, speed/tilt "
                 "limits, disturbance levels, noise power, ASD or the Human/EUREKA reward weights; we use the "
                 "documented defaults of docs/design.md and lere.rewards, so our absolute numbers differ for that "
                 "reason too.")
    if designer == "offline":
        lines.append("Reward evolution used the offline designer (deterministic rule-based edits of reward "
                     "components and weights, not an LLM); the paper used GPT-5.4. The evolution-based rows "
                     "(feedback ablations, per-round table, efficiency) measure our loop with that designer.")
    trends = _table(outputs, "flight_errors", "flight_trends")
    if trends is not None:
        counts = flight_trend_counts(trends)
        shown = ", ".join(f"{n} of {total} with the {col.removeprefix('ours-')} profile"
                          for col, (n, total) in counts.items())
        lines.append(f"Flight model: of the paper's Section IV trends, our model shows {shown} (table in the flight "
                     "section).")
    verdict = below_baselines_verdict(outputs)
    if verdict is not None:
        lines.append(verdict)
    return lines


def _preset_dict(budget) -> dict:
    """The preset as TOML-friendly data (tuples of pairs become lists of lists; TOML has no None, so an unset
    option is left out)."""
    def plain(val):
        if dataclasses.is_dataclass(val):
            return {k: plain(v) for k, v in dataclasses.asdict(val).items() if v is not None}
        if isinstance(val, tuple):
            return [list(v) if isinstance(v, tuple) else v for v in val]
        return dict(val) if isinstance(val, Mapping) else val

    return {f.name: plain(getattr(budget, f.name)) for f in dataclasses.fields(budget)}


def _run_one(ctx: ReproContext, key: str, label: str) -> ExperimentOutput:
    """Experiment ``key`` in ``ctx.out`` (loaded when it finished before)."""
    path = ctx.out / "experiments" / f"{key}.json"
    if path.is_file():
        return ExperimentOutput.load(path)
    if ctx.progress:
        print(f"{label} {key} ({ctx.out})", flush=True)
    t0 = time.perf_counter()
    result = EXPERIMENTS[key](ctx)
    result.wall_time_s = time.perf_counter() - t0
    result.save(path)
    return result


def _stored(folder: Path, key: str) -> ExperimentOutput | None:
    path = folder / "experiments" / f"{key}.json"
    return ExperimentOutput.load(path) if path.is_file() else None


def _save_if_changed(output: ExperimentOutput, path: Path) -> None:
    """Derived outputs (the pooled ones) are rewritten only when they change, so a rerun leaves them alone."""
    if not path.is_file() or json.loads(path.read_text(encoding="utf-8")) != json.loads(json.dumps(output.to_json())):
        output.save(path)


def reproduce(preset: str | ReproducePreset = "quick", out: Path | str = "reproduce-quick",
              only: Sequence[str] | None = None,
              config: LereConfig | None = None, seed: int = 0, progress: bool = True,
              force: bool = False, backend: str = "local", address: str = "",
              workers: int | None = None, ue_layout: str = "fixed",
              layout_seeds: Sequence[int] | None = None) -> dict[str, ExperimentOutput]:
    """Run the selected experiments (all by default) under ``preset`` (a preset's name, or a
    :class:`ReproducePreset` for a budget of one's own) and write ``report.md``/``.html``.

    ``ue_layout="fixed"`` (the paper's reading) runs every experiment but the flight study once per user layout
    of ``layout_seeds`` (default: the preset's), each in ``out/layout_<seed>/`` with its own report, pools them in
    ``out/report.md`` (:mod:`lere.experiments.layouts`) and adds Table cross_eval with a new layout every episode
    (``out/episode/``) as a "beyond the paper" section. ``"episode"`` runs that reading alone.

    Training jobs and the evolution runs' candidates run on ``backend`` (:mod:`lere.jobs`: "local"
    processes, or "ray", on the cluster at ``address`` when given), at most ``workers`` at once (default:
    the preset's). No result depends on either, so they are not part of the stamp: a reproduction may
    resume on another backend.
    """
    check_backend(backend)
    if ue_layout not in READINGS:
        raise ValueError(f"ue_layout must be one of {list(READINGS)}, got {ue_layout!r}")
    own_budget = isinstance(preset, ReproducePreset)
    budget = preset if own_budget else get_preset(preset)
    preset = budget.name
    if workers is not None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        budget = dataclasses.replace(budget, workers=workers)
    layouts = tuple(budget.layout_seeds if layout_seeds is None else layout_seeds)
    if not layouts or len(set(layouts)) != len(layouts) or any(
            not is_integer(s, 0) for s in layouts):
        raise ValueError(f"layout_seeds must be distinct non-negative integers, got {list(layouts)}")
    selected = [k for k in EXPERIMENTS if k not in OPT_IN] if not only else list(only)
    unknown = [k for k in selected if k not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"only: unknown experiment(s) {unknown}; valid: {list(EXPERIMENTS)}")
    base = config if config is not None else LereConfig()
    if base.evolution.designer == "openai" and {"ablation", "efficiency"} & set(selected):
        from lere.evolution.designers import openai_api_key

        openai_api_key(base.evolution)  # no key for the evolution runs: say so before hours of other experiments
    out = Path(out)
    # a budget of one's own is stamped whole (but for its worker count, which no result depends on): another budget
    # under the same name is another reproduction
    own_stamp = {k: v for k, v in _preset_dict(budget).items() if k != "workers"} if own_budget else None
    stamp = {"preset": own_stamp if own_budget else preset, "seed": seed, "config": flat_config_dict(base),
             "ue_layout": ue_layout, "layout_seeds": list(layouts) if ue_layout == "fixed" else []}
    stamp = json.loads(json.dumps(stamp))  # as it reads back from the file (tuples become lists)
    stamp_path = out / "reproduce.json"
    if stamp_path.is_file() and not force:
        previous = json.loads(stamp_path.read_text(encoding="utf-8"))
        if previous != stamp:
            raise FolderInUse(f"out: {out} holds a reproduction with another preset, seed, configuration or "
                              "layouts; choose another --out or pass --force to start it anew")
    if force:
        for stale in out.glob("**/experiments/*.json"):
            stale.unlink()
    atomic_write_json(stamp_path, stamp)

    def context(folder: Path, layout_seed: int | None) -> ReproContext:
        return ReproContext(preset=budget, base=reading_config(base, layout_seed), out=folder, seed=seed,
                            progress=progress, backend=backend, address=address)

    passes = {layout_folder(s): s for s in layouts} if ue_layout == "fixed" else {EPISODE_FOLDER: None}
    contexts = {name: context(out / name, s) for name, s in passes.items()}
    beyond = context(out / EPISODE_FOLDER, None) if ue_layout == "fixed" and "cross_eval" in selected else None
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    for i, key in enumerate(selected, 1):
        label = f"[{i}/{len(selected)}]"
        if key in LAYOUT_FREE:
            _run_one(context(out, None), key, label)
            continue
        for ctx in contexts.values():
            _run_one(ctx, key, label)
        if key == "cross_eval" and beyond is not None:
            _run_one(beyond, key, f"{label} beyond the paper:")
    # The reports cover every finished experiment in the folders, so pieces run with --only add up.
    learner = budget.maddpg.get("learner", base.maddpg.learner)
    header = _header(preset, seed, base, budget, started)
    per_pass: dict[str, dict[str, ExperimentOutput]] = {}
    for name in passes:
        found = {k: o for k in EXPERIMENTS if k not in LAYOUT_FREE and (o := _stored(out / name, k)) is not None}
        per_pass[name] = found
        write_report(out / name, list(found.values()),
                     {**header, "title": f"LERE reproduction report, {name}",
                      "total_wall_time_s": sum(o.wall_time_s for o in found.values())},
                     discussion(found, preset, base.evolution.designer, learner, readings=[name],
                                learner_overrides=budget.maddpg), compute_claims(found))
    outputs: dict[str, ExperimentOutput] = {}
    for key in EXPERIMENTS:
        if key in LAYOUT_FREE:
            if (o := _stored(out, key)) is not None:
                outputs[key] = o
        elif all(key in found for found in per_pass.values()):
            outputs[key] = pool({name: found[key] for name, found in per_pass.items()})
            _save_if_changed(outputs[key], out / "experiments" / f"{key}.json")
    episode_cross = _stored(out / EPISODE_FOLDER, "cross_eval") if ue_layout == "fixed" else None
    if episode_cross is not None:
        outputs[BEYOND] = beyond_the_paper(pool({EPISODE_FOLDER: episode_cross}))
        _save_if_changed(outputs[BEYOND], out / "experiments" / f"{BEYOND}.json")
    conclusion = out / "imfm" / "summary.json"
    if "cross_eval" in outputs and "imfm" in outputs and conclusion.is_file():
        # the IM -> FM study answers why Delta_drop and Delta_gain are what they are: its conclusion goes here too
        lines = json.loads(conclusion.read_text(encoding="utf-8")).get("conclusion", [])
        outputs["cross_eval"] = dataclasses.replace(
            outputs["cross_eval"], notes=[*outputs["cross_eval"].notes,
                                          *(f"The IM -> FM study (section below): {line}" for line in lines)])
    header["total_wall_time_s"] = sum(o.wall_time_s for o in outputs.values())
    write_report(out, list(outputs.values()), header,
                 discussion(outputs, preset, base.evolution.designer, learner, readings=list(passes),
                            learner_overrides=budget.maddpg),
                 compute_claims(outputs))
    return outputs


def beyond_the_paper(cross_eval: ExperimentOutput) -> ExperimentOutput:
    """Table cross_eval with a new user layout every episode, as the report's "beyond the paper" section."""
    return dataclasses.replace(
        cross_eval, key=BEYOND,
        title="Beyond the paper: Table cross_eval with a new user layout every episode (generalisation over layouts)",
        notes=[*cross_eval.notes, "Every training and test episode draws its own user layout: the policies must "
               "generalise over layouts, which the paper's fixed-layout setting does not ask."])


def _header(preset: str, seed: int, base: LereConfig, budget, started: str) -> dict:
    label = ("PAPER-SCALE RESULT" if preset == "paper" else
             "STANDARD-PRESET RESULT: reduced budgets (3 layouts x 3 training seeds), not the paper's scale"
             if preset == "standard" else
             f"{preset.upper()}-PRESET RESULT: small budgets for a fast check, not the paper's scale"
             if preset in PRESETS else
             f"RESULT OF THE BUDGET '{preset}' (its values in the configuration section), not the paper's scale")
    return {"title": "LERE reproduction report", "label": label, "preset": preset, "seed": seed,
            "designer": base.evolution.designer + (" (not an LLM)" if base.evolution.designer == "offline" else ""),
            "started": started, "total_wall_time_s": 0.0, "environment": environment_info(),
            "config_toml": tomli_w.dumps({**config_to_dict(base), "preset": _preset_dict(budget)})}
