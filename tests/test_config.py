"""Configuration: defaults match the paper's table, TOML round-trips, bad values name the field."""

import math

import pytest
from hypothesis import given, strategies as st

from lere.config import (ConfigError, FlightParams, LereConfig, MaddpgConfig, RadioParams, ScenarioConfig,
                         config_from_dict, load_config, save_config)


def test_defaults_match_paper_table():
    f = FlightParams()
    assert (f.gravity, f.n_steps, f.step_size) == (9.8, 1200, 0.005)
    assert f.inertia == (1.75e-2, 1.75e-2, 3.18e-2) and f.rotor_inertia == 9.90e-5
    assert (f.thrust_coeff, f.torque_coeff, f.throttle_gain, f.speed_bias) == (1.25e-5, 1.63e-7, 685.0, 166.0)
    assert f.k_pos == (0.42, 0.42, 0.65) and f.k_vel_xy == (0.22, 0.22) and f.k_vel_z == 0.33
    assert f.k_le == (1.0, 1.0, 0.91) and f.k_lar == (0.25, 0.25, 0.25)
    r = RadioParams()
    assert (r.n_antennas, r.max_power, r.ul_power, r.coherence_block, r.n_pilots) == (6, 0.4, 0.2, 200, 2)
    assert (r.los_a, r.los_b, r.excess_loss_los_db, r.excess_loss_nlos_db) == (9.61, 0.16, 1.0, 20.0)
    assert math.isclose(r.wavelength, 0.15)
    s = ScenarioConfig()
    assert (s.n_uavs, s.n_ues, s.episode_length) == (4, 10, 100)
    # the paper's MADDPG (Table) is MaddpgConfig.paper_maddpg(); the default learner keeps its networks and rates
    m = MaddpgConfig.paper_maddpg()
    assert m.learner == "paper" and m.hidden == (256, 256)
    assert (m.lr_actor, m.lr_critic, m.gamma, m.tau) == (3e-4, 1e-3, 0.99, 0.001)
    assert (m.buffer_size, m.batch_size) == (50_000, 128)
    d = LereConfig().maddpg
    assert d.learner == "shared" and d.hidden == m.hidden and (d.lr_actor, d.lr_critic) == (m.lr_actor, m.lr_critic)


def test_derived_quantities_closed_form():
    f = FlightParams()
    # u_ff = (sqrt(m g / (4 C_T)) - w_b) / C_w  (docs/design.md: about 0.549)
    assert f.hover_throttle == pytest.approx((math.sqrt(1.5 * 9.8 / 5e-5) - 166.0) / 685.0)
    assert f.hover_throttle == pytest.approx(0.549, abs=1e-3)
    assert f.horizon == pytest.approx(6.0)
    # sigma^2 = -174 + 10 log10(20e6) + 7 dBm
    assert RadioParams().noise_power == pytest.approx(10 ** ((-174 + 10 * math.log10(20e6) + 7 - 30) / 10))


def test_toml_round_trip(tmp_path):
    cfg = config_from_dict(LereConfig, {"scenario": {"n_uavs": 3, "flight": {"mass": 2}, "radio": {"n_antennas": 8}}})
    save_config(cfg, tmp_path / "c.toml")
    assert load_config(tmp_path / "c.toml") == cfg
    assert load_config(None) == LereConfig()


@pytest.mark.parametrize("cls, kwargs, field", [
    (FlightParams, {"mass": -1.0}, "mass"),
    (FlightParams, {"step_size": 0.0}, "step_size"),
    (FlightParams, {"n_steps": 0}, "n_steps"),
    (FlightParams, {"k_pos": (0.42, float("nan"), 0.65)}, "k_pos[1]"),
    (FlightParams, {"k_le": (1.0, 1.0)}, "k_le"),
    (FlightParams, {"disturbance": 1}, "disturbance"),
    (RadioParams, {"n_antennas": 0}, "n_antennas"),
    (RadioParams, {"max_power": float("inf")}, "max_power"),
    (ScenarioConfig, {"n_uavs": 2.5}, "n_uavs"),
    (ScenarioConfig, {"altitude_range": (200.0, 50.0)}, "altitude_range"),
    (ScenarioConfig, {"n_ues": 1}, "n_pilots"),
    (ScenarioConfig, {"ue_order": "nearest"}, "ue_order"),
    (MaddpgConfig, {"batch_size": -5}, "batch_size"),
    (MaddpgConfig, {"hidden": (256, 0)}, "hidden"),
    (MaddpgConfig, {"gamma": 1.5}, "gamma"),
    (MaddpgConfig, {"reward_scale": 0.0}, "reward_scale"),
    (MaddpgConfig, {"noise_std_start": 0.1, "noise_std_end": 0.2}, "noise_std_end"),
])
def test_bad_values_name_the_field(cls, kwargs, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        cls(**kwargs)


def test_unknown_and_mistyped_toml_keys(tmp_path):
    (tmp_path / "bad.toml").write_text("[scenario.flight]\nmas = 1.0\n")
    with pytest.raises(ConfigError, match="mas"):
        load_config(tmp_path / "bad.toml")
    (tmp_path / "bad2.toml").write_text("[scenario]\nn_uavs = '4'\n")
    with pytest.raises(ConfigError, match="n_uavs"):
        load_config(tmp_path / "bad2.toml")
    (tmp_path / "bad3.toml").write_text("[scenario\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(tmp_path / "bad3.toml")
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.toml")
    (tmp_path / "bad4.toml").write_text("[scenario.radio]\nn_antennas = 0\n[scenario]\nn_uavs = 4\n")
    with pytest.raises(ConfigError, match=r"bad4.toml': \[scenario.radio\] n_antennas = 0 is outside the allowed "
                                          r"range \[1, 256\]$"):  # the file's own words, not RadioParams.n_antennas
        load_config(tmp_path / "bad4.toml")


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_mass_accepts_exactly_positive_finite(value):
    if math.isfinite(value) and value > 0 and FlightParams().thrust_coeff * 4 * (685 + 166) ** 2 > value * 9.8:
        assert FlightParams(mass=value).mass == value
    else:
        with pytest.raises(ConfigError, match="mass|hover"):
            FlightParams(mass=value)


def test_argument_checks_refuse_bools_and_take_numpy_numbers():
    import numpy as np

    from lere.config import is_integer, is_real

    assert is_integer(3) and is_integer(np.int64(3), 0) and is_integer(64, 1, 64)
    assert not any([is_integer(True), is_integer(3.0), is_integer(-1, 0), is_integer(65, 1, 64), is_integer("3")])
    assert is_real(0.5) and is_real(np.float32(1.0)) and is_real(2)
    assert not any([is_real(False), is_real(float("nan")), is_real(float("inf")), is_real("1")])
