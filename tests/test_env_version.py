"""The env's doc page against the env: the observation table's index ranges, the spaces and the version."""

import re

import numpy as np
import pytest

from lere.config import ScenarioConfig
from lere.env import ENV_VERSION, UavCellFreeEnv, observation_layout
from lere.env import uav_env


def _table_rows() -> dict[str, tuple[str, str]]:
    """block -> (indices in M and K, indices at M=4, K=10) from the module docstring's observation table."""
    rows = re.findall(r"^``(\w+)``\s+(\S+)\s+(\d+:\d+)\s", uav_env.__doc__, flags=re.MULTILINE)
    return {name: (general, default) for name, general, default in rows}


def _value(expr: str, sizes: dict[str, int]) -> int:
    """An index of the table, a sum of terms such as ``18``, ``7K``, ``3M``, ``K`` or ``O``."""
    total = 0
    for sign, coeff, name in re.findall(r"([+-]?)(\d*)([MKO]?)", expr):
        if coeff or name:
            term = int(coeff or 1) * (sizes[name] if name else 1)
            total += -term if sign == "-" else term
    return total


@pytest.mark.parametrize("m, k", [(4, 10), (1, 2), (3, 7), (6, 20)])
def test_the_doc_tables_observation_blocks_are_the_layout(m, k):
    config = ScenarioConfig(n_uavs=m, n_ues=k)
    layout = [(name, s) for name, s in observation_layout(config) if s.stop > s.start]
    rows = _table_rows()
    assert [name for name, _ in observation_layout(ScenarioConfig())] == list(rows)
    o = UavCellFreeEnv(config).obs_dim
    for name, s in layout:
        start, stop = rows[name][0].split(":")
        sizes = {"M": m, "K": k, "O": o}
        assert (_value(start, sizes), _value(stop, sizes)) == (s.start, s.stop), name
    if (m, k) == (4, 10):
        assert all(rows[name][1] == f"{s.start}:{s.stop}" for name, s in layout)


def test_the_doc_pages_spaces_and_version_are_the_envs():
    env = UavCellFreeEnv()
    assert env.metadata["name"] == f"uav_cellfree_v{ENV_VERSION}"
    assert f"``ENV_VERSION`` = {ENV_VERSION}" in uav_env.__doc__
    assert re.search(rf"^- {ENV_VERSION} \(commit", uav_env.__doc__, flags=re.MULTILINE)
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    act, obs = env.action_space("uav_0"), env.observation_space("uav_0")
    assert (act.shape, act.dtype, float(act.low.min()), float(act.high.max())) == ((13,), np.float32, -1.0, 1.0)
    assert (obs.shape, obs.dtype) == ((100,), np.float32)
    assert env.state_space.shape == (400,)
