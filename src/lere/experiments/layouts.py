"""The reproduction's user-layout readings and the pooling of per-layout results (docs/design.md "Reproduction").

The paper's reading: each of the preset's layout seeds is one user layout kept for training and testing
(``ScenarioConfig.ue_layout = "fixed"``); every experiment that depends on the layout runs once per layout in
its own folder (``layout_<seed>/``), and :func:`pool` merges the per-layout outputs of one experiment:

* tables: cell by cell, the mean over layouts of every number (an integer that is the same everywhere stays that
  integer); a text cell that differs between layouts lists the layouts' values;
* samples (the claims table's per-test-seed S_ep): concatenated, each test seed named ``<layout>:<seed>``, so
  that two policies stay paired per layout, training seed and test seed and the claims pool every layout's tests;
  the budget must be the same in every layout, and the learning curves of every layout's runs are kept together;
* figures: the first layout's (each layout's own report has its figures), wall times: summed.

Beyond the paper, ``"episode"`` draws a new layout every episode (generalisation over layouts).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lere.config import LereConfig, apply_ue_layout
from lere.experiments.core import ExperimentOutput, Table

__all__ = ["READINGS", "LAYOUT_FREE", "EPISODE_FOLDER", "layout_folder", "layout_of", "reading_config", "pool"]

READINGS = ("fixed", "episode")
"""fixed: the paper's reading, one user layout per layout seed; episode: a new layout every episode"""
LAYOUT_FREE = ("flight_errors", "imfm")
"""experiments that run once, in the output folder itself: the flight study has no users, the IM -> FM study
trains on its own layouts"""
EPISODE_FOLDER = "episode"
"""folder of the pass with a new layout every episode"""


def layout_folder(layout_seed: int) -> str:
    return f"layout_{int(layout_seed)}"


def layout_of(test_seed: Any) -> str:
    """The layout a test seed of pooled samples belongs to (:func:`pool` names them ``<layout>:<seed>``); "" for
    the plain seeds of one layout's samples."""
    text = str(test_seed)
    return text.split(":", 1)[0] if ":" in text else ""


def reading_config(base: LereConfig, layout_seed: int | None) -> LereConfig:
    """``base`` with one fixed layout (``layout_seed``), or with a new layout every episode (None)."""
    return apply_ue_layout(base, "episode") if layout_seed is None else apply_ue_layout(base, "fixed", int(layout_seed))


def _pool_cell(values: Sequence[Any], labels: Sequence[str]) -> Any:
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric:
        if all(isinstance(v, int) for v in values) and len(set(values)) == 1:
            return values[0]
        return float(np.mean(values))
    if all(v == values[0] for v in values):
        return values[0]
    return " / ".join(f"{label}: {v}" for label, v in zip(labels, values))


def _pool_table(tables: Sequence[Table], labels: Sequence[str]) -> Table:
    first = tables[0]
    for label, table in zip(labels, tables):
        if table.columns != first.columns or len(table.rows) != len(first.rows):
            raise ValueError(f"table {first.name!r}: {label} has other columns or rows than {labels[0]}; "
                             "the layouts' outputs must come from the same preset and code")
    rows = [[_pool_cell([t.rows[r][c] for t in tables], labels) for c in range(len(first.columns))]
            for r in range(len(first.rows))]
    caption = first.caption if len(tables) == 1 else f"{first.caption}; mean over {len(tables)} layouts"
    return Table(name=first.name, caption=caption, columns=list(first.columns), rows=rows)


def _pool_samples(outputs: Mapping[str, ExperimentOutput]) -> dict[str, dict[str, Any]]:
    labels = list(outputs)
    common = [k for k in outputs[labels[0]].samples if all(k in o.samples for o in outputs.values())]
    pooled = {}
    for key in common:
        parts = [outputs[label].samples[key] for label in labels]
        n_train = {len(p["S_ep"]) for p in parts}
        if len(n_train) != 1:
            raise ValueError(f"samples[{key!r}]: the layouts hold different numbers of training seeds {sorted(n_train)}")
        budgets = [p.get("budget") for p in parts]
        if any(b != budgets[0] for b in budgets):
            raise ValueError(f"samples[{key!r}]: the layouts' policies were trained on different budgets")
        curves = [p.get("curves") for p in parts]
        pooled[key] = {
            "test_seeds": [f"{label}:{s}" for label, p in zip(labels, parts) for s in p["test_seeds"]],
            "S_ep": [[x for p in parts for x in p["S_ep"][i]] for i in range(n_train.pop())],
            "budget": budgets[0],
            # every layout's training runs, for the convergence check (None when a layout has none)
            "curves": None if any(c is None for c in curves) else [run for c in curves for run in c]}
    return pooled


def pool(outputs: Mapping[str, ExperimentOutput]) -> ExperimentOutput:
    """One experiment's outputs of several passes (folder name -> output, in layout order) as one output whose
    figure paths are relative to the folder above the passes."""
    if not outputs:
        raise ValueError("outputs: pooling needs at least one layout's output")
    labels = list(outputs)
    first = outputs[labels[0]]
    names = [t.name for t in first.tables]
    for label, out in outputs.items():
        if out.key != first.key or [t.name for t in out.tables] != names:
            raise ValueError(f"{label}: experiment {out.key!r} with tables {[t.name for t in out.tables]} does not "
                             f"match {labels[0]}'s {first.key!r} with {names}")
    tables = [_pool_table([out.tables[i] for out in outputs.values()], labels) for i in range(len(names))]
    suffix = "" if len(labels) == 1 else f" ({labels[0]}; the other layouts' figures are in their own reports)"
    figures = [(caption + suffix, f"{labels[0]}/{rel}") for caption, rel in first.figures]
    notes = list(first.notes)
    if len(labels) > 1:
        notes.append(f"Pooled over {len(labels)} user layouts ({', '.join(labels)}): each table cell is the mean of "
                     "the layouts' values; each layout's own report is <layout>/report.md.")
    return ExperimentOutput(key=first.key, title=first.title, tables=tables, figures=figures, notes=notes,
                            wall_time_s=float(sum(o.wall_time_s for o in outputs.values())),
                            samples=_pool_samples(outputs))
