"""One HTML page per run: the tables, SR/SPL plots with 95% intervals, and every episode's trajectory.

The page is self-contained (no scripts, styles or images fetched from elsewhere: plots and trajectory
thumbnails are embedded as data URIs); only the links to each episode's run folder are relative,
so keep the page beside those folders. The plots are also saved as PNG files next to it.
"""

from __future__ import annotations

import base64
import html
import io
import json
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from imaginenav.core.errors import InputError
from imaginenav.eval.aggregate import (
    CATEGORY_COLUMNS,
    COLUMN_LABELS,
    EXPLORATION_COLUMNS,
    GEODESIC_COLUMNS,
    METRIC_BY_COLUMN,
    PAIRED_COLUMNS,
    PAPER_COLUMNS,
    aggregate,
    aggregate_by_category,
    aggregate_by_geodesic,
    failure_columns,
    failure_counts,
    format_cell,
    paired_differences,
    reference_pairs,
)

logger = logging.getLogger(__name__)

REPORT_NAME = "report.html"
METHOD_PLOT_NAME = "report_sr_spl_by_method.png"
CATEGORY_PLOT_NAME = "report_sr_by_category.png"
TRAJECTORY_PNG_NAMES = ("topdown.png", "trajectory.png", "top_down.png", "map.png")
"""File names looked for, in this order, when an episode link names a folder (``topdown.png``: the
name imaginenav.runs.episode_report writes); else the first PNG in it."""

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 4px 8px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
tr.fail td { background: #fff4f4; } tr.err td { background: #f4f4f4; color: #a00; }
img.thumb { max-width: 160px; max-height: 160px; display: block; }
pre { background: #f7f7f7; padding: 1em; overflow-x: auto; }
"""


class ReportError(InputError):
    """A report cannot be written from these inputs."""


def _png_data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _figure_png(fig: Any, path: Path) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    png = buf.getvalue()
    path.write_bytes(png)
    return png


def _yerr(rows: Sequence[dict], column: str) -> list[list[float]]:
    lows, highs = [], []
    for row in rows:
        mean, lo, hi = row.get(column), row.get(f"{column}_lo"), row.get(f"{column}_hi")
        ok = None not in (mean, lo, hi)
        lows.append(max(0.0, mean - lo) if ok else 0.0)
        highs.append(max(0.0, hi - mean) if ok else 0.0)
    return [lows, highs]


def plot_methods(rows: Sequence[dict], path: Path) -> bytes:
    """Grouped bars of SR and SPL per method with their intervals; saved to ``path``; PNG bytes."""
    from matplotlib.figure import Figure  # the object API: no pyplot state, no GUI backend

    methods = [str(r.get("method")) for r in rows]
    fig = Figure(figsize=(max(4.0, 1.2 * len(methods) + 2), 3.6))
    ax = fig.subplots()
    width = 0.38
    for i, column in enumerate(("SR", "SPL")):
        xs = [j + (i - 0.5) * width for j in range(len(rows))]
        heights = [r.get(column) or 0.0 for r in rows]
        ax.bar(xs, heights, width, yerr=_yerr(rows, column), capsize=3, label=METRIC_BY_COLUMN[column].label)
    ax.set_xticks(range(len(rows)), methods, rotation=20 if len(methods) > 4 else 0)
    ax.set_ylabel("%")
    ax.set_ylim(0, 105)  # room for the caps of intervals reaching 100
    ax.set_title("SR and SPL by method (95% bootstrap CI)")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    return _figure_png(fig, path)


def plot_categories(rows: Sequence[dict], path: Path) -> bytes:
    """SR per object category, one bar per method, with intervals; saved to ``path``; PNG bytes."""
    from matplotlib.figure import Figure

    categories = list(dict.fromkeys(str(r.get("object_category")) for r in rows))
    methods = list(dict.fromkeys(str(r.get("method")) for r in rows))
    by_key = {(str(r.get("method")), str(r.get("object_category"))): r for r in rows}
    fig = Figure(figsize=(max(5.0, 1.0 * len(categories) * max(1, len(methods)) ** 0.5 + 2), 3.6))
    ax = fig.subplots()
    width = 0.8 / max(1, len(methods))
    for i, method in enumerate(methods):
        cells = [by_key.get((method, c), {}) for c in categories]
        xs = [j + (i - (len(methods) - 1) / 2) * width for j in range(len(categories))]
        ax.bar(xs, [c.get("SR") or 0.0 for c in cells], width, yerr=_yerr(cells, "SR"), capsize=2, label=method)
    ax.set_xticks(range(len(categories)), categories, rotation=20 if len(categories) > 5 else 0)
    ax.set_ylabel("SR (%)")
    ax.set_ylim(0, 105)  # room for the caps of intervals reaching 100
    ax.set_title("Success rate by goal category (95% bootstrap CI)")
    ax.legend(fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    return _figure_png(fig, path)


_TEXT_COLUMNS = ("method", "object_category", "geodesic_bin", "reference")


def _html_table(rows: Sequence[dict], columns: Sequence[str]) -> str:
    head = "".join(
        f'<th class="{"l" if c in _TEXT_COLUMNS else ""}">{html.escape(COLUMN_LABELS.get(c, c))}</th>' for c in columns
    )
    body = []
    for row in rows:
        cells = "".join(
            f'<td class="{"l" if c in _TEXT_COLUMNS else ""}">{html.escape(format_cell(row, c, 1, True))}</td>' for c in columns
        )
        body.append(f"<tr>{cells}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _find_trajectory_png(out_dir: Path, link: str) -> tuple[Path | None, str]:
    """(PNG to thumbnail, href to link): a PNG links to its folder; a folder is searched for one."""
    target = out_dir / link
    if target.suffix.lower() == ".png":
        folder = Path(link).parent.as_posix()
        return (target if target.is_file() else None), (folder + "/" if folder not in ("", ".") else link)
    if target.is_dir():
        for name in TRAJECTORY_PNG_NAMES:
            if (target / name).is_file():
                return target / name, link
        pngs = sorted(target.glob("*.png"))
        return (pngs[0] if pngs else None), link
    return None, link


def _thumbnail_uri(png_path: Path, size_px: int) -> str | None:
    from PIL import Image

    try:
        with Image.open(png_path) as img:
            img = img.convert("RGB")
            img.thumbnail((size_px, size_px))
            buf = io.BytesIO()
            img.save(buf, format="PNG", optimize=True)
    except (OSError, ValueError) as exc:
        logger.warning("cannot read trajectory image %s: %s", png_path, exc)
        return None
    return _png_data_uri(buf.getvalue())


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _episode_rows(out_dir: Path, results: Sequence[dict], links: Mapping[tuple[str, str], str], thumbnail_px: int) -> str:
    head = (
        "<tr><th>Trajectory</th><th class='l'>Method</th><th class='l'>Episode</th>"
        "<th class='l'>Category</th><th>Success</th><th>SPL</th><th>DTG (m)</th><th>Steps</th>"
        "<th class='l'>Status</th></tr>"
    )
    body = []
    missing_links = 0
    for row in results:
        key = (row.get("method"), row.get("episode_id"))
        link = links.get(key)
        thumb = "—"
        if link is not None:
            png, href = _find_trajectory_png(out_dir, str(link))
            uri = _thumbnail_uri(png, thumbnail_px) if png is not None else None
            inner = f'<img class="thumb" src="{uri}" alt="trajectory">' if uri else "run folder"
            thumb = f'<a href="{html.escape(href, quote=True)}">{inner}</a>'
        else:
            missing_links += 1
        error = row.get("status") == "error"
        success = row.get("success")
        cls = "err" if error else ("fail" if success is not None and not success else "")
        status = f"error: {row.get('error', '')}" if error else "ok"
        shown = {
            k: row.get(k) for k in ("method", "episode_id", "object_category", "success", "spl", "distance_to_goal", "num_steps")
        }
        if success is not None:
            shown["success"] = bool(success)
        cells = [thumb] + [html.escape(_fmt(v)) for v in shown.values()] + [html.escape(status)]
        classes = ["", "l", "l", "l", "", "", "", "", "l"]
        body.append(f'<tr class="{cls}">' + "".join(f'<td class="{c}">{v}</td>' for c, v in zip(classes, cells)) + "</tr>")
    if links and missing_links:
        logger.info("%d episodes have no link to a run folder", missing_links)
    return f"<table>{head}{''.join(body)}</table>"


def write_report(
    out_dir: str | os.PathLike,
    results: Sequence[dict],
    *,
    title: str,
    episode_links: Mapping[tuple[str, str], str | os.PathLike] | None = None,
    thumbnail_px: int = 160,
    pairs: Sequence[tuple[str, str]] | None = None,
) -> Path:
    """Write ``out_dir/report.html`` (and its plot PNGs); return the page's path.

    Args:
        out_dir: folder of the page; episode links are relative to it.
        results: one row per episode (e.g. :func:`imaginenav.eval.results.load_results`).
        title: the page's heading.
        episode_links: ``(method, episode_id)`` -> relative path of that episode's run folder (its
            trajectory PNG found by :data:`TRAJECTORY_PNG_NAMES`) or of the trajectory PNG itself.
        thumbnail_px: longest side of the embedded trajectory thumbnails.
        pairs: ``(method, reference)`` pairs of the paired-difference table (default: every method
            against the first).
    """
    results = list(results)
    if not results:
        raise ReportError("write_report: no results to report")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    links = {k: os.fspath(v) for k, v in (episode_links or {}).items()}

    by_method = aggregate(results)
    # rows without a category (typically errors that never got an episode) stay out of this table
    with_category = [r for r in results if r.get("object_category") is not None]
    by_category = aggregate_by_category(with_category) if with_category else []

    parts = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>"
    ]
    n_error = sum(r.get("status") == "error" for r in results)
    parts.append(
        f"<p>{len(results)} episodes, {n_error} with errors (left out of the metrics). Intervals: 95% percentile bootstrap.</p>"
    )
    parts.append("<h2>Results by method</h2>" + _html_table(by_method, PAPER_COLUMNS + ("errors",)))
    method_png = plot_methods(by_method, out_dir / METHOD_PLOT_NAME)
    parts.append(f'<img src="{_png_data_uri(method_png)}" alt="SR and SPL by method">')
    if by_category:
        parts.append("<h2>Results by goal category</h2>" + _html_table(by_category, CATEGORY_COLUMNS))
        category_png = plot_categories(by_category, out_dir / CATEGORY_PLOT_NAME)
        parts.append(f'<img src="{_png_data_uri(category_png)}" alt="SR by category">')

    by_geodesic = aggregate_by_geodesic(results)
    if by_geodesic:
        parts.append("<h2>Results by start-to-goal geodesic</h2>" + _html_table(by_geodesic, GEODESIC_COLUMNS))
    methods = list(dict.fromkeys(str(r.get("method")) for r in results))
    paired = paired_differences(results, list(pairs) if pairs is not None else reference_pairs(methods))
    if paired:
        parts.append(
            "<h2>Paired differences</h2><p>Method minus reference on the episodes both ran, in percentage "
            "points; 95% paired bootstrap intervals (the same episodes resampled for both). An interval "
            "that excludes 0 is what says one row beats the other.</p>" + _html_table(paired, PAIRED_COLUMNS)
        )
    failures = failure_counts(results)
    if failures:
        parts.append(
            "<h2>Failure kinds</h2><p>Episodes per outcome (docs/evaluation.md defines each kind; "
            "'unrecorded': rows written before the kind was recorded).</p>" + _html_table(failures, failure_columns())
        )

    if any(r.get("Revisit") is not None or r.get("Seen") is not None for r in by_method):
        parts.append(
            "<h2>Being trapped</h2><p>Revisits: share of steps within 1 m of a place left 30 or more steps "
            "before; seen: navigable floor revealed per 100 steps (habitat's fog of war: 90°, 5 m, line of "
            "sight); stuck: episodes whose steps ran out while stuck (docs/evaluation.md).</p>"
            + _html_table(by_method, EXPLORATION_COLUMNS)
        )

    run_json = out_dir / "run.json"
    if run_json.is_file():
        try:
            record = json.loads(run_json.read_text(encoding="utf-8"))
            summary = {
                k: record.get(k) for k in ("time_utc", "git_revision", "package_version", "seeds", "checkpoints", "platform")
            }
            config = record.get("config") if isinstance(record.get("config"), dict) else {}
            summary["dataset"] = config.get("dataset")
            summary["benchmark"] = (config.get("benchmark") or {}).get("name")
            parts.append(
                "<h2>Run</h2><details><summary>run.json</summary><pre>"
                f"{html.escape(json.dumps(record, indent=2))}</pre></details>"
                f"<pre>{html.escape(json.dumps(summary, indent=2))}</pre>"
            )
        except (OSError, ValueError) as exc:
            logger.warning("cannot read %s: %s", run_json, exc)

    parts.append("<h2>Episodes</h2>" + _episode_rows(out_dir, results, links, thumbnail_px))
    parts.append("</body></html>\n")
    path = out_dir / REPORT_NAME
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(parts), encoding="utf-8")
    os.replace(tmp, path)
    return path
