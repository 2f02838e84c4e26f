"""Aggregate per-episode results into the paper's table: SR, SPL, SoftSPL, DTG, steps, with 95% CIs.

Per-episode keys read (habitat's measure names): ``success`` (0/1 or bool), ``spl``, ``soft_spl``,
``distance_to_goal`` (m), ``num_steps``; ``object_category`` for the per-category table. SPL is
Anderson et al. 2018, "On Evaluation of Embodied Navigation Agents". Rows with ``status == "error"``
are left out of every metric and counted in ``errors``.

An aggregate row holds its group keys, ``N`` (episodes without error), ``errors``, and for each
metric column ``C`` (``SR``, ``SPL``, ``SoftSPL``, ``DTG``, ``Steps``): ``C`` (mean), ``C_lo``,
``C_hi`` (percentile-bootstrap 95% interval) and ``C_n`` (episodes that had the value). SR, SPL and
SoftSPL are in percent, as in the paper's tables.

``Fallbacks`` is the share (%) of the group's VLM planner decisions that were recorded fallbacks
(per-episode keys ``vlm_decisions`` and ``vlm_fallbacks``), None (shown "—") where no decision was a
VLM's: an evaluation against a dead endpoint shows 100 there instead of passing for a VLM row.
``vlm_decisions`` is their count.

Being trapped (:data:`EXPLORATION_COLUMNS`): ``Revisit`` (per-episode ``revisit_share``, in %) and
``Seen`` (``area_seen_per_100_steps``, m²) are metric columns like the others; ``Stuck`` counts
the episodes whose ``failure_kind`` is ``stuck`` (None where no row has a kind); ``Vetoed`` and
``Avoided`` sum ``stops_vetoed`` and ``false_stops_avoided`` (the stop check's refusals, and those
that were away from every view point), None where no row recorded them.

Comparisons (docs/evaluation.md): :func:`aggregate_by_geodesic` groups by start-to-goal geodesic
bin (:data:`GEODESIC_BINS`, from the row's ``geodesic_distance``); :func:`paired_differences`
gives, for chosen pairs of methods, the mean difference in SR and SPL over the episodes both ran,
with a paired bootstrap interval (:func:`paired_bootstrap_diff`); :func:`failure_counts` counts
each method's ``failure_kind``. Rows written before these keys existed aggregate as before; the
missing values are shown "—".
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class MetricSpec:
    """One metric column of the table."""

    column: str
    """Column name in aggregate rows and tables."""
    key: str
    """Per-episode result key it averages."""
    scale: float
    """Factor applied to the mean and interval (100 for percentages)."""
    label: str
    """Header in rendered tables."""


METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("SR", "success", 100.0, "SR (%)"),
    MetricSpec("SPL", "spl", 100.0, "SPL (%)"),
    MetricSpec("SoftSPL", "soft_spl", 100.0, "SoftSPL (%)"),
    MetricSpec("DTG", "distance_to_goal", 1.0, "DTG (m)"),
    MetricSpec("Steps", "num_steps", 1.0, "Steps"),
    MetricSpec("Revisit", "revisit_share", 100.0, "Revisits (%)"),
    MetricSpec("Seen", "area_seen_per_100_steps", 1.0, "Seen (m²/100 steps)"),
)
METRIC_BY_COLUMN = {m.column: m for m in METRICS}
PAPER_COLUMNS: tuple[str, ...] = ("method", "SR", "SPL", "SoftSPL", "DTG", "Steps", "N", "Fallbacks")
"""The main table: Method | SR | SPL, then SoftSPL, distance to goal, steps, episode count and the
share of VLM decisions that fell back."""
CATEGORY_COLUMNS: tuple[str, ...] = ("method", "object_category", "SR", "SPL", "N")
"""The per-category table."""
EXPLORATION_COLUMNS: tuple[str, ...] = ("method", "Revisit", "Seen", "Stuck", "Vetoed", "Avoided", "N")
"""Being trapped: the share of steps that revisit a place left 30 or more steps before, the floor area
seen per 100 steps (habitat's fog-of-war rule) and the episodes whose steps ran out while stuck; and
the stop check: STOPs it refused, and how many of those would have been false stops."""
GEODESIC_COLUMNS: tuple[str, ...] = ("method", "geodesic_bin", "SR", "SPL", "N")
"""The per-geodesic-bin table."""
PAIRED_COLUMNS: tuple[str, ...] = ("method", "reference", "dSR", "dSPL", "N", "HardN", "HardSPLRef", "HardSPL")
"""The paired-difference table: method minus reference, on the episodes both ran; then the
reference's hard episodes (failed, or SPL under :data:`HARD_SPL`) and the median SPL of each row there."""
HARD_SPL = 0.3
"""A reference episode is *hard* when it failed or finished with an SPL under this (the memory
issue's trapped-episode rule): the paired table gives the median SPL of both rows over those."""
GEODESIC_BINS: tuple[tuple[str, float, float], ...] = (
    ("< 3 m", 0.0, 3.0),
    ("3–6 m", 3.0, 6.0),
    ("6–10 m", 6.0, 10.0),
    (">= 10 m", 10.0, math.inf),
)
"""Start-to-goal geodesic bins: (label, low inclusive, high exclusive), in metres."""
PAIRED_METRICS: tuple[str, ...] = ("SR", "SPL")
"""Metrics whose paired differences are reported."""
COLUMN_LABELS = {
    "method": "Method",
    "object_category": "Category",
    "N": "N",
    "errors": "Errors",
    "Fallbacks": "VLM fallbacks (%)",
    "geodesic_bin": "Geodesic",
    "reference": "vs",
    "dSR": "ΔSR (pp)",
    "dSPL": "ΔSPL (pp)",
    "HardN": "Ref. hard episodes",
    "HardSPLRef": "Median SPL there, ref. (%)",
    "HardSPL": "Median SPL there (%)",
    "Stuck": "Out of steps, stuck",
    "Vetoed": "STOPs refused",
    "Avoided": "False stops avoided",
    "DetP": "Detection precision (%)",
    "DetR": "Detection recall (%)",
    "FalseStops": "False stops / 100 episodes",
    "Fired": "Episodes detected",
    "TrulySeen": "Episodes target seen",
    **{m.column: m.label for m in METRICS},
}

_TEXT_COLUMNS = ("method", "object_category", "geodesic_bin", "reference")
_BOOT_CHUNK_ELEMENTS = 4_000_000  # resample indices per chunk: bounds memory for large N


def bootstrap_ci(
    values: Sequence[float] | np.ndarray, *, n_boot: int = 2000, alpha: float = 0.05, seed: int = 0
) -> tuple[float, float, float]:
    """Mean and percentile-bootstrap ``(1 - alpha)`` interval: ``(mean, lo, hi)``.

    Resamples of the mean are drawn in vectorised chunks. The values are sorted first, so that the
    interval depends on the values and ``seed`` only, not on their order (parallel runs finish
    episodes in any order). An empty input gives NaNs; one value gives a zero-width interval.
    """
    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    if not np.all(np.isfinite(x)):
        raise ValueError(f"bootstrap_ci: {int(np.sum(~np.isfinite(x)))} values are not finite")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"bootstrap_ci: alpha must be in (0, 1), got {alpha}")
    if n_boot < 1:
        raise ValueError(f"bootstrap_ci: n_boot must be positive, got {n_boot}")
    n = x.size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if n == 1:
        return (mean, mean, mean)
    rng = np.random.default_rng(seed)
    chunk = max(1, _BOOT_CHUNK_ELEMENTS // n)
    means = np.empty(n_boot)
    for start in range(0, n_boot, chunk):
        stop = min(n_boot, start + chunk)
        idx = rng.integers(0, n, size=(stop - start, n))
        means[start:stop] = x[idx].mean(axis=1)
    lo, hi = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return (mean, float(lo), float(hi))


def _finite_number(value: Any) -> float | None:
    if isinstance(value, (bool, int, float, np.integer, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return None


def _count(value: Any) -> int:
    """A per-episode count (missing in rows written before it was counted: 0)."""
    number = _finite_number(value)
    return int(number) if number is not None and number > 0 else 0


def _sum_recorded(rows: Sequence[dict], key: str) -> int | None:
    """The sum of a per-episode count over the rows that recorded it; None where none did."""
    values = [_finite_number(r.get(key)) for r in rows]
    recorded = [v for v in values if v is not None]
    return int(sum(recorded)) if recorded else None


def aggregate(
    results: Iterable[dict], by: Sequence[str] = ("method",), *, n_boot: int = 2000, alpha: float = 0.05, seed: int = 0
) -> list[dict]:
    """One row per group of ``by`` keys (in first-seen order) with every metric and its interval.

    A row missing a ``by`` key falls in the group ``None``; a metric missing (or not finite, e.g. an
    unreachable goal's infinite distance) in some rows is averaged over the rest (see ``C_n``).
    """
    by = tuple(by)
    groups: dict[tuple, list[dict]] = {}
    for row in results:
        groups.setdefault(tuple(row.get(k) for k in by), []).append(row)
    out = []
    for group_key, rows in groups.items():
        ok = [r for r in rows if r.get("status", "ok") != "error"]
        agg: dict[str, Any] = dict(zip(by, group_key))
        agg["N"] = len(ok)
        agg["errors"] = len(rows) - len(ok)
        for spec in METRICS:
            vals = [v for v in (_finite_number(r.get(spec.key)) for r in ok) if v is not None]
            if vals:
                mean, lo, hi = bootstrap_ci(vals, n_boot=n_boot, alpha=alpha, seed=seed)
                agg[spec.column] = mean * spec.scale
                agg[f"{spec.column}_lo"] = lo * spec.scale
                agg[f"{spec.column}_hi"] = hi * spec.scale
            else:
                agg[spec.column] = agg[f"{spec.column}_lo"] = agg[f"{spec.column}_hi"] = None
            agg[f"{spec.column}_n"] = len(vals)
        decisions = sum(_count(r.get("vlm_decisions")) for r in ok)
        fallbacks = sum(_count(r.get("vlm_fallbacks")) for r in ok)
        agg["Fallbacks"] = 100.0 * fallbacks / decisions if decisions else None
        agg["vlm_decisions"] = decisions
        kinds = [r.get("failure_kind") for r in ok]
        agg["Stuck"] = sum(k == "stuck" for k in kinds) if any(k is not None for k in kinds) else None
        agg["Vetoed"] = _sum_recorded(ok, "stops_vetoed")
        agg["Avoided"] = _sum_recorded(ok, "false_stops_avoided")
        out.append(agg)
    return out


def aggregate_by_category(results: Iterable[dict], **kwargs: Any) -> list[dict]:
    """:func:`aggregate` by ``("method", "object_category")``."""
    return aggregate(results, by=("method", "object_category"), **kwargs)


def geodesic_bin(distance: Any) -> str | None:
    """The :data:`GEODESIC_BINS` label of a start-to-goal geodesic (m); None when missing."""
    d = _finite_number(distance)
    if d is None:
        return None
    return next((label for label, lo, hi in GEODESIC_BINS if lo <= d < hi), None)


def aggregate_by_geodesic(results: Iterable[dict], **kwargs: Any) -> list[dict]:
    """:func:`aggregate` by method and geodesic bin, bins in :data:`GEODESIC_BINS` order; rows
    without a ``geodesic_distance`` (older results) are left out."""
    rows = [dict(r, geodesic_bin=geodesic_bin(r.get("geodesic_distance"))) for r in results]
    rows = [r for r in rows if r["geodesic_bin"] is not None]
    order = {label: i for i, (label, _, _) in enumerate(GEODESIC_BINS)}
    out = aggregate(rows, by=("method", "geodesic_bin"), **kwargs)
    methods = list(dict.fromkeys(r["method"] for r in out))
    return sorted(out, key=lambda r: (methods.index(r["method"]), order[r["geodesic_bin"]]))


def paired_bootstrap_diff(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    *,
    n_boot: int = 2000,
    alpha: float = 0.05,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Mean of ``a - b`` over paired episodes and its paired percentile-bootstrap interval:
    ``(mean, lo, hi)``. Each resample draws episodes (the same draw for both methods), so what the
    two share (an easy or a hard episode) cancels. Identical inputs give a zero-width interval at 0;
    no pairs give NaNs."""
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired_bootstrap_diff: {x.size} values against {y.size}; pairs need as many of each")
    return bootstrap_ci(x - y, n_boot=n_boot, alpha=alpha, seed=seed)


def reference_pairs(methods: Sequence[str], reference: str | None = None) -> list[tuple[str, str]]:
    """Every method against ``reference`` (default: the first), as ``(method, reference)`` pairs."""
    methods = list(dict.fromkeys(methods))
    if not methods:
        return []
    ref = reference if reference is not None else methods[0]
    return [(m, ref) for m in methods if m != ref]


def paired_differences(
    results: Iterable[dict],
    pairs: Sequence[tuple[str, str]],
    *,
    metrics: Sequence[str] = PAIRED_METRICS,
    n_boot: int = 2000,
    alpha: float = 0.05,
    seed: int = 0,
) -> list[dict]:
    """One row per ``(method, reference)`` pair: for each metric column ``C`` in ``metrics``,
    ``dC`` = mean of (method - reference) over the episodes both ran without error and with the
    value (``dC_lo``, ``dC_hi``: paired bootstrap interval; in percentage points for SR and SPL);
    ``N``: the episodes both ran. ``HardN``: those of them the reference failed or finished with an
    SPL under :data:`HARD_SPL`; ``HardSPLRef`` and ``HardSPL``: the median SPL (percent) of the
    reference and of the method over those (None when there are none). Pairs are given explicitly
    (see :func:`reference_pairs`)."""
    by_method: dict[str, dict[str, dict]] = {}
    for r in results:
        if r.get("status", "ok") != "error" and r.get("episode_id") is not None:
            by_method.setdefault(str(r.get("method")), {})[str(r["episode_id"])] = r
    out = []
    for method, ref in pairs:
        mine, theirs = by_method.get(method, {}), by_method.get(ref, {})
        shared = sorted(set(mine) & set(theirs))
        row: dict[str, Any] = {"method": method, "reference": ref, "N": len(shared)}
        for column in metrics:
            spec = METRIC_BY_COLUMN[column]
            a, b = [], []
            for e in shared:
                va, vb = _finite_number(mine[e].get(spec.key)), _finite_number(theirs[e].get(spec.key))
                if va is not None and vb is not None:
                    a.append(va)
                    b.append(vb)
            if a:
                mean, lo, hi = paired_bootstrap_diff(a, b, n_boot=n_boot, alpha=alpha, seed=seed)
                row[f"d{column}"], row[f"d{column}_lo"], row[f"d{column}_hi"] = (v * spec.scale for v in (mean, lo, hi))
            else:
                row[f"d{column}"] = row[f"d{column}_lo"] = row[f"d{column}_hi"] = None
            row[f"d{column}_n"] = len(a)
        row.update(_hard_episode_spl(mine, theirs, shared))
        out.append(row)
    return out


def _hard_episode_spl(mine: dict[str, dict], theirs: dict[str, dict], shared: Sequence[str]) -> dict[str, Any]:
    """``HardN``, ``HardSPLRef``, ``HardSPL`` of a paired row (see :func:`paired_differences`)."""
    ref_spl, spl = [], []
    for e in shared:
        success, ref = _finite_number(theirs[e].get("success")), _finite_number(theirs[e].get("spl"))
        if success is None or ref is None:
            continue
        if success < 1.0 or ref < HARD_SPL:
            ref_spl.append(ref)
            spl.append(_finite_number(mine[e].get("spl")) or 0.0)  # an episode without SPL scored none
    if not ref_spl:
        return {"HardN": 0, "HardSPLRef": None, "HardSPL": None}
    return {"HardN": len(ref_spl), "HardSPLRef": 100.0 * float(np.median(ref_spl)), "HardSPL": 100.0 * float(np.median(spl))}


def failure_counts(results: Iterable[dict]) -> list[dict]:
    """Per method: ``N`` (episodes without error), and for ``success`` and each failure kind of
    :data:`imaginenav.eval.failures.FAILURE_KINDS` its count; ``unrecorded``: rows without a
    ``failure_kind`` (written before it was recorded)."""
    from imaginenav.eval.failures import FAILURE_KINDS

    out: dict[str, dict[str, Any]] = {}
    for r in results:
        if r.get("status", "ok") == "error":
            continue
        row = out.setdefault(
            str(r.get("method")),
            {"method": str(r.get("method")), "N": 0, "success": 0, **dict.fromkeys(FAILURE_KINDS, 0), "unrecorded": 0},
        )
        row["N"] += 1
        kind = r.get("failure_kind")
        key = kind if isinstance(kind, str) and kind in row and kind not in ("method", "N") else "unrecorded"
        row[key] += 1
    return list(out.values())


DETECTION_COLUMNS: tuple[str, ...] = ("method", "DetP", "DetR", "FalseStops", "Fired", "TrulySeen", "N")
"""Perception along the trajectories: the first "target found" of an episode checked against the ground
truth (``imaginenav.detectors.audit``), and STOPs called away from every view point."""


def detection_scores(results: Iterable[dict], *, n_boot: int = 2000, alpha: float = 0.05, seed: int = 0) -> list[dict]:
    """Per method, from the rows' audit fields: ``DetP`` (%), the share of episodes whose first
    detection was true among those where the detector fired; ``DetR`` (%), the share with a true
    first detection among those where the target was truly seen; ``FalseStops``, STOPs away from the
    goal (``failure_kind`` ``stop_away``) per 100 episodes; each with its bootstrap interval over
    episodes; ``Fired`` and ``TrulySeen`` count the episodes behind ``DetP`` and ``DetR``. Rows
    without audit fields (older results, agents without a detector) leave those None."""
    out: dict[str, dict[str, Any]] = {}
    grouped: dict[str, list[dict]] = {}
    for r in results:
        if r.get("status", "ok") != "error":
            grouped.setdefault(str(r.get("method")), []).append(r)
    for method, rows in grouped.items():
        fired = [bool(r["first_detection_true"]) for r in rows if r.get("detection_fired")]
        seen = [bool(r.get("first_detection_true")) for r in rows if r.get("target_truly_seen")]
        kinds = [r.get("failure_kind") for r in rows if r.get("failure_kind") is not None]
        row: dict[str, Any] = {"method": method, "N": len(rows), "Fired": len(fired), "TrulySeen": len(seen)}
        audited = any(r.get("detection_fired") is not None for r in rows)
        for column, values in (("DetP", fired), ("DetR", seen), ("FalseStops", [k == "stop_away" for k in kinds])):
            if values and (audited or column == "FalseStops"):
                mean, lo, hi = bootstrap_ci([float(v) for v in values], n_boot=n_boot, alpha=alpha, seed=seed)
                row.update({column: 100.0 * mean, f"{column}_lo": 100.0 * lo, f"{column}_hi": 100.0 * hi})
            else:
                row.update(dict.fromkeys((column, f"{column}_lo", f"{column}_hi")))
        if not audited:
            row["Fired"] = row["TrulySeen"] = None
        out[method] = row
    return list(out.values())


def failure_columns() -> tuple[str, ...]:
    """The failure table's columns."""
    from imaginenav.eval.failures import FAILURE_KINDS

    return ("method", "N", "success", *FAILURE_KINDS, "unrecorded")


def format_cell(row: dict, column: str, decimals: int = 1, ci: bool = True) -> str:
    """One table cell: a metric as ``mean [lo, hi]``, anything else as text; missing: an em dash."""
    value = row.get(column)
    if column in METRIC_BY_COLUMN or f"{column}_lo" in row:
        if value is None:
            return "—"
        text = f"{value:.{decimals}f}"
        lo, hi = row.get(f"{column}_lo"), row.get(f"{column}_hi")
        if ci and lo is not None and hi is not None:
            text += f" [{lo:.{decimals}f}, {hi:.{decimals}f}]"
        return text
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.{decimals}f}"
    return str(value)


def to_markdown(rows: Sequence[dict], columns: Sequence[str] = PAPER_COLUMNS, *, decimals: int = 1, ci: bool = True) -> str:
    """A GitHub-markdown table; metric cells read ``mean [lo, hi]`` (SR/SPL in percent)."""
    columns = list(columns)
    header = [COLUMN_LABELS.get(c, c) for c in columns]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" if c in _TEXT_COLUMNS else "---:" for c in columns) + "|",
    ]
    for row in rows:
        cells = [format_cell(row, c, decimals, ci).replace("|", "\\|") for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def to_csv(rows: Sequence[dict], path: str | os.PathLike, columns: Sequence[str] | None = None) -> Path:
    """Write rows to CSV (all keys, first-seen order, unless ``columns``); returns the path."""
    path = Path(path)
    if columns is None:
        columns = []
        for row in rows:
            columns.extend(k for k in row if k not in columns)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if row.get(k) is None else row.get(k) for k in columns})
    return path
