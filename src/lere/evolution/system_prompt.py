"""The designer's view of the task, generated from the code itself so that it never drifts.

The system message is the role and task description (values from the actual :class:`ScenarioConfig`),
the environment context (the action mapping and observation layout from the env modules' docs and
the actual layout, every :class:`~lere.record.StepRecord` field with its docstring, the ``ctx.c``
component library with its docstrings and the library's source) and the hybrid reward structure
with a real, screened reward as the example.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from functools import cache

from lere.config import ScenarioConfig

__all__ = ["EXAMPLE_REWARD", "step_record_fields", "component_docs", "component_source", "agent_interface",
           "metrics_text", "system_message"]

EXAMPLE_REWARD: str = "human"
"""the named reward shown as the example of a valid module (a baseline, not a hint at the answer)"""


@cache
def step_record_fields() -> tuple[tuple[str, str, str], ...]:
    """(name, annotation, docstring) of every StepRecord field, read from its source."""
    from lere import record

    tree = ast.parse(textwrap.dedent(inspect.getsource(record.StepRecord)))
    body = tree.body[0].body
    out = []
    for node, nxt in zip(body, [*body[1:], None]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            doc = ""
            if (isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                    and isinstance(nxt.value.value, str)):
                doc = " ".join(nxt.value.value.split())
            out.append((node.target.id, ast.unparse(node.annotation), doc))
    if not out:
        raise RuntimeError("StepRecord has no annotated fields: lere.record changed shape")
    return tuple(out)


@cache
def component_docs() -> tuple[tuple[str, str], ...]:
    """(name, first docstring paragraph) of every ``ctx.c`` component."""
    from lere.rewards.reward_context import COMPONENT_NAMES, ComponentLibrary

    return tuple((name, " ".join((inspect.getdoc(getattr(ComponentLibrary, name)) or "").split("\n\n")[0].split()))
                 for name in COMPONENT_NAMES)


@cache
def component_source() -> str:
    """Source of the component functions (the module's code after its docstring and imports)."""
    from lere.rewards import components

    source = inspect.getsource(components)
    tree = ast.parse(source)
    lines = source.splitlines()
    keep = [node for node in tree.body
            if not (isinstance(node, (ast.Import, ast.ImportFrom))
                    or (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant))
                    or (isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__"
                                                              for t in node.targets)))]
    start = min(min([n.lineno, *(d.lineno for d in getattr(n, "decorator_list", ()))]) for n in keep)
    return "\n".join(lines[start - 1:]).strip("\n")


def agent_interface(scenario: ScenarioConfig) -> dict[str, str]:
    """What an agent acts with and sees: the action-mapping and observation docs, the actual layout."""
    from lere.env import actions, observation

    layout = observation.observation_layout(scenario)
    blocks = ", ".join(f"{name} ({sl.stop - sl.start})" for name, sl in layout)
    return {"action_mapping": inspect.getdoc(actions).strip(), "obs_dim": str(observation.observation_dim(scenario)),
            "obs_blocks": blocks, "observation_doc": inspect.getdoc(observation).strip()}


def metrics_text(scenario: ScenarioConfig) -> str:
    """The two task metrics, with the configured window."""
    return (f"- S_ep: the users' average downlink SE over the last {scenario.se_window} slots of an episode "
            "[bit/s/Hz] (higher is better; the primary metric);\n"
            f"- PER_ep: the position-error ratio ||q_act - q_tgt|| / ||q_tgt - q_0|| averaged over all UAVs "
            "and slots (lower is better).")


def _motion_text(motion: str) -> str:
    if motion == "fm":
        return ("flight-control model (FM): a cascaded quadrotor controller with 6-DoF dynamics runs for a "
                "finite horizon per slot, and the UAV's residual velocity and attitude carry into the next slot")
    if motion == "im":
        return "ideal-motion model (IM): the UAV is placed exactly at its target"
    raise ValueError(f"motion must be 'fm' or 'im', got {motion!r}")


def system_message(scenario: ScenarioConfig, motion: str = "fm") -> str:
    """Role, task, environment context and reward structure: the system message of every request."""
    from lere.evolution.prompts import fill
    from lere.rewards import NAMED_REWARDS

    step_fields = "\n".join(f"- ctx.{name} ({ann}): {doc}" for name, ann, doc in step_record_fields())
    components = "\n".join(f"- ctx.c.{name}: {doc}" for name, doc in component_docs())
    dq = scenario.max_displacement
    parts = [
        fill("system", n_uavs=scenario.n_uavs, n_ues=scenario.n_ues, n_antennas=scenario.radio.n_antennas,
             area_x=f"{scenario.area_size[0]:g}", area_y=f"{scenario.area_size[1]:g}",
             episode_length=scenario.episode_length, max_displacement=f"({dq[0]:g}, {dq[1]:g}, {dq[2]:g})",
             altitude_low=f"{scenario.altitude_range[0]:g}", altitude_high=f"{scenario.altitude_range[1]:g}",
             motion_description=_motion_text(motion), d_min=f"{scenario.min_separation:g}",
             metrics=metrics_text(scenario)),
        fill("environment", step_fields=step_fields, component_list=components,
             component_source=component_source(), **agent_interface(scenario)),
        fill("reward_structure", example_reward=NAMED_REWARDS[EXAMPLE_REWARD].strip("\n"),
             output_contract=fill("output_contract")),
    ]
    return "\n\n".join(part.strip("\n") for part in parts) + "\n"
