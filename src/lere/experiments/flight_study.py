"""Flight-execution errors (Fig. 4 a-c), wrapping :func:`lere.experiments.flight_errors.run_flight_error_study`."""

from __future__ import annotations

import json

from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, ReproContext, Table

__all__ = ["run"]


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.experiments.flight_errors import run_flight_error_study

    folder = ctx.out / "flight_errors"
    summary = run_flight_error_study(ctx.base.scenario.flight, ctx.preset.flight_preset, folder, seed=ctx.seed,
                                     progress=ctx.progress)
    out = ExperimentOutput(key="flight_errors", title="Quadrotor flight-execution errors (Fig. 4 a-c)")
    for png in sorted(folder.glob("*.png")):
        out.figures.append((f"Flight-error study: {png.stem.replace('_', ' ')}", f"flight_errors/{png.name}"))
    rows = []
    for trend in summary["trends"]:
        rows.append([trend["statement"], "yes" if trend["holds"] else "no", trend["evidence"]])
    out.tables.append(Table(name="flight_trends", caption="The paper's Section IV trends: does our model show them?",
                            columns=["trend (paper)", "ours", "evidence"], rows=rows))
    out.notes.append("The model is not tuned to force a trend; a 'no' is what our flight model shows with "
                     "DESIGN.md's airframe and the paper's gains.")
    out.notes.append("Paper trends: " + json.dumps(list(paper_values.FLIGHT_TRENDS)))
    return out
