"""The numbers the paper reports (Section VIII), set beside ours in the report.

Only values printed in the paper's text and tables are here; the figures' curves are not
digitised. Units: S_ep in bit/s/Hz, PER_ep dimensionless, Delta in percent.
"""

from __future__ import annotations

# Table "Matched and Mismatched Test Results at N=6" (tab:cross_eval).
CROSS_EVAL: dict[str, dict[str, float | None]] = {
    "Human-IM": {"S_IM": 3.30, "S_FM": 2.05, "PER": 0.61, "drop": 37.88, "gain": None},
    "Human-FM": {"S_IM": None, "S_FM": 3.08, "PER": 0.36, "drop": None, "gain": 50.24},
    "EUREKA-IM": {"S_IM": 5.24, "S_FM": 2.81, "PER": 0.52, "drop": 46.37, "gain": None},
    "EUREKA-FM": {"S_IM": None, "S_FM": 3.73, "PER": 0.14, "drop": None, "gain": 32.74},
    "LERE-IM": {"S_IM": 6.79, "S_FM": 4.10, "PER": 0.39, "drop": 39.62, "gain": None},
    "LERE-FM": {"S_IM": None, "S_FM": 6.58, "PER": 0.04, "drop": None, "gain": 60.49},
}

# Table "Reward Structure and Feedback Ablation" (tab:ablation), FM training and FM test.
ABLATION: dict[str, dict[str, float]] = {
    "Full LERE": {"S_ep": 6.58, "PER_ep": 0.04},
    "Only Global": {"S_ep": 1.79, "PER_ep": 0.76},
    "Only Local": {"S_ep": 4.35, "PER_ep": 0.03},
    "w/o Macro": {"S_ep": 5.93, "PER_ep": 0.06},
    "w/o Micro": {"S_ep": 3.92, "PER_ep": 0.18},
    "w/o Logic": {"S_ep": 5.36, "PER_ep": 0.07},
}

# Table "Reward-Evolution Ablation" (tab:planner_context_ablation): best S_ep / PER_ep per round.
EVOLUTION_ABLATION: dict[str, dict[str, list[float]]] = {
    "LERE": {"S_ep": [2.74, 4.32, 6.58, 6.29], "PER_ep": [0.26, 0.07, 0.04, 0.04]},
    "w/o Context": {"S_ep": [2.79, 3.98, 5.84, 4.26], "PER_ep": [0.23, 0.14, 0.06, 0.08]},
}

# Section VIII-D "Efficiency Comparison".
EFFICIENCY: dict[str, dict[str, float]] = {
    "LERE": {"queries": 12, "tokens": 184_617, "executability": 90.2},
    "EUREKA": {"queries": 96, "tokens": 2_269_374, "executability": 71.4},
}

# Section VIII-C trajectory case (Figs. test-traj1/2): S_ep of one FM-executed test episode.
TRAJECTORY_S_EP: dict[str, float] = {"LERE-FM": 6.73, "LERE-IM": 4.06}

# Section IV trends (Fig. 4), as statements the flight study checks.
FLIGHT_TRENDS: tuple[str, ...] = (
    "coupled horizontal-vertical commands give larger PER than pure horizontal or pure vertical ones",
    "PER increases with the vertical displacement magnitude",
    "descent gives larger PER than ascent in coupled motion",
    "PER increases with the initial speed ||v0||",
    "PER increases with the velocity-alignment angle theta_v",
    "heading deviation increases PER",
)
