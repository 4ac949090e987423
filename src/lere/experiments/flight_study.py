"""Flight-execution errors (Fig. 4 a-c) under both controller profiles, side by side, wrapping
:func:`lere.experiments.flight_errors.run_flight_error_study` (one study folder per profile)."""

from __future__ import annotations

import json

from lere.config import FLIGHT_PROFILES, with_flight_profile
from lere.experiments import paper_values
from lere.experiments.core import ExperimentOutput, ReproContext, Table

__all__ = ["run"]


def _verdict(trend: dict) -> str:
    frac = trend["fraction_agreeing"]
    return ("yes" if trend["holds"] else "no") + ("" if frac is None else f" ({100 * frac:.0f}%)")


def run(ctx: ReproContext) -> ExperimentOutput:
    from lere.experiments.flight_errors import modes_line, run_flight_error_study

    folder = ctx.out / "flight_errors"
    summaries = {name: run_flight_error_study(with_flight_profile(ctx.base.scenario.flight, name),
                                              ctx.preset.flight_preset, folder / name, seed=ctx.seed,
                                              progress=ctx.progress)
                 for name in FLIGHT_PROFILES}
    out = ExperimentOutput(key="flight_errors", title="Quadrotor flight-execution errors (Fig. 4 a-c)")
    for name in summaries:
        out.figures.append((f"Flight-error study, profile {name}", f"flight_errors/{name}/fig4_flight_errors.png"))
    paper, px4 = summaries["paper"], summaries["px4"]
    rows = []
    for t_paper, t_px4 in zip(paper["trends"], px4["trends"]):
        rows.append([t_paper["statement"], "yes", _verdict(t_paper), _verdict(t_px4)])
    n = len(rows)
    for label, key in (("trends shown (of the rows above)", "trends"),
                       ("trends shown with |dz| <= 15 m only (the paper's Fig. 4a range)", "trends_dz15")):
        rows.append([label, str(n), *(str(sum(t["holds"] for t in s[key])) for s in (paper, px4))])
    out.tables.append(Table(
        name="flight_trends", caption="The paper's Section IV trends: does our model show them, with the paper's "
        "literal gains and with the PX4-like attitude loop? (share of the pairwise comparisons that agree; 'yes' "
        ">= 80 %)", columns=["trend (paper)", "paper", "ours-paper", "ours-px4"], rows=rows))
    modes = []
    for name, s in summaries.items():
        for m in s["loop_modes"].values():
            poles = modes_line(m).split("dominant poles ")[1].split(" 1/s")[0]
            modes.append([name, m["channel"], poles, round(m["damping"], 3), round(m["natural_frequency_rad_s"], 3),
                          round(m["bandwidth_rad_s"], 3)])
    out.tables.append(Table(
        name="flight_loop_modes", caption="Closed loop linearised about hover: dominant poles [1/s], damping ratio, "
        "natural frequency and -3 dB bandwidth of the target-to-position (yaw) response [rad/s]",
        columns=["profile", "channel", "dominant poles", "damping", "natural freq.", "bandwidth"], rows=modes))
    steps = []
    for name, s in summaries.items():
        st, mv = s["step_1m"], s["step_50m"]
        settle = "--" if st["settling_time_s"] is None else round(st["settling_time_s"], 2)
        steps.append([name, round(100 * st["overshoot"], 2), settle, round(mv["position_error_m"], 2),
                      round(mv["speed_mps"], 2)])
    out.tables.append(Table(
        name="flight_steps", caption="1 m horizontal step from hover (overshoot, time to stay within 2 %) and a 50 m "
        "move after one slot (distance to the target, speed)",
        columns=["profile", "1 m overshoot [%]", "1 m settling [s]", "50 m error [m]", "50 m speed [m/s]"],
        rows=steps))
    out.notes.append("Nothing is tuned to force a trend. 'paper' reads the gain table literally (K_le = 1 1/s: the "
                     "attitude loop is slower than the velocity loop it serves, so translation is under-damped); "
                     "'px4' keeps every other gain and cap and uses PX4's attitude gains, body-rate limits and "
                     "tilt-norm cap. The learner and the other experiments use the configured profile "
                     f"({ctx.base.scenario.flight.profile!r}).")
    out.notes.append("Paper trends: " + json.dumps(list(paper_values.FLIGHT_TRENDS)))
    return out
