"""The pictures a user looks at: what they show, and what they say when there is little to show."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest


def _episode(rng: np.random.Generator, t: int = 6, m: int = 3, k: int = 5) -> dict[str, np.ndarray]:
    q0 = np.tile(np.column_stack([rng.uniform(0, 400, (m, 2)), np.full(m, 100.0)])[None], (t, 1, 1))
    q_tgt = q0 + np.cumsum(rng.normal(0, 10, (t, m, 3)), axis=0)
    ue = np.tile(np.column_stack([rng.uniform(0, 400, (k, 2)), np.zeros(k)])[None], (t, 1, 1))
    return {"q_tgt": q_tgt, "q_act": q_tgt + rng.normal(0, 2, (t, m, 3)), "q_start": q0, "ue_pos": ue}


def test_the_trajectory_figure_shows_several_test_seeds(tmp_path):
    from lere.marl.plots import TRAJECTORY_PANELS, plot_trajectories

    rng = np.random.default_rng(0)
    episodes = [_episode(rng) for _ in range(TRAJECTORY_PANELS + 2)]
    plot_trajectories(episodes, tmp_path / "many.png", title="t", labels=[f"seed {i}" for i in range(6)])
    plot_trajectories(episodes[0], tmp_path / "one.png")
    for name in ("many.png", "one.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _result(s_ep: list[float], updates: int) -> SimpleNamespace:
    rounds = [{"round": i, "candidates": [{"S_ep": s, "PER_ep": 0.1}]} for i, s in enumerate(s_ep)]
    best = [{"round": i, "name": f"c{i}", "S_ep": s, "PER_ep": 0.1, "tied_with": [], "updates": {f"c{i}": updates}}
            for i, s in enumerate(s_ep)]
    return SimpleNamespace(method="lere", rounds=rounds, per_round_best=best)


def test_flat_evolution_curves_say_why(tmp_path):
    from lere.evolution.report import _flat_note, plot_rounds

    assert "no candidate learned at this budget" in _flat_note(_result([3.1, 3.1], updates=0))
    assert "cannot tell apart" in _flat_note(_result([3.1, 3.1 + 1e-6], updates=500))
    assert _flat_note(_result([3.1, 4.2], updates=500)) == ""
    plot_rounds(_result([3.1, 3.1], updates=0), tmp_path / "evolution.png")
    assert (tmp_path / "evolution.png").stat().st_size > 0


ROOT = Path(__file__).resolve().parents[1]
COMMITTED_REPORTS = ("docs/results/quick/report.md", "docs/results/standard/report.md")


def _script(name: str):
    """A module of the checkout's scripts/ folder (not part of the installed package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_markdown_renderer_covers_the_reports_markup(tmp_path):
    render = _script("report_html").render
    (tmp_path / "f.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    page = render("# T\n\n**label**\n\n- a `x<1` and *y*\n\n| h | k |\n|---|---|\n| 1 | 2 |\n\n![cap](f.png)\n\n"
                  "> note\n\n```toml\na = 1\n```\n", tmp_path)
    for part in ("<h1>T</h1>", "<p><strong>label</strong></p>", "<li>a <code>x&lt;1</code> and <em>y</em></li>",
                 "<th>h</th>", "<td>2</td>", "src='data:image/png;base64,", "<blockquote>note</blockquote>",
                 "<pre>a = 1</pre>"):
        assert part in page, part


@pytest.mark.parametrize("report", COMMITTED_REPORTS)
def test_the_committed_report_html_is_its_markdown(report):
    md = ROOT / report
    assert md.with_suffix(".html").read_text(encoding="utf-8") == _script("report_html").render(
        md.read_text(encoding="utf-8"), md.parent), "rerun: python scripts/report_html.py " + report


@pytest.mark.slow
def test_the_report_shows_its_tables_and_figures_in_a_headless_browser(tmp_path):
    import matplotlib.image

    shot = _script("screenshot_report")
    if shot.browser() is None:
        pytest.skip("no headless Chromium here (apt-get install chromium)")
    png = tmp_path / "report.png"
    info = shot.screenshot(ROOT / "docs/results/quick/report.html", png)
    assert info["tables"] >= 10 and info["images"] >= 5 and info["decoded"] == info["images"], info
    pixels = matplotlib.image.imread(png)
    assert pixels.shape[1] == shot.WIDTH and pixels.std() > 0.05  # a page with content, not a blank one
