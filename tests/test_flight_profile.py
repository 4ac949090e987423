"""Controller profiles (paper / px4) and their options: config semantics, the limits in closed form,
kernel = reference, the linearised loop against the issue's figures and an analytic model, step
responses, and no divergence from fast, arbitrarily-headed states."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lere.config import (FLIGHT_PROFILES, ConfigError, FlightParams, LereConfig, apply_flight_profile, load_config,
                         save_config, with_flight_profile)
from lere.flight import QuadState, execute_fm, execute_fm_reference
from lere.flight import reference as ref
from lere.flight.analysis import closed_loop_modes, step_response

PAPER = FlightParams(disturbance=False)
PX4 = FlightParams(profile="px4", disturbance=False)


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------
def test_profiles_set_the_documented_values_and_paper_is_the_default():
    assert FlightParams().profile == "paper" and LereConfig().scenario.flight.profile == "paper"
    assert (PAPER.k_le, PAPER.rate_limit, PAPER.tilt_limit) == ((1.0, 1.0, 0.91), False, "axis")
    assert (PX4.k_le, PX4.rate_limit, PX4.tilt_limit) == ((6.5, 6.5, 2.8), True, "norm")
    assert PX4.max_body_rate_deg == (220.0, 220.0, 200.0) and PX4.max_tilt_deg == PAPER.max_tilt_deg
    # every other field is the same under both profiles
    differ = {f.name for f in dataclasses.fields(FlightParams) if getattr(PAPER, f.name) != getattr(PX4, f.name)}
    assert differ == {"profile", *FLIGHT_PROFILES["px4"]}


def test_explicit_fields_win_and_switching_keeps_them():
    mine = FlightParams(profile="px4", k_le=(4.0, 4.0, 2.0))
    assert mine.k_le == (4.0, 4.0, 2.0) and mine.rate_limit is True
    back = with_flight_profile(mine, "paper")
    assert back.k_le == (4.0, 4.0, 2.0) and back.rate_limit is False and back.tilt_limit == "axis"
    assert with_flight_profile(PAPER, "px4") == PX4 and with_flight_profile(PX4, "paper") == PAPER
    cfg = apply_flight_profile(LereConfig(), "px4")
    assert cfg.scenario.flight == with_flight_profile(FlightParams(), "px4")
    assert apply_flight_profile(cfg, None) is cfg
    with pytest.raises(ConfigError, match="flight profile 'pid'"):
        with_flight_profile(PAPER, "pid")


@pytest.mark.parametrize("kwargs, field", [
    ({"profile": "betaflight"}, "profile"),
    ({"profile": 1}, "profile"),
    ({"tilt_limit": "box"}, "tilt_limit"),
    ({"rate_limit": "yes"}, "rate_limit"),
    ({"max_body_rate_deg": (220.0, 0.0, 200.0)}, r"max_body_rate_deg\[1\]"),
    ({"max_body_rate_deg": (220.0, 220.0)}, "max_body_rate_deg"),
    ({"k_le": (6.5, -1.0, 2.8)}, r"k_le\[1\]"),
])
def test_bad_profile_fields_name_the_field_and_range(kwargs, field):
    with pytest.raises(ConfigError, match=f"FlightParams.{field}"):
        FlightParams(**kwargs)


def test_toml_profile_loads_and_the_saved_config_records_it(tmp_path):
    (tmp_path / "c.toml").write_text('[scenario.flight]\nprofile = "px4"\n')
    cfg = load_config(tmp_path / "c.toml")
    assert cfg.scenario.flight == FlightParams(profile="px4")
    save_config(cfg, tmp_path / "again.toml")
    assert 'profile = "px4"' in (tmp_path / "again.toml").read_text()
    assert load_config(tmp_path / "again.toml") == cfg


# ---------------------------------------------------------------------------------------------
# The limits in closed form (reference controller; the mixer gives c back from u)
# ---------------------------------------------------------------------------------------------
def _corrections(x: np.ndarray, p: FlightParams, q_tgt: np.ndarray, psi_tgt: float) -> np.ndarray:
    """c = (c_x, c_y) of Eq. (allocation) from the unclipped motor commands: u2 - u1 = 2 c_x, u4 - u3 = 2 c_y."""
    u = ref.controller(x[None], q_tgt[None], np.array([psi_tgt]), p)[0]
    assert np.all((u > 0.0) & (u < 1.0))
    return np.array([u[1] - u[0], u[3] - u[2]]) / 2.0


def test_rate_limit_clips_the_body_rate_command():
    x = QuadState.hover([[0.0, 0.0, 100.0]], PX4).x[0].copy()
    x[6] = -1.0                                     # roll error 1 rad: K_le e = 6.5 rad/s > 220 deg/s
    for p, expected in ((PX4, math.radians(220.0)), (dataclasses.replace(PX4, rate_limit=False), 6.5)):
        x[9] = expected - 0.2                       # rolling near the command keeps u inside [0, 1]
        c = _corrections(x, p, x[0:3], 0.0)
        omega_d = c[0] / p.k_lar[0] + x[9]
        assert omega_d == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("mode", ["norm", "axis"])
def test_tilt_cap_per_axis_or_on_the_norm(mode):
    p = FlightParams(tilt_limit=mode, disturbance=False)      # paper gains: c stays inside [0, 1]
    x = QuadState.hover([[0.0, 0.0, 100.0]], p).x[0].copy()
    x[3:5] = [-20.0, -10.0]                             # velocity error (20, 10) m/s: both references saturate
    c = _corrections(x, p, x[0:3], 0.0)
    phi_d, theta_d = c[0] / (p.k_lar[0] * p.k_le[0]), c[1] / (p.k_lar[1] * p.k_le[1])
    raw = np.array([-p.k_vel_xy[1] * 10.0, p.k_vel_xy[0] * 20.0])   # (-e_y, e_x) in the body frame at yaw 0
    cap = math.radians(p.max_tilt_deg)
    want = raw * cap / np.hypot(*raw) if mode == "norm" else np.clip(raw, -cap, cap)
    np.testing.assert_allclose([phi_d, theta_d], want, rtol=1e-9)


def test_norm_cap_bounds_the_flown_tilt_and_axis_cap_does_not():
    q0 = np.array([[0.0, 0.0, 100.0]])
    tilt = {}
    for mode in ("norm", "axis"):
        p = dataclasses.replace(PX4, tilt_limit=mode)
        _, traj = execute_fm(QuadState.hover(q0, p), q0 + [50.0, 50.0, 0.0], p, record=True)
        tilt[mode] = np.degrees(np.hypot(traj.attitude[:, 0, 0], traj.attitude[:, 0, 1])).max()
    assert tilt["norm"] < 35.5 and tilt["axis"] > 45.0


# ---------------------------------------------------------------------------------------------
# Kernel = reference
# ---------------------------------------------------------------------------------------------
def _hard_states(rng: np.random.Generator, b: int, p: FlightParams) -> tuple[QuadState, np.ndarray]:
    """Fast, tilted, spinning states with far targets: every cap and limit is active at some point."""
    x = np.zeros((b, 12))
    x[:, 0:3] = rng.uniform([0, 0, 60], [1000, 1000, 190], (b, 3))
    x[:, 3:6] = rng.uniform(-10, 10, (b, 3))
    x[:, 6:8] = rng.uniform(-0.8, 0.8, (b, 2))
    x[:, 8] = rng.uniform(-math.pi, math.pi, b)
    x[:, 9:12] = rng.uniform(-3, 3, (b, 3))
    rotor = p.hover_rotor_speed + rng.uniform(-60, 60, (b, 4))
    return QuadState(x, rotor), x[:, 0:3] + rng.uniform([-50, -50, -30], [50, 50, 30], (b, 3))


@pytest.mark.parametrize("params", [
    FlightParams(profile="px4"),
    FlightParams(rate_limit=True, max_body_rate_deg=(20.0, 20.0, 15.0)),
    FlightParams(tilt_limit="norm", max_tilt_deg=20.0),
    FlightParams(profile="px4", tilt_limit="axis", max_body_rate_deg=(90.0, 120.0, 60.0)),
])
def test_compiled_matches_numpy_reference_under_the_new_options(params):
    rng = np.random.default_rng(21)
    state, targets = _hard_states(rng, 8, params)
    fast, tf = execute_fm(state, targets, params, n_steps=600, rng=np.random.default_rng(3), record=True)
    slow, ts = execute_fm_reference(state, targets, params, n_steps=600, rng=np.random.default_rng(3), record=True)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.rotor, slow.rotor, rtol=1e-10)
    np.testing.assert_allclose(tf.attitude, ts.attitude, rtol=0, atol=1e-10)
    # the options matter on these states: the same run without them ends elsewhere
    plain = dataclasses.replace(params, rate_limit=False, tilt_limit="axis", max_tilt_deg=35.0)
    other, _ = execute_fm(state, targets, plain, n_steps=600, rng=np.random.default_rng(3))
    assert np.abs(other.x - fast.x).max() > 1e-3


# ---------------------------------------------------------------------------------------------
# Linearised closed loop
# ---------------------------------------------------------------------------------------------
def _hand_linearised(p: FlightParams, channel: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of a channel about hover, derived by hand from the model's equations (not from its code).

    Horizontal x: [q_x, v_x, theta, omega_y, r_p], r_p = (w4 - w3) / sqrt 2; v_x' = g theta, theta' =
    omega_y, omega_y' = 2 sqrt2 L C_T w0 r_p / J_y, r_p' = (sqrt2 C_w c_y - r_p) / T_m with
    c_y = K_lar (K_le (K_vel (K_pos (x_t - q_x) - v_x) - theta) - omega_y). Vertical: [q_z, v_z, r_c],
    r_c = sum(w) / 2; v_z' = 4 C_T w0 r_c / m, r_c' = (2 C_w K_vel,z (K_pos,z (z_t - q_z) - v_z) - r_c) / T_m.
    """
    w0, tm, cw, r2 = p.hover_rotor_speed, p.motor_time_constant, p.throttle_gain, math.sqrt(2.0)
    if channel == "horizontal":
        kp, kv, kle, klar = p.k_pos[0], p.k_vel_xy[0], p.k_le[1], p.k_lar[1]
        g = r2 * cw * klar / tm                     # r_p' per unit of K_le (...) - omega_y
        a = np.array([[0, 1, 0, 0, 0], [0, 0, p.gravity, 0, 0], [0, 0, 0, 1, 0],
                      [0, 0, 0, 0, 2 * r2 * p.arm_length * p.thrust_coeff * w0 / p.inertia[1]],
                      [-g * kle * kv * kp, -g * kle * kv, -g * kle, -g, -1 / tm]])
        b = np.array([0, 0, 0, 0, g * kle * kv * kp])
    else:
        kp, kv = p.k_pos[2], p.k_vel_z
        g = 2 * cw * kv / tm
        a = np.array([[0, 1, 0], [0, 0, 4 * p.thrust_coeff * w0 / p.mass], [-g * kp, -g, -1 / tm]])
        b = np.array([0, 0, g * kp])
    c = np.zeros(len(b))
    c[0] = 1.0
    return a.astype(float), b.astype(float), c


def test_paper_horizontal_poles_match_the_stated_figures():
    m = closed_loop_modes(PAPER)["horizontal"]
    dom = sorted(m.dominant, key=lambda z: (abs(z.imag), z.real))
    assert len(dom) == 3
    assert dom[0] == pytest.approx(-0.475, abs=0.005)
    assert dom[2].real == pytest.approx(-0.25, abs=0.01) and abs(dom[2].imag) == pytest.approx(1.37, abs=0.01)
    assert m.damping == pytest.approx(0.18, abs=0.005)


@pytest.mark.parametrize("params", [PAPER, PX4, FlightParams(k_le=(3.0, 3.0, 1.0), k_lar=(0.4, 0.4, 0.25))])
@pytest.mark.parametrize("channel", ["horizontal", "vertical"])
def test_numerical_linearisation_matches_the_hand_derived_model(params, channel):
    m = closed_loop_modes(params)[channel]
    a, b, c = _hand_linearised(params, channel)
    want = np.linalg.eigvals(a)
    assert len(m.poles) == len(want)
    for z in want:
        assert min(abs(z - q) for q in m.poles) < 1e-5 * max(1.0, abs(z))
    gain = abs(c @ np.linalg.solve(1j * m.bandwidth * np.eye(len(b)) - a, b))
    assert gain == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-6)
    # the rate loop and rotor lag are an order of magnitude faster than the dominant poles
    assert min(abs(z) for z in m.poles if z not in m.dominant) > 5.0 * max(abs(z) for z in m.dominant)


def test_px4_damps_the_horizontal_loop_and_leaves_the_vertical_one_alone():
    paper, px4 = closed_loop_modes(PAPER), closed_loop_modes(PX4)
    assert px4["horizontal"].damping > 0.9 > 0.2 > paper["horizontal"].damping
    np.testing.assert_allclose(px4["vertical"].poles, paper["vertical"].poles, rtol=1e-6)


def test_analysis_rejects_bad_input():
    with pytest.raises(ValueError, match="params"):
        closed_loop_modes({"profile": "px4"})
    with pytest.raises(ValueError, match="distance"):
        step_response(PX4, distance=-1.0)
    with pytest.raises(ValueError, match="band"):
        step_response(PX4, band=float("nan"))


# ---------------------------------------------------------------------------------------------
# Step responses
# ---------------------------------------------------------------------------------------------
def test_px4_1m_step_overshoots_under_1pct_and_settles_within_2pct_before_9s():
    q0 = np.array([[10.0, 20.0, 100.0]])
    _, traj = execute_fm(QuadState.hover(q0, PX4), q0 + [1.0, 0.0, 0.0], PX4, n_steps=4000, record=True)
    x = traj.position[:, 0, 0] - q0[0, 0]
    assert x.max() < 1.01
    outside = np.flatnonzero(np.abs(x - 1.0) > 0.02)
    assert traj.t[outside[-1] + 1] < 9.0
    measured = step_response(PX4)
    assert measured.overshoot == pytest.approx(max(0.0, x.max() - 1.0), abs=1e-12)
    assert measured.settling_time == pytest.approx(traj.t[outside[-1] + 1])


def test_paper_1m_step_is_slower_to_settle():
    # the lightly damped pair rings: the paper gains miss the px4 bound the test above enforces
    assert step_response(PAPER).settling_time > 9.0


# ---------------------------------------------------------------------------------------------
# No divergence
# ---------------------------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(st.sampled_from(["paper", "px4"]), st.floats(0.0, 12.0), st.floats(-math.pi, math.pi),
       st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi), st.floats(-0.5, 0.5),
       st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-30, 30)))
def test_no_divergence_from_fast_states_with_any_heading(profile, speed, v_az, v_el, yaw, tilt, move):
    p = FlightParams(profile=profile, disturbance=False)
    q0 = np.array([[500.0, 500.0, 120.0]])
    x = QuadState.hover(q0, p, yaw=yaw).x.copy()
    x[0, 3:6] = speed * np.array([math.cos(v_az) * math.cos(v_el / 2), math.sin(v_az) * math.cos(v_el / 2),
                                  math.sin(v_el / 2)])
    x[0, 6:8] = tilt
    final, traj = execute_fm(QuadState(x, np.full((1, 4), p.hover_rotor_speed)), q0 + np.asarray(move), p,
                             n_steps=4000, record=True)
    assert np.all(np.isfinite(final.x))
    assert np.degrees(np.abs(traj.attitude[:, 0, 0:2])).max() < 60.0
    # after 20 s (a 30 m descent at the 2 m/s cap takes 15) the UAV is near its target and slow
    assert np.linalg.norm(final.position - (q0 + np.asarray(move))) < 5.0
    assert np.linalg.norm(final.velocity) < 3.0


# ---------------------------------------------------------------------------------------------
# Command line: --flight-profile reaches the config each command runs and records
# ---------------------------------------------------------------------------------------------
def test_cli_flight_profile_reaches_train_evaluate_evolve_and_reproduce(tmp_path, capsys):
    import json
    import tomllib

    from lere.cli import build_parser, main
    from lere.cli.evolve import _config

    run = tmp_path / "run"
    assert main(["train", "--preset", "smoke", "--episodes", "1", "--motion", "fm", "--flight-profile", "px4",
                 "--out", str(run), "--no-progress"]) == 0
    stored = tomllib.loads((run / "config.toml").read_text())["scenario"]["flight"]
    assert stored["profile"] == "px4" and stored["k_le"] == [6.5, 6.5, 2.8]
    assert main(["train", "--resume", str(run), "--flight-profile", "paper"]) == 2
    assert "--flight-profile" in capsys.readouterr().err
    assert main(["evaluate", str(run), "--flight-profile", "paper"]) == 2
    assert "--flight-profile" in capsys.readouterr().err
    assert main(["evaluate", "--policy", "hover", "--motion", "fm", "--episodes", "1", "--realizations", "4",
                 "--flight-profile", "px4", "--out", str(tmp_path / "ev"), "--no-progress"]) == 0
    assert json.loads((tmp_path / "ev" / "results_N6.json").read_text())["flight_profile"] == "px4"

    args = build_parser("evolve").parse_args(["evolve", "--flight-profile", "px4", "--out", str(tmp_path / "e")])
    assert _config(args).scenario.flight == FlightParams(profile="px4")
    assert main(["evolve", "--resume", str(tmp_path / "e"), "--flight-profile", "px4"]) == 2
    assert "--flight-profile" in capsys.readouterr().err

    rep = tmp_path / "rep"
    assert main(["reproduce", "--preset", "smoke", "--only", "flight_errors", "--flight-profile", "px4",
                 "--out", str(rep), "--no-progress"]) == 0
    assert json.loads((rep / "reproduce.json").read_text())["config"]["scenario"]["flight"]["profile"] == "px4"
    md = (rep / "report.md").read_text()
    assert "| trend (paper) | paper | ours-paper | ours-px4 |" in md and "| px4 | horizontal |" in md
