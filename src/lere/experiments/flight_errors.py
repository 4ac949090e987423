"""The flight-execution-error study of Section IV (the data behind Fig. 4 (a)-(c)).

Every point of panels (b) and (c) is the mean PER = ||q_act - q_tgt|| / ||q_tgt - q_0|| over ``directions``
random horizontal directions of the move (azimuth uniform in [0, 2 pi), with the sides of the initial velocity and
of the heading deviation drawn at random), after one FM slot of
T_f = N_f h from the configured FlightParams (its controller ``profile`` included), with the
disturbances off (docs/design.md: exactly zero for this study) so that each curve shows the deterministic
dynamics and controller only. The summary also gives the closed-loop poles, damping and bandwidth of
the profile (:mod:`lere.flight.analysis`), a 1 m step response and a 50 m move.

The paper does not give the exact setup of Fig. 4; the choices here (documented in the summary):

(a) from level hover, facing the target (no heading deviation; one run per point, along +x: facing its move, the
    UAV's PER is the same in every direction, since the dynamics are invariant under rotations about z):
    horizontal displacement dxy in [0, 50] m and vertical displacement dz in {0, +-5, +-10, +-15, +-20, +-30} m
    (point (0, 0) left out); beyond +-15 m the climb / descent caps limit the vertical move within the slot.
(b) a 30 m horizontal move, initial velocity at theta_v = 90 deg from the desired direction (side
    randomised), speed ||v0|| in [0, 10] m/s; solid: heading along the move; dashed: heading
    deviation 90 deg (side randomised). The UAV starts level with rotors at hover speed.
(c) the same move with ||v0|| = 5 m/s and theta_v in [0, 180] deg, without / with the 90 deg deviation.

The summary says, for each trend the paper states, whether this model shows it (the fraction of
the pairwise comparisons that go the paper's way), on the whole grid and on |dz| <= 15 m; "coupled
> pure" is checked against pure horizontal and pure vertical moves separately. Nothing is tuned to
make a trend appear.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lere.config import FlightParams, config_to_dict, is_integer
from lere.io import atomic_write, atomic_write_json, atomic_write_text
from lere.presets import get_preset

__all__ = ["run_flight_error_study", "PRESETS", "StudyPreset", "modes_line"]


@dataclass(frozen=True)
class StudyPreset:
    """Grids and sample counts of one study size."""

    directions: int
    dxy: tuple[float, ...]
    dz: tuple[float, ...]
    speeds: tuple[float, ...]
    theta_v_deg: tuple[float, ...]
    move_xy: float = 30.0
    fixed_theta_v_deg: float = 90.0
    fixed_speed: float = 5.0
    heading_deviation_deg: float = 90.0


_DZ = (-30.0, -20.0, -15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 30.0)
_DZ_PAPER_RANGE = 15.0     # |dz| of the paper's Fig. 4a; the summary's trends_dz15 use only these rows
_QUICK = StudyPreset(directions=48, dxy=tuple(np.arange(0.0, 50.1, 5.0)), dz=_DZ, speeds=tuple(np.arange(0.0, 10.1, 1.0)),
                     theta_v_deg=tuple(np.arange(0.0, 180.1, 15.0)))
PRESETS: dict[str, StudyPreset] = {
    "smoke": StudyPreset(directions=3, dxy=(0.0, 10.0, 30.0, 50.0), dz=(-10.0, 0.0, 10.0),
                         speeds=(0.0, 5.0, 10.0), theta_v_deg=(0.0, 90.0, 180.0)),
    "quick": _QUICK,
    # the standard reproduction runs the quick grids (ReproducePreset.flight_preset)
    "standard": _QUICK,
    "paper": StudyPreset(directions=400, dxy=tuple(np.arange(0.0, 50.1, 2.5)), dz=_DZ,
                         speeds=tuple(np.arange(0.0, 10.1, 0.5)), theta_v_deg=tuple(np.arange(0.0, 180.1, 7.5))),
}

_ALTITUDE = 100.0          # start altitude [m]: far from any floor or ceiling of Q


def _per_batch(params: FlightParams, move: np.ndarray, v0: np.ndarray, yaw0: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """PER and end-of-slot speed [m/s] of one FM slot for UAVs starting at (0, 0, _ALTITUDE) with
    velocity v0 and yaw yaw0."""
    from lere.flight import QuadState, execute_fm

    b = move.shape[0]
    q0 = np.tile([0.0, 0.0, _ALTITUDE], (b, 1))
    base = QuadState.hover(q0, params, yaw=yaw0)
    x = base.x.copy()
    x[:, 3:6] = v0
    final, _ = execute_fm(QuadState(x, base.rotor), q0 + move, params)
    per = np.linalg.norm(final.position - (q0 + move), axis=1) / np.linalg.norm(move, axis=1)
    return per, np.linalg.norm(final.velocity, axis=1)


def _stats(per_speed: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    """Mean, std and standard error of PER over the directions, and the mean end-of-slot speed (the
    residual motion the under-damped loop leaves, which sets where in its swing the UAV is at T_f)."""
    per, speed = per_speed
    return {"per_mean": float(per.mean()), "per_std": float(per.std(ddof=1)) if per.size > 1 else 0.0,
            "per_sem": float(per.std(ddof=1) / math.sqrt(per.size)) if per.size > 1 else 0.0, "n": int(per.size),
            "end_speed_mean_mps": float(speed.mean())}


def _panel_a(params: FlightParams, pr: StudyPreset, bar) -> list[dict[str, float]]:
    rows = []
    for dz in pr.dz:
        for dxy in pr.dxy:
            if dxy == 0.0 and dz == 0.0:
                continue
            # one run along +x, facing it: the dynamics are invariant under rotations about z (disturbances off),
            # so a UAV facing its move has the same PER in every direction (they agreed to 1e-16)
            per = _per_batch(params, np.array([[dxy, 0.0, dz]]), np.zeros((1, 3)), np.zeros(1))
            rows.append({"dxy_m": float(dxy), "dz_m": float(dz), **_stats(per)})
            bar.update(1)
    return rows


def _panel_bc(params: FlightParams, pr: StudyPreset, rng: np.random.Generator, bar, speeds, thetas,
              key: str) -> list[dict[str, float]]:
    rows = []
    for dev in (0.0, pr.heading_deviation_deg):
        for speed, theta in zip(speeds, thetas):
            az = rng.uniform(0.0, 2.0 * math.pi, pr.directions)
            move = np.column_stack([pr.move_xy * np.cos(az), pr.move_xy * np.sin(az), np.zeros(pr.directions)])
            side = rng.choice([-1.0, 1.0], pr.directions)
            vdir = az + side * math.radians(theta)
            v0 = np.column_stack([speed * np.cos(vdir), speed * np.sin(vdir), np.zeros(pr.directions)])
            yaw0 = az + rng.choice([-1.0, 1.0], pr.directions) * math.radians(dev)
            per = _per_batch(params, move, v0, yaw0)
            rows.append({key: float(speed if key == "v0_mps" else theta), "heading_dev_deg": float(dev),
                         **_stats(per)})
            bar.update(1)
    return rows


def _fraction(pairs: list[tuple[float, float]]) -> float | None:
    """Share of (larger-expected, smaller-expected) pairs that go the expected way."""
    return None if not pairs else float(np.mean([a > b for a, b in pairs]))


def _verdict(frac: float | None) -> str:
    if frac is None:
        return "not tested (grid too small)"
    return "shown" if frac >= 0.8 else ("partly shown" if frac >= 0.5 else "not shown")


def _trends(a: list[dict], b: list[dict], c: list[dict], pr: StudyPreset) -> list[dict[str, Any]]:
    """One entry per trend of Section IV: ``holds`` when >= 80 % of the comparisons agree."""
    pa = {(r["dxy_m"], r["dz_m"]): r["per_mean"] for r in a}
    dxy_pos = [d for d in pr.dxy if d > 0]
    dz_nz = [z for z in pr.dz if z != 0]
    coupled_h = [(pa[(d, z)], pa[(d, 0.0)]) for d in dxy_pos for z in dz_nz if (d, 0.0) in pa]
    coupled_v = [(pa[(d, z)], pa[(0.0, z)]) for d in dxy_pos for z in dz_nz if (0.0, z) in pa]
    absdz = []
    mags = sorted({abs(z) for z in dz_nz} | ({0.0} if 0.0 in pr.dz else set()))
    for d in dxy_pos:
        for sign in (-1.0, 1.0):
            for lo, hi in zip(mags, mags[1:]):
                klo, khi = (d, sign * lo if lo else 0.0), (d, sign * hi)
                if klo in pa and khi in pa:
                    absdz.append((pa[khi], pa[klo]))
    descent = [(pa[(d, -m)], pa[(d, m)]) for d in dxy_pos for m in mags if m > 0
               and (d, -m) in pa and (d, m) in pa]

    def rising(rows, key):
        out = []
        for dev in sorted({r["heading_dev_deg"] for r in rows}):
            curve = sorted((r[key], r["per_mean"]) for r in rows if r["heading_dev_deg"] == dev)
            out += [(hi[1], lo[1]) for lo, hi in zip(curve, curve[1:])]
        return out

    def with_dev(rows, key):
        dev = {r[key]: r["per_mean"] for r in rows if r["heading_dev_deg"] > 0}
        nodev = {r[key]: r["per_mean"] for r in rows if r["heading_dev_deg"] == 0}
        return [(dev[k], nodev[k]) for k in nodev if k in dev]

    specs = {
        "coupled_gt_pure_horizontal": ("coupled horizontal-vertical moves give larger PER than the pure "
                                       "horizontal move of the same dxy (Fig. 4a)", coupled_h),
        "coupled_gt_pure_vertical": ("coupled horizontal-vertical moves give larger PER than the pure vertical "
                                     "move of the same dz (Fig. 4a)", coupled_v),
        "abs_dz_increases_per": ("PER increases with |dz| (Fig. 4a)", absdz),
        "descent_gt_ascent": ("descent gives larger PER than ascent in coupled motion (Fig. 4a)", descent),
        "per_rises_with_speed": ("PER increases with ||v0|| (Fig. 4b)", rising(b, "v0_mps")),
        "per_rises_with_theta_v": ("PER increases with theta_v (Fig. 4c)", rising(c, "theta_v_deg")),
        "heading_deviation_increases_per": ("heading deviation increases PER (Fig. 4b, 4c)",
                                            with_dev(b, "v0_mps") + with_dev(c, "theta_v_deg")),
    }
    out = []
    for name, (claim, pairs) in specs.items():
        frac = _fraction(pairs)
        verdict = _verdict(frac)
        evidence = ("no comparison on this grid" if frac is None else
                    f"{100 * frac:.0f}% of {len(pairs)} pairwise comparisons of mean PER agree")
        out.append({"name": name, "statement": claim, "holds": verdict == "shown", "verdict": verdict,
                    "fraction_agreeing": frac, "comparisons": len(pairs), "evidence": evidence})
    return out


def _step_check(params: FlightParams) -> dict[str, float]:
    """A 50 m horizontal move from hover, one slot later (where the loop is cap-limited)."""
    from lere.flight import QuadState, execute_fm

    q0 = np.array([[0.0, 0.0, _ALTITUDE]])
    final, _ = execute_fm(QuadState.hover(q0, params), q0 + [50.0, 0.0, 0.0], params)
    return {"position_error_m": float(np.linalg.norm(final.position - (q0 + [50.0, 0.0, 0.0]))),
            "speed_mps": float(np.linalg.norm(final.velocity)),
            "pitch_deg": float(math.degrees(final.attitude[0, 1])), "horizon_s": params.horizon}


def _write_csv(path: Path, rows: list[dict[str, float]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def _save_png(path: Path, fig) -> None:
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=130, bbox_inches="tight"))


def _plots(out: Path, a: list[dict], b: list[dict], c: list[dict], pr: StudyPreset) -> list[str]:
    import matplotlib.pyplot as plt  # the user's backend: the ``lere`` command picks Agg for itself

    files = []
    fig_all, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for target in (ax, axes[0]):
        cmap = plt.get_cmap("coolwarm")
        for i, dz in enumerate(pr.dz):
            pts = sorted((r["dxy_m"], r["per_mean"], r["per_sem"]) for r in a if r["dz_m"] == dz)
            if not pts:
                continue
            xs, ys, es = map(np.array, zip(*pts))
            target.errorbar(xs, ys, yerr=es, marker="o", ms=3, capsize=2,
                            color=cmap(i / max(1, len(pr.dz) - 1)), label=f"dz = {dz:+.0f} m")
        target.set_xlabel("horizontal displacement $\\Delta d_{xy}$ [m]")
        target.set_ylabel("mean PER [-]")
        target.set_title("(a) from hover, facing the target")
        # outside the axes: inside, the dz curves the legend covers (-30 / -20 m, top left) would be hidden
        if target is ax:
            target.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
        else:
            target.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, frameon=False)
        target.grid(alpha=0.3)
    _save_png(out / "fig4a_per_vs_displacement.png", fig)
    plt.close(fig)
    files.append("fig4a_per_vs_displacement.png")
    for rows, key, label, name, title, idx in (
            (b, "v0_mps", "initial speed $\\|v_0\\|$ [m/s]", "fig4b_per_vs_speed.png",
             f"(b) theta_v = {pr.fixed_theta_v_deg:.0f} deg, {pr.move_xy:.0f} m move", 1),
            (c, "theta_v_deg", "velocity alignment angle $\\theta_v$ [deg]", "fig4c_per_vs_theta_v.png",
             f"(c) ||v0|| = {pr.fixed_speed:.0f} m/s, {pr.move_xy:.0f} m move", 2)):
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        for target in (ax, axes[idx]):
            for dev, style in ((0.0, "-"), (pr.heading_deviation_deg, "--")):
                pts = sorted((r[key], r["per_mean"], r["per_sem"]) for r in rows if r["heading_dev_deg"] == dev)
                xs, ys, es = map(np.array, zip(*pts))
                target.errorbar(xs, ys, yerr=es, linestyle=style, marker="o", ms=3, capsize=2,
                                label=f"heading deviation {dev:.0f} deg")
            target.set_xlabel(label)
            target.set_ylabel("mean PER [-]")
            target.set_title(title)
            target.legend(fontsize=8)
            target.grid(alpha=0.3)
        _save_png(out / name, fig)
        plt.close(fig)
        files.append(name)
    fig_all.tight_layout()
    _save_png(out / "fig4_flight_errors.png", fig_all)
    plt.close(fig_all)
    files.append("fig4_flight_errors.png")
    return files


def _summary_text(summary: dict[str, Any]) -> str:
    lines = [f"Flight-error study (Section IV, Fig. 4), preset {summary['preset']!r}, seed {summary['seed']}",
             f"(a) one run per point (facing its move, every direction gives the same PER); (b), (c) "
             f"{summary['directions']} random directions per point; one slot of {summary['horizon_s']:.2f} s; "
             "disturbances off.", "", "Trends the paper states, and what this model shows:"]
    dz15 = {t["name"]: t for t in summary["trends_dz15"]}
    for t in summary["trends"]:
        lines.append(f"- {t['statement']}: {t['verdict'].upper()} ({t['evidence']}; "
                     f"|dz| <= {_DZ_PAPER_RANGE:.0f} m: {dz15[t['name']]['verdict']})")
    held = sum(t["holds"] for t in summary["trends"])
    held15 = sum(t["holds"] for t in summary["trends_dz15"])
    lines += [f"{held} of {len(summary['trends'])} trends shown on the whole grid, {held15} on |dz| <= "
              f"{_DZ_PAPER_RANGE:.0f} m.", "", f"Closed loop about hover, profile {summary['profile']!r} "
              "(linearised; small moves):"]
    lines += [modes_line(m) for m in summary["loop_modes"].values()]
    st = summary["step_1m"]
    settle = "not within the run" if st["settling_time_s"] is None else f"{st['settling_time_s']:.2f} s"
    s = summary["step_50m"]
    lines += [f"1 m horizontal step from hover: overshoot {100 * st['overshoot']:.2f} %, within "
              f"{100 * st['band']:.0f} % after {settle}, peak pitch {st['peak_pitch_deg']:.1f} deg.",
              f"50 m horizontal move from hover after {s['horizon_s']:.1f} s: {s['position_error_m']:.2f} m "
              f"from the target, still moving at {s['speed_mps']:.2f} m/s, pitch {s['pitch_deg']:.1f} deg.",
              "", "Setup:", summary["setup"]]
    return "\n".join(lines) + "\n"


def modes_line(m: dict[str, Any]) -> str:
    """One channel of ``closed_loop_modes`` (its to_dict form) as text."""
    poles = ", ".join(f"{re:.3f}" if abs(im) < 1e-9 else f"{re:.3f}{im:+.3f}j" for re, im in m["dominant_poles"]
                      if im >= -1e-9)
    return (f"- {m['channel']}: dominant poles {poles} 1/s; damping {m['damping']:.3f}, natural frequency "
            f"{m['natural_frequency_rad_s']:.3f} rad/s, -3 dB bandwidth {m['bandwidth_rad_s']:.3f} rad/s")


def run_flight_error_study(params: FlightParams, preset: str, out: Path, seed: int = 0,
                           progress: bool = True) -> dict[str, Any]:
    """Run the Section IV study with ``preset`` (a name of :data:`PRESETS`) and write CSV, PNG and
    summary files to ``out``; returns the JSON-able summary (also written as summary.json)."""
    from lere.progress import progress_bar

    from lere.flight.analysis import closed_loop_modes, step_response

    if not isinstance(params, FlightParams):
        raise ValueError(f"params must be a FlightParams, got {type(params).__name__}")
    pr = get_preset(PRESETS, preset)
    if not is_integer(seed):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    params = dataclasses.replace(params, disturbance=False)
    rng = np.random.default_rng(seed)
    n_points = (len(pr.dxy) * len(pr.dz) - (0.0 in pr.dxy and 0.0 in pr.dz)
                + 2 * len(pr.speeds) + 2 * len(pr.theta_v_deg))
    with progress_bar(total=n_points, desc="flight-errors", unit="point", disable=not progress) as bar:
        a = _panel_a(params, pr, bar)
        b = _panel_bc(params, pr, rng, bar, pr.speeds, [pr.fixed_theta_v_deg] * len(pr.speeds), "v0_mps")
        c = _panel_bc(params, pr, rng, bar, [pr.fixed_speed] * len(pr.theta_v_deg), pr.theta_v_deg,
                      "theta_v_deg")
    _write_csv(out / "fig4a_per_vs_displacement.csv", a)
    _write_csv(out / "fig4b_per_vs_speed.csv", b)
    _write_csv(out / "fig4c_per_vs_theta_v.csv", c)
    files = ["fig4a_per_vs_displacement.csv", "fig4b_per_vs_speed.csv", "fig4c_per_vs_theta_v.csv"]
    files += _plots(out, a, b, c, pr)
    setup = (__doc__ or "").split("The paper does not give the exact setup of Fig. 4; the choices here "
                                  "(documented in the summary):")[-1].split("The summary says")[0].strip()
    pr15 = dataclasses.replace(pr, dz=tuple(z for z in pr.dz if abs(z) <= _DZ_PAPER_RANGE))
    a15 = [r for r in a if abs(r["dz_m"]) <= _DZ_PAPER_RANGE]
    summary: dict[str, Any] = {
        "preset": preset, "seed": seed, "profile": params.profile, "directions": pr.directions,
        "horizon_s": params.horizon,
        "preset_grid": {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(pr).items()},
        "setup": setup, "trends": _trends(a, b, c, pr), "trends_dz15": _trends(a15, b, c, pr15),
        "loop_modes": {k: m.to_dict() for k, m in closed_loop_modes(params).items()},
        "step_1m": step_response(params).to_dict(), "step_50m": _step_check(params),
        "panels": {"a": a, "b": b, "c": c}, "flight_params": config_to_dict(params),
    }
    files += ["summary.json", "summary.txt"]
    summary["files"] = files
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.txt", _summary_text(summary))
    return summary
