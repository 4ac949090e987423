"""The IM -> FM study: does an IM-trained policy lose SE under flight execution, why, and what would make it?

The paper's headline (Table cross_eval): IM-trained policies lose 38-46 % of their S_ep under FM tests
(Delta_drop) and FM training gains 60 % (Delta_gain). This experiment (``lere reproduce --only imfm``) measures
both with the paper's reward R_opt, one user layout per layout seed kept for training and testing:

1. **Both learners** (the paper's MADDPG and LERE's default shared learner), each IM- and FM-trained on every
   layout and training seed of :class:`ImfmBudget`, tested under IM and FM on the same test seeds; each
   learning curve (test S_ep at the periodic evaluations, on seeds apart from the tests) is judged levelled off
   or not (:func:`lere.experiments.metrics.levelled_off`).
2. **Mechanism**, under FM tests of the same policies (:func:`lere.marl.conditions.slot_diagnostics`):
   the commanded move per slot, its distribution over the episode and the last 5 slots, how far the targets
   jump from slot to slot once the UAVs arrive, the per-slot PER; and the observation shift: the IM-trained
   actor under FM tests with its velocity, attitude and body-rate inputs shown as under IM (``fm_hidden``).
3. **Sensitivity**, one open choice at a time, the paper's learner on the first layout: test-time choices (the
   execution horizon N_f, the speed cap, the initial speeds, the controller profile) re-test the trained
   policies; training choices (the action form: larger displacement bounds or an absolute target in Q; 3x the IM
   training; the flight state hidden from the observation) train anew under IM, and under FM too wherever
   Delta_drop reaches :data:`FM_TRAINING_THRESHOLD_PCT` (Delta_gain needs it), the absolute action form (the
   paper's reading) always. The default learner with the absolute action form is a second reading of it.

Delta_drop and Delta_gain are ratios of mean S_ep; their 95 % intervals come from the delta method on
(training seed x test seed) cells per layout (:func:`lere.experiments.metrics.ratio_interval`) and are read
against the paper's 37.88-46.37 % and 60.49 %. Results: ``OUT/imfm/summary.json`` (the schema of
:func:`summary`), the tables and figures of the report's section; ``docs/results/imfm/`` holds the committed run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lere.config import PAPER_MADDPG, LereConfig
from lere.experiments import paper_values
from lere.experiments.claims import magnitude
from lere.experiments.core import CURVE_POINTS, CURVE_SEED, ExperimentOutput, ReproContext, Table
from lere.experiments.layouts import reading_config
from lere.experiments.metrics import delta_drop_interval, delta_gain_interval, levelled_off
from lere.experiments.presets import ImfmBudget
from lere.experiments.style import figure, save_figure
from lere.io import atomic_write_json
from lere.jobs import TrainJob
from lere.marl.conditions import baseline_of
from lere.marl.job import TRAINER

__all__ = ["LEARNER_SETTINGS", "TEST_CHOICES", "TRAINING_CHOICES", "FM_TRAINING_THRESHOLD_PCT",
           "PAPER_DROP_PCT", "PAPER_GAIN_PCT", "run", "summary"]

PAPER_DROP_PCT = (paper_values.CROSS_EVAL["Human-IM"]["drop"], paper_values.CROSS_EVAL["EUREKA-IM"]["drop"])
"""the smallest and largest Delta_drop of the paper's Table cross_eval (Human-IM, EUREKA-IM) [%]"""
PAPER_LERE_DROP_PCT = paper_values.CROSS_EVAL["LERE-IM"]["drop"]
PAPER_GAIN_PCT = paper_values.CROSS_EVAL["LERE-FM"]["gain"]
"""LERE-FM's Delta_gain in the paper [%], the figure the study's R_opt rows are read against"""
FM_TRAINING_THRESHOLD_PCT = 10.0
"""a training choice is FM-trained too (for its Delta_gain) when its Delta_drop reaches this [%]"""
HEADLINE_PCT = 30.0
"""the issue's bar for "the paper's effect appears": Delta_drop of 30 % or more"""


# Learner name -> the MaddpgConfig fields it sets on the base config.
LEARNER_SETTINGS: dict[str, Mapping[str, Any]] = {"paper": dict(PAPER_MADDPG), "default": {}}

# Test-time choices: (choice, value, test condition); the baseline value of each is the plain FM test.
TEST_CHOICES: tuple[tuple[str, str, str], ...] = (
    ("execution horizon N_f", "200", "fm_horizon200"),
    ("execution horizon N_f", "400", "fm_horizon400"),
    ("speed cap", "none", "fm_nocap"),
    ("initial speed max [m/s]", "0", "fm_v0_0"),
    ("initial speed max [m/s]", "15", "fm_v0_15"),
    ("controller profile", "px4", "fm_px4"),
)
BASELINE = ("baseline", "N_f 1200, 12 m/s cap, v0 <= 5 m/s, paper profile, displacement <= 50 m, flight state "
                        "shown, 1x training")
"""the sensitivity study's reference row: every choice at the reproduction's value"""
# Training choices: (choice, value, learner, ScenarioConfig changes); the longer IM training is added by
# _training_choices when the budget has a long_factor. It trains the absolute action form: with displacement actions
# the IM learning curves level off within the base budget, with absolute targets they are still rising there.
TRAINING_CHOICES: tuple[tuple[str, str, str, Mapping[str, Any]], ...] = (
    ("action form", "absolute target in Q", "paper", {"position_action": "absolute"}),
    ("action form", "absolute target in Q", "default", {"position_action": "absolute"}),
    ("action form", "displacement, 100 m bound", "paper", {"max_displacement": (100.0, 100.0, 30.0)}),
    ("action form", "displacement, 200 m bound", "paper", {"max_displacement": (200.0, 200.0, 60.0)}),
    ("flight state in the observation", "hidden", "paper", {"observe_flight_state": False}),
)


def _training_choices(budget: ImfmBudget) -> list[tuple[str, str, str, Mapping[str, Any], int]]:
    """The budget's training choices with their episode factor: 1, and the budget's longer IM training if it has
    one."""
    wanted = budget.training_choices
    out = [(*t, 1) for t in TRAINING_CHOICES
           if t[2] in budget.learners and (wanted is None or t[1] in wanted)]
    if budget.long_factor:
        out.append(("IM training length", f"{budget.long_factor}x, absolute target in Q", "paper",
                    {"position_action": "absolute"}, budget.long_factor))
    return out
_FM_TESTS = ("fm",) + tuple(c for _, _, c in TEST_CHOICES if c.startswith("fm")) + ("fm_hidden",)
_IM_TESTS = ("im", "im_v0_0", "im_v0_15")
_PLAIN_IM_TESTS = ("im", "fm", "fm_hidden")
"""an IM-trained policy's tests outside the first layout's paper jobs: both motions and the observation shift"""


def _config(ctx: ReproContext, budget: ImfmBudget, learner: str, layout: int, episodes: int,
            scenario_changes: Mapping[str, Any]) -> LereConfig:
    base = reading_config(ctx.base, layout)
    sc = base.scenario
    radio = dataclasses.replace(sc.radio, realizations=budget.realizations,
                                eval_realizations=budget.eval_realizations)
    scenario = dataclasses.replace(sc, radio=radio, episode_length=budget.episode_length,
                                   se_window=min(sc.se_window, budget.episode_length), **scenario_changes)
    m = dataclasses.replace(base.maddpg, **LEARNER_SETTINGS[learner])
    steps = episodes * budget.episode_length
    maddpg = dataclasses.replace(
        m, warmup_steps=min(m.warmup_steps, max(m.batch_size, steps // 5)),
        noise_decay_episodes=min(m.noise_decay_episodes, episodes), eval_every=max(1, episodes // CURVE_POINTS),
        eval_episodes=5, eval_seed=CURVE_SEED, checkpoint_every=max(1, min(m.checkpoint_every, episodes)))
    return dataclasses.replace(base, scenario=scenario, maddpg=maddpg)


def _job(ctx: ReproContext, budget: ImfmBudget, learner: str, layout: int, seed: int, motion: str,
         scenario_changes: Mapping[str, Any] = {}, factor: int = 1, tests: Sequence[str] | None = None) -> TrainJob:
    from lere.rewards import NAMED_REWARDS

    base_episodes = budget.episodes_paper if learner == "paper" else budget.episodes_default
    episodes = base_episodes * factor
    if tests is None:
        tests = _PLAIN_IM_TESTS if motion == "im" else ("fm",)
    job = TrainJob(name=f"imfm-{learner}-L{layout}-{motion}-s{seed}", trainer=TRAINER,
                   reward_code=NAMED_REWARDS["lere_opt"],
                   config=_config(ctx, budget, learner, layout, episodes, scenario_changes), seed=seed,
                   episodes=episodes, eval_episodes=budget.eval_episodes, eval_seed=10_000 + ctx.seed, out="",
                   motion=motion, eval_motions=tuple(tests))
    return dataclasses.replace(job, out=str(ctx.jobs_root / job.key))


def _cells(results: Sequence[Mapping[str, Any]], layouts: Sequence[int], seeds: Sequence[int],
           condition: str, metric: str = "S_ep") -> list[np.ndarray]:
    """Per layout, the (training seeds, test seeds) array of ``metric`` under ``condition``; ``results`` is in
    (layout, seed) order."""
    it = iter(results)
    return [np.array([next(it)["tests"][condition][metric] for _ in seeds]) for _ in layouts]


def _pct(value: float, ci: tuple[float, float] | None) -> dict[str, Any]:
    return {"mean": value, "ci95": None if ci is None else list(ci)}


def _delta_drop(im_results, layouts, seeds, condition: str = "fm") -> dict[str, Any]:
    return _pct(*delta_drop_interval(_cells(im_results, layouts, seeds, baseline_of(condition)),
                                     _cells(im_results, layouts, seeds, condition)))


def _delta_gain(fm_results, im_results, layouts, seeds, condition: str = "fm") -> dict[str, Any]:
    return _pct(*delta_gain_interval(_cells(fm_results, layouts, seeds, condition),
                                     _cells(im_results, layouts, seeds, condition)))


def _mean(results, condition: str, metric: str = "S_ep") -> float:
    return float(np.mean([x for r in results for x in r["tests"][condition][metric]]))


def _curves(results) -> tuple[list[int], np.ndarray]:
    length = min(len(r["evaluations"]) for r in results)
    episodes = [int(row["episode"]) for row in results[0]["evaluations"][:length]]
    return episodes, np.array([[row["S_ep_mean"] for row in r["evaluations"][:length]] for r in results])


def _fmt(d: Mapping[str, Any] | None) -> str:
    if d is None:
        return "--"
    ci = d["ci95"]
    return f"{d['mean']:+.1f} %" + ("" if ci is None else f" [{ci[0]:+.1f}, {ci[1]:+.1f}]")


def _learner_summary(budget, learner, layouts, seeds, im, fm) -> dict[str, Any]:
    _, im_curve = _curves(im)
    _, fm_curve = _curves(fm)
    return {"layouts": list(layouts), "seeds": list(seeds),
            "episodes": budget.episodes_paper if learner == "paper" else budget.episodes_default,
            "S_IM_of_IM": _mean(im, "im"), "S_FM_of_IM": _mean(im, "fm"), "S_FM_of_FM": _mean(fm, "fm"),
            "PER_FM_of_IM": _mean(im, "fm", "PER_ep"), "PER_FM_of_FM": _mean(fm, "fm", "PER_ep"),
            "delta_drop_pct": _delta_drop(im, layouts, seeds), "delta_gain_pct": _delta_gain(fm, im, layouts, seeds),
            "levelled_off": {"IM": levelled_off(im_curve), "FM": levelled_off(fm_curve)},
            "hidden_flight_state": {"S_FM_of_IM": _mean(im, "fm_hidden"),
                                    "delta_drop_pct": _delta_drop(im, layouts, seeds, "fm_hidden")}}


def _mechanism(results, condition: str = "fm") -> dict[str, Any]:
    """Per-slot diagnostics averaged over runs, and the move quantiles averaged over runs."""
    slots = [r["tests"][condition]["slots"] for r in results]
    out = {k: np.mean([s[k] for s in slots], axis=0).tolist() for k in ("move", "per", "error", "drift")}
    out["move_quantiles"] = {k: np.mean([s["move_quantiles"][k] for s in slots], axis=0).tolist()
                             for k in ("all", "last5")}
    return out


def _sensitivity_row(choice, value, learner, drop, gain) -> dict[str, Any]:
    return {"choice": choice, "value": value, "learner": learner, "delta_drop_pct": drop, "delta_gain_pct": gain}


def summary(learners: Mapping[str, Any], sensitivity: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``{"learners": {"paper": L, "default": L}, "sensitivity": [S, ...]}`` (the study's summary.json, which also
    holds the stated ``conclusion``)."""
    return {"learners": dict(learners), "sensitivity": list(sensitivity)}


def _reading(d: Mapping[str, Any] | None, paper: float) -> str:
    return "--" if d is None else magnitude(paper, d["ci95"])


def _conclusion(learners: Mapping[str, Any], sensitivity: Sequence[Mapping[str, Any]]) -> list[str]:
    """The study's stated conclusion, computed from its numbers."""
    lines = []
    for name, s in learners.items():
        drop, gain = s["delta_drop_pct"], s["delta_gain_pct"]
        lines.append(f"{name} learner, displacement actions (ours): Delta_drop {_fmt(drop)} "
                     f"({_reading(drop, PAPER_LERE_DROP_PCT)} {PAPER_LERE_DROP_PCT:.2f} %), Delta_gain {_fmt(gain)} "
                     f"({_reading(gain, PAPER_GAIN_PCT)} {PAPER_GAIN_PCT:.2f} %); PER under FM tests "
                     f"{s['PER_FM_of_IM']:.2f} (IM-trained) and {s['PER_FM_of_FM']:.2f} (FM-trained).")
    big = [r for r in sensitivity if r["delta_drop_pct"] is not None and r["delta_drop_pct"]["mean"] >= HEADLINE_PCT]
    if big:
        for r in big:
            gain = r["delta_gain_pct"]
            recovered = "no FM training measured" if gain is None else \
                f"FM training recovers Delta_gain {_fmt(gain)}"
            lines.append(f"Delta_drop reaches {HEADLINE_PCT:.0f} % or more with {r['choice']} = {r['value']} "
                         f"({r['learner']} learner): {_fmt(r['delta_drop_pct'])}; {recovered}.")
    else:
        top = max((r for r in sensitivity if r["delta_drop_pct"] is not None),
                  key=lambda r: r["delta_drop_pct"]["mean"], default=None)
        lines.append(f"No single choice brings Delta_drop to {HEADLINE_PCT:.0f} %" + (
            "" if top is None else f"; the largest is {top['choice']} = {top['value']} ({top['learner']} learner): "
            f"{_fmt(top['delta_drop_pct'])}") + ".")
    return lines


def run(ctx: ReproContext) -> ExperimentOutput:
    budget: ImfmBudget = ctx.preset.imfm
    unknown = [name for name in budget.learners if name not in LEARNER_SETTINGS]
    if unknown:
        raise ValueError(f"ImfmBudget.learners: unknown learner(s) {unknown}; valid: {list(LEARNER_SETTINGS)}")
    layouts, seeds = budget.layouts, budget.seeds
    first = layouts[0]
    # Part 1: both learners on every layout; the paper learner's first-layout jobs carry the test-time choices.
    main: dict[tuple[str, str, int, int], TrainJob] = {}
    for learner in budget.learners:
        for layout in layouts:
            for seed in seeds:
                for motion in ("im", "fm"):
                    tests = None
                    if learner == "paper" and layout == first:
                        tests = (_IM_TESTS + _FM_TESTS) if motion == "im" else _FM_TESTS
                    main[(learner, motion, layout, seed)] = _job(ctx, budget, learner, layout, seed, motion,
                                                                 tests=tests)
    choices = {t[:3]: t for t in _training_choices(budget)}
    im_jobs = {key: [_job(ctx, budget, learner, first, s, "im", changes, factor) for s in seeds]
               for key, (_, _, learner, changes, factor) in choices.items()}

    def fm_jobs_of(key: tuple[str, str, str]) -> list[TrainJob]:
        _, _, learner, changes, _ = choices[key]
        return [_job(ctx, budget, learner, first, s, "fm", changes) for s in seeds]

    absolute = {key: fm_jobs_of(key) for key, t in choices.items() if t[3].get("position_action") == "absolute"}
    # the first layout's paper jobs first (every comparison needs them), then the action forms (the suspect), the
    # other training choices, the other layouts, and the longer IM training last
    order = [main[("paper", m, first, s)] for s in seeds for m in ("im", "fm")]
    order += [j for key in absolute for j in im_jobs[key] + absolute[key]]
    order += [j for key, jobs in im_jobs.items() if key not in absolute and choices[key][4] == 1 for j in jobs]
    order += [j for j in main.values() if j not in order]
    order += [j for key, jobs in im_jobs.items() if choices[key][4] > 1 for j in jobs]
    results = ctx.run_jobs(order)
    res = {k: results[j.key] for k, j in main.items()}

    def group(learner: str, motion: str, which: Sequence[int]) -> list[dict]:
        return [res[(learner, motion, layout, s)] for layout in which for s in seeds]

    learners = {name: _learner_summary(budget, name, layouts, seeds, group(name, "im", layouts),
                                       group(name, "fm", layouts)) for name in budget.learners}
    base_im, base_fm = group("paper", "im", [first]), group("paper", "fm", [first])
    sensitivity = [_sensitivity_row(*BASELINE, "paper", _delta_drop(base_im, [first], seeds),
                                    _delta_gain(base_fm, base_im, [first], seeds))]
    for choice, value, condition in TEST_CHOICES:
        sensitivity.append(_sensitivity_row(choice, value, "paper", _delta_drop(base_im, [first], seeds, condition),
                                            _delta_gain(base_fm, base_im, [first], seeds, condition)))
    # Part 3, training choices: FM-trained too (for Delta_gain) where Delta_drop reaches the threshold, and the
    # absolute action form (the paper's reading) always
    im_res = {key: [results[j.key] for j in jobs] for key, jobs in im_jobs.items()}
    drops = {key: _delta_drop(r, [first], seeds) for key, r in im_res.items()}
    fm_jobs = {**absolute, **{key: fm_jobs_of(key) for key in choices if key not in absolute and choices[key][4] == 1
                              and drops[key]["mean"] >= FM_TRAINING_THRESHOLD_PCT}}
    fm_results = {**results, **ctx.run_jobs([j for key, jobs in fm_jobs.items() if key not in absolute
                                             for j in jobs])}
    for key, (_, _, _, _, factor) in choices.items():
        gain = None
        if key in fm_jobs:
            gain = _delta_gain([fm_results[j.key] for j in fm_jobs[key]], im_res[key], [first], seeds)
        elif factor > 1:  # the longer IM training against the base-length FM training of the same action form
            same_form = next(k for k in absolute if k[2] == key[2])
            gain = _delta_gain([fm_results[j.key] for j in fm_jobs[same_form]], im_res[key], [first], seeds)
        sensitivity.append(_sensitivity_row(*key, drops[key], gain))
    conclusion = _conclusion(learners, sensitivity)
    data = {**summary(learners, sensitivity), "conclusion": conclusion}
    atomic_write_json(ctx.out / "imfm" / "summary.json", data)
    out = ExperimentOutput(key="imfm", title="Beyond the paper: why IM-trained policies do or do not drop under FM "
                                             "execution (the IM -> FM study)")
    out.tables += [_learner_table(learners), _mechanism_table(res, budget.learners, layouts, seeds),
                   _sensitivity_table(sensitivity)]
    choice_curves = {f"{c} = {v} ({learner})": im_res[(c, v, learner)] for c, v, learner in choices}
    out.figures += _figures(ctx, res, budget.learners, layouts, seeds, choice_curves, sensitivity)
    out.notes += conclusion
    out.notes.append(f"Budgets: paper learner {budget.episodes_paper} episodes, default learner "
                     f"{budget.episodes_default}, T = {budget.episode_length} slots, {len(layouts)} layout(s) x "
                     f"{len(seeds)} training seeds, {budget.eval_episodes} test episodes per condition at "
                     f"{budget.eval_realizations} realizations; reward: the paper's R_opt (lere_opt). Training "
                     f"choices are FM-trained too where Delta_drop reaches {FM_TRAINING_THRESHOLD_PCT:.0f} % (the absolute action "
                     "form always).")
    return out


def _levelled_text(lev: Mapping[str, Any]) -> str:
    if lev["levelled"] is None:
        return "--"
    return f"{'yes' if lev['levelled'] else 'not converged'} ({lev['rise_pct']:+.1f} % over the last quarter)"


def _learner_table(learners: Mapping[str, Any]) -> Table:
    rows = [[name, s["episodes"], s["S_IM_of_IM"], s["S_FM_of_IM"], s["S_FM_of_FM"], s["PER_FM_of_IM"],
             s["PER_FM_of_FM"], _fmt(s["delta_drop_pct"]), _reading(s["delta_drop_pct"], PAPER_LERE_DROP_PCT),
             _fmt(s["delta_gain_pct"]), _reading(s["delta_gain_pct"], PAPER_GAIN_PCT),
             _levelled_text(s["levelled_off"]["IM"]), _levelled_text(s["levelled_off"]["FM"])]
            for name, s in learners.items()]
    return Table(name="imfm_learners",
                 caption=f"Both learners with displacement actions, IM- and FM-trained, tested under both motions "
                         f"(S_ep [bit/s/Hz]; Delta with 95 % delta-method intervals over training x test seeds; the "
                         f"paper: Delta_drop {PAPER_LERE_DROP_PCT:.2f} % (LERE-IM), Delta_gain {PAPER_GAIN_PCT:.2f} %"
                         f" (LERE-FM))",
                 columns=["learner", "episodes", "S_IM (IM-trained)", "S_FM (IM-trained)", "S_FM (FM-trained)",
                          "PER_FM (IM-trained)", "PER_FM (FM-trained)", "Delta_drop", "Delta_drop vs paper",
                          "Delta_gain", "Delta_gain vs paper", "IM curve levelled off", "FM curve levelled off"],
                 rows=rows)


def _mechanism_table(res, learners, layouts, seeds) -> Table:
    rows = []
    for learner in learners:
        for motion in ("im", "fm"):
            runs = [res[(learner, motion, layout, s)] for layout in layouts for s in seeds]
            mech = _mechanism(runs)
            q_all, q_last = mech["move_quantiles"]["all"], mech["move_quantiles"]["last5"]
            rows.append([f"{learner}, {motion.upper()}-trained", q_all[1], q_all[2], q_last[1], q_last[2],
                         float(np.mean(mech["drift"][-5:])), float(np.mean(mech["per"][:5])),
                         float(np.mean(mech["per"][-5:])), _mean(runs, "fm"),
                         _mean(runs, "fm_hidden") if motion == "im" else "--"])
    return Table(name="imfm_mechanism",
                 caption="Under FM tests: the commanded move ||q_tgt - q|| [m] (median and 90 % quantile over all "
                         "UAV-slots and over the last 5 slots), how far the target jumps per slot in the last 5 "
                         "slots [m], the PER in the first and last 5 slots; S_FM, and S_FM with the flight state "
                         "shown as under IM (the observation shift)",
                 columns=["policy", "move median", "move 90 %", "move median (last 5)", "move 90 % (last 5)",
                          "target jump (last 5)", "PER (first 5)", "PER (last 5)", "S_FM", "S_FM, IM-like inputs"],
                 rows=rows)


def _sensitivity_table(sensitivity: Sequence[Mapping[str, Any]]) -> Table:
    rows = [[r["choice"], r["value"], r["learner"], _fmt(r["delta_drop_pct"]),
             _reading(r["delta_drop_pct"], PAPER_DROP_PCT[0]), _fmt(r["delta_gain_pct"])] for r in sensitivity]
    return Table(name="imfm_sensitivity",
                 caption=f"One open choice at a time (first layout, every training seed): Delta_drop and, where "
                         f"FM-trained, Delta_gain [%, 95 % interval]; read against the paper's smallest Delta_drop, "
                         f"{PAPER_DROP_PCT[0]:.2f} %",
                 columns=["choice", "value", "learner", "Delta_drop", "Delta_drop vs paper", "Delta_gain"], rows=rows)


def _figures(ctx: ReproContext, res, learners, layouts, seeds, choice_curves, sensitivity) -> list[tuple[str, str]]:
    folder = ctx.out / "imfm"
    folder.mkdir(parents=True, exist_ok=True)
    colors = {"im": "#c44e52", "fm": "#4c72b0"}
    with figure(ncols=len(learners), width=10.0, height=3.8, squeeze=False) as (fig, axes):
        for ax, learner in zip(axes[0], learners):
            for motion in ("im", "fm"):
                runs = [res[(learner, motion, layout, s)] for layout in layouts for s in seeds]
                episodes, curves = _curves(runs)
                mean, std = curves.mean(axis=0), curves.std(axis=0)
                ax.plot(episodes, mean, color=colors[motion], label=f"{motion.upper()}-trained ({motion.upper()} test)")
                ax.fill_between(episodes, mean - std, mean + std, color=colors[motion], alpha=0.15)
            ax.set(title=f"{learner} learner", xlabel="training episode", ylabel="test S_ep [bit/s/Hz]")
            ax.legend(loc="lower right")
        save_figure(fig, folder / "learning_curves.png")
    with figure(ncols=3, nrows=len(learners), width=12.0, height=3.4 * len(learners), squeeze=False) as (fig, axes):
        for row, learner in zip(axes, learners):
            for motion in ("im", "fm"):
                runs = [res[(learner, motion, layout, s)] for layout in layouts for s in seeds]
                mech = _mechanism(runs)
                slots = np.arange(1, len(mech["move"]) + 1)
                label = f"{motion.upper()}-trained"
                row[0].plot(slots, mech["move"], color=colors[motion], label=label)
                row[1].plot(slots, mech["drift"], color=colors[motion], label=label)
                row[2].plot(slots, mech["per"], color=colors[motion], label=label)
            for ax, what in zip(row, ("commanded move ||q_tgt - q|| [m]", "target jump ||q_tgt[t] - q_tgt[t-1]|| [m]",
                                      "PER")):
                ax.set(xlabel="slot", ylabel=what, title=f"{learner} learner, FM tests")
                ax.set_yscale("log" if what != "PER" else "linear")
                ax.legend(loc="upper right")
        save_figure(fig, folder / "mechanism.png")
    with figure(width=8.0, height=0.32 * len(sensitivity) + 1.5) as (fig, ax):
        labels = [f"{r['choice']} = {r['value']} ({r['learner']})" for r in sensitivity]
        y = np.arange(len(sensitivity))[::-1]
        for yi, r in zip(y, sensitivity):
            d = r["delta_drop_pct"]
            if d is None:
                continue
            lo, hi = d["ci95"] if d["ci95"] is not None else (d["mean"], d["mean"])
            ax.errorbar(d["mean"], yi, xerr=[[d["mean"] - lo], [hi - d["mean"]]], fmt="o", color="#4c72b0")
        ax.axvspan(*PAPER_DROP_PCT, color="#c44e52", alpha=0.2, label="the paper's Delta_drop (37.9-46.4 %)")
        ax.axvline(0.0, color="black", lw=0.8)
        ax.set_yticks(y, labels)
        ax.set(xlabel="Delta_drop [%] (95 % interval)", title="What would make IM-trained policies drop under FM?")
        ax.legend(loc="lower right")
        save_figure(fig, folder / "sensitivity.png")
    with figure(width=6.4, height=4.0) as (fig, ax):
        for label, runs in choice_curves.items():
            episodes, curves = _curves(runs)
            ax.plot(episodes, curves.mean(axis=0), label=label)
        ax.set(xlabel="training episode", ylabel="test S_ep (IM tests) [bit/s/Hz]",
               title="IM training under each training choice (first layout)")
        ax.legend(fontsize=6)
        save_figure(fig, folder / "choice_curves.png")
    return [("Learning curves of both learners (test S_ep at the periodic evaluations; mean ± std over layouts and "
             "training seeds)", "imfm/learning_curves.png"),
            ("Mechanism under FM tests: commanded move, target jump and PER per slot, IM- against FM-trained",
             "imfm/mechanism.png"),
            ("Delta_drop under each open choice, against the paper's", "imfm/sensitivity.png"),
            ("IM learning curves under each training choice", "imfm/choice_curves.png")]
