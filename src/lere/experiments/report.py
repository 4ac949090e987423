"""The reproduction report: ``report.md``, a self-contained ``report.html`` (figures embedded) and
``summary.json`` (the header, wall times and the claims table as data).

All are rendered from the experiments' structured outputs, so they always agree with the JSON.
"""

from __future__ import annotations

import base64
import html
import math
import platform
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from lere.experiments.claims import POLICY_NOTE, RULES, Claim, claims_table
from lere.experiments.core import ExperimentOutput, Table
from lere.io import atomic_write_json, atomic_write_text

__all__ = ["REPORT_STYLE", "write_report", "environment_info", "format_cell", "column_decimals"]

REPORT_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.4}"
                "table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:0.85em}"
                "th,td{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}"
                "td:first-child,th:first-child{text-align:left}img{max-width:100%}"
                ".label{background:#fff3cd;border:1px solid #e0c36a;padding:0.6em;font-weight:bold}"
                "blockquote{color:#444;border-left:3px solid #ccc;margin-left:0;padding-left:1em}"
                "pre{background:#f6f6f6;padding:1em;overflow:auto}")
"""the stylesheet of every report.html (also of scripts/report_html.py's renderings of committed reports)"""

_PACKAGES = ("lere", "numpy", "scipy", "numba", "torch", "pettingzoo", "gymnasium", "scikit-learn", "matplotlib",
             "openai", "ray")


def environment_info() -> dict[str, str]:
    """Machine and package versions, for the report's provenance section."""
    import os

    info = {"python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "cpu_count": str(os.cpu_count())}
    for name in _PACKAGES:
        try:
            info[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            info[name] = "not installed"
    return info


def column_decimals(values: Sequence[Any]) -> int:
    """Decimals for one table column: 2, or as many as show its smallest non-zero value to 2 significant digits
    (at most 4), so every number in the column has the same format."""
    small = [abs(v) for v in values if isinstance(v, float) and not isinstance(v, bool) and math.isfinite(v)
             and 0.0 < abs(v) < 0.1]
    if not small:
        return 2
    return min(4, max(2, 1 - math.floor(math.log10(min(small)))))


def format_cell(value: Any, decimals: int = 2) -> str:
    """Numbers with ``decimals`` decimals (integers as they are, 1000 and above without decimals), None as '--'."""
    if value is None:
        return "--"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan"
        return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.{decimals}f}"
    return str(value)


def _formatted(table: Table) -> list[list[str]]:
    """The table's cells as text, one number format per column."""
    decimals = [column_decimals([row[c] for row in table.rows]) for c in range(len(table.columns))]
    return [[format_cell(v, d) for v, d in zip(row, decimals)] for row in table.rows]


def _md_table(table: Table) -> str:
    head = "| " + " | ".join(c.replace("|", "\\|") for c in table.columns) + " |"
    sep = "|" + "|".join("---" for _ in table.columns) + "|"
    body = ["| " + " | ".join(v.replace("|", "\\|") for v in row) + " |" for row in _formatted(table)]
    return "\n".join([f"*{table.caption}*", "", head, sep, *body])


def _html_table(table: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in table.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in row) + "</tr>" for row in _formatted(table))
    return (f"<p><em>{html.escape(table.caption)}</em></p><table><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>")


def write_report(out: Path, outputs: Sequence[ExperimentOutput], header: dict[str, Any],
                 discussion: Sequence[str], claims: Sequence[Claim] = ()) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` and ``summary.json`` into ``out``; returns the first two paths."""
    out = Path(out)
    md: list[str] = [f"# {header['title']}", "", f"**{header['label']}**", ""]
    for key in ("preset", "seed", "designer", "started", "total_wall_time_s"):
        md.append(f"- {key.replace('_', ' ')}: {format_cell(header[key])}")
    claims_tab = claims_table(claims)
    md += ["", "## Claims of the paper", "", _md_table(claims_tab), "", f"- policies: {POLICY_NOTE}.",
           *[f"- {rule}" for rule in RULES]]
    md += ["", "## Discussion: where ours differ from the paper", ""]
    md += [f"- {line}" for line in discussion]
    for exp in outputs:
        md += ["", f"## {exp.title}", "", f"Wall time: {exp.wall_time_s:.1f} s", ""]
        for table in exp.tables:
            md += [_md_table(table), ""]
        for caption, rel in exp.figures:
            md += [f"![{caption}]({rel})", "", f"*{caption}*", ""]
        md += [f"> {note}" for note in exp.notes]
    md += ["", "## Provenance", "", "| item | value |", "|---|---|"]
    md += [f"| {k} | {v} |" for k, v in header["environment"].items()]
    md += ["", "### Configuration (base) and the preset that scales it", "", "```toml", header["config_toml"].rstrip(), "```",
           ""]
    md_path = out / "report.md"
    atomic_write_text(md_path, "\n".join(md) + "\n")

    parts: list[str] = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(header['title'])}</title><style>", REPORT_STYLE, "</style></head><body>",
        f"<h1>{html.escape(header['title'])}</h1><p class='label'>{html.escape(header['label'])}</p><ul>"]
    for key in ("preset", "seed", "designer", "started", "total_wall_time_s"):
        parts.append(f"<li>{key.replace('_', ' ')}: {html.escape(format_cell(header[key]))}</li>")
    parts.append(f"</ul><h2>Claims of the paper</h2>{_html_table(claims_tab)}<ul>"
                 + f"<li>policies: {html.escape(POLICY_NOTE)}.</li>"
                 + "".join(f"<li>{html.escape(rule)}</li>" for rule in RULES) + "</ul>")
    parts.append("<h2>Discussion: where ours differ from the paper</h2><ul>")
    parts += [f"<li>{html.escape(line)}</li>" for line in discussion]
    parts.append("</ul>")
    for exp in outputs:
        parts.append(f"<h2>{html.escape(exp.title)}</h2><p>Wall time: {exp.wall_time_s:.1f} s</p>")
        parts += [_html_table(t) for t in exp.tables]
        for caption, rel in exp.figures:
            data = base64.b64encode((out / rel).read_bytes()).decode("ascii")
            parts.append(f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,{data}'>"
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        parts += [f"<blockquote>{html.escape(n)}</blockquote>" for n in exp.notes]
    parts.append("<h2>Provenance</h2><table>")
    parts += [f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in header["environment"].items()]
    parts.append(f"</table><h3>Configuration</h3><pre>{html.escape(header['config_toml'])}</pre></body></html>")
    html_path = out / "report.html"
    atomic_write_text(html_path, "\n".join(parts) + "\n")
    summary = {k: v for k, v in header.items() if k != "config_toml"}
    summary["experiments"] = {exp.key: {"title": exp.title, "wall_time_s": exp.wall_time_s} for exp in outputs}
    summary["claims"] = [c.to_json() for c in claims]
    atomic_write_json(out / "summary.json", summary)
    return md_path, html_path
