"""ue_layout = "fixed" keeps one user layout across episodes; "episode" draws a new one each time."""

from __future__ import annotations

import numpy as np
import pytest

from lere.config import ConfigError, LereConfig, ScenarioConfig, config_from_dict, config_to_dict
from lere.env import UavCellFreeEnv
from lere.env.uav_env import fixed_ue_layout

FAST = {"episode_length": 3, "se_window": 1, "radio": {"realizations": 8, "eval_realizations": 8}}


def _scenario(**over) -> ScenarioConfig:
    return config_from_dict(ScenarioConfig, {**FAST, **over})


def _episode(config: ScenarioConfig, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    env = UavCellFreeEnv(config, motion="fm")
    env.reset_arrays(seed=seed)
    ue, q0 = env.ue_positions.copy(), env.uav_positions
    done = False
    while not done:
        _, _, done, _ = env.step_arrays(np.zeros((env.n_agents, env.action_dim)))
    return ue, q0, env.episode_metrics()["S_ep"]


def test_fixed_layout_is_the_same_in_every_episode_and_only_the_layout_changes():
    fixed = _scenario(ue_layout="fixed", layout_seed=3)
    ue_a, q_a, _ = _episode(fixed, seed=1)
    ue_b, q_b, _ = _episode(fixed, seed=2)
    np.testing.assert_array_equal(ue_a, ue_b)
    np.testing.assert_array_equal(ue_a[:, :2], fixed_ue_layout(fixed))
    assert not np.allclose(q_a, q_b)                                  # initial UAV states still vary
    # the other random streams are those of ue_layout = "episode": same initial states for the same seed
    _, q_episode, _ = _episode(_scenario(), seed=1)
    np.testing.assert_array_equal(q_a, q_episode)


def test_layout_seed_picks_the_layout_and_episode_layouts_vary():
    a = fixed_ue_layout(_scenario(ue_layout="fixed", layout_seed=0))
    b = fixed_ue_layout(_scenario(ue_layout="fixed", layout_seed=1))
    assert not np.allclose(a, b)
    assert a.shape == (10, 2) and np.all((a >= 0) & (a <= 1000))
    ue_1, _, _ = _episode(_scenario(), seed=1)
    ue_2, _, _ = _episode(_scenario(), seed=2)
    assert not np.allclose(ue_1, ue_2)


def test_reset_option_still_overrides_a_fixed_layout():
    env = UavCellFreeEnv(_scenario(ue_layout="fixed"), motion="im")
    layout = np.full((10, 2), 500.0)
    env.reset_arrays(seed=0, options={"ue_positions": layout})
    np.testing.assert_array_equal(env.ue_positions[:, :2], layout)


def test_layout_fields_round_trip_and_validate():
    cfg = LereConfig(scenario=_scenario(ue_layout="fixed", layout_seed=7))
    back = config_from_dict(LereConfig, config_to_dict(cfg))
    assert back.scenario.ue_layout == "fixed" and back.scenario.layout_seed == 7
    with pytest.raises(ConfigError, match="ue_layout"):
        _scenario(ue_layout="per-run")
    with pytest.raises(ConfigError, match="layout_seed"):
        _scenario(layout_seed=-1)


def test_cli_layout_flags_reach_the_run_config_and_are_refused_where_the_run_decides(tmp_path, capsys):
    from lere.cli import main
    from lere.config import load_config

    run = tmp_path / "run"
    assert main(["train", "--preset", "smoke", "--episodes", "1", "--ue-layout", "fixed", "--layout-seed", "4",
                 "--out", str(run), "--no-progress"]) == 0
    stored = load_config(run / "config.toml").scenario
    assert (stored.ue_layout, stored.layout_seed) == ("fixed", 4)
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--ue-layout", "episode"]) == 2
    assert "--ue-layout" in capsys.readouterr().err
    assert main(["evaluate", str(run), "--layout-seed", "1", "--episodes", "1"]) == 2
    assert "--layout-seed" in capsys.readouterr().err
    with pytest.raises(SystemExit) as bad:                              # argparse names the allowed choices
        main(["train", "--preset", "smoke", "--ue-layout", "sometimes", "--out", str(tmp_path / "x")])
    assert bad.value.code == 2 and "choose from 'episode', 'fixed'" in capsys.readouterr().err
