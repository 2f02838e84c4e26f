"""The learned detector's thresholds, chosen on val episodes: ``imaginenav perception calibrate``.

The detector says "target found" in a view when the model's largest in-range target blob has at
least ``min_pixels`` pixels, counting only pixels nearer than ``max_distance``. Both are chosen here,
on episodes of a **val** split (never test), along real agent trajectories:

1. ``episodes`` val episodes are run with ``method`` (default ``no-imagination-oracle-perception``:
   the oracle's detector drives, so a trajectory is not cut short by the learned detector's own
   mistakes) through the evaluation runner (resumable, ``<work>/results.jsonl``); the detector is
   wrapped in a :class:`~imaginenav.detectors.audit.DetectionAudit` whose probe records, for every
   view the agent's detector was given, the ground truth's verdict (at least 20 in-range target
   pixels in one blob) and the model's largest target blob under each candidate depth limit.
2. Every (``min_pixels``, ``max_distance``) pair of the grid is replayed over those records: per
   episode the first view where the learned detector would fire is the event "target found", a true
   positive when the ground truth has the target in that view. Precision is over the episodes where
   it fires, recall over those where the target was truly seen.
3. The pair with the highest F-beta is chosen (``beta`` 0.5 by default: precision counts more than
   recall, since a false "target found" sends the agent to STOP at the wrong object and ends the
   episode, while a miss is mostly made up by a later, closer view; on 60 val episodes `imaginenav`
   with the F0.5 choice, min_pixels 640, found 50.0% against 40.0% with the F1 choice, 240; ties:
   the higher precision, then the larger ``min_pixels``); with ``write`` it is recorded in the
   checkpoint's JSON (``detector``), where the ``learned`` detector reads its defaults.
4. With ``navigate`` (a method, e.g. ``imaginenav``), the replay only fixes ``max_distance``:
   that method then runs end to end on the same val episodes once per ``navigate_min_pixels``
   candidate, with the learned detector at that min_pixels, and the candidate with the highest
   success rate (ties: SPL, then the larger min_pixels) is written. The replayed event misses what
   navigation pays for: on 60 val episodes min_pixels 640 and 960 replay to the same precision
   (81.8%, 82.1%), yet `imaginenav` found 50.0% and 55.0% with them.

The replay holds the trajectory fixed: an agent driven by the learned detector would have turned
toward its first (possibly false) detection, so the scores are those of the event, not of a run.
``<out>`` (markdown) has the whole grid; the command's last line is JSON.

:func:`trajectory_detection` scores a finished evaluation's rows the same way (the first "target
found" per episode against the ground truth, and false stops), for ``imaginenav perception evaluate
--trajectories``. Both live here, above ``perception``, because they run or read episodes.
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_text

__all__ = [
    "PerceptionCalibrateOptions",
    "calibrate_detector",
    "replay_thresholds",
    "choose_thresholds",
    "record_episode",
    "parse_limits",
    "trajectory_detection",
]

log = logging.getLogger(__name__)


class CalibrationError(InputError, ValueError):
    """A calibration that cannot run (no val dataset, a test split, an empty grid), or a results
    file without detection audits."""


@dataclass
class PerceptionCalibrateOptions:
    """What ``imaginenav perception calibrate`` does."""

    dataset: str | None = None
    """Dataset folder with a val split (required)."""
    split: str = "val"
    """Split of the episodes (test is refused: thresholds are never tuned on test)."""
    episodes: int = 60
    """Episodes run (sampled over goal categories and houses)."""
    method: str = "no-imagination-oracle-perception"
    """Method whose trajectories are recorded (an oracle-perception one keeps them independent of
    the learned detector)."""
    checkpoint: str | None = None
    """Segmentation checkpoint calibrated (None: the packaged one)."""
    resolution: int = 128
    """Image width and height of the episodes, pixels (the standard protocol's 128); the learned
    detector scales the chosen min_pixels to other image sizes by their pixel count."""
    min_pixels: str = "80,160,240,320,480,640,960,1280"
    """Candidate min_pixels, comma-separated."""
    max_distance: str = "1.5,2.0,2.5,none"
    """Candidate max_distance in metres, comma-separated ('none': the sensor's range)."""
    beta: float = 0.5
    """The choice maximises F-beta of the first-detection event: beta < 1 weighs precision more
    (a false "target found" usually ends the episode; a miss is usually made up later), 1 is F1."""
    work: str | None = None
    """Folder of the recorded episodes (results.jsonl; resumable) (required)."""
    workers: int = 2
    """Episodes run in parallel."""
    seed: int = 0
    """Run seed (episode seeds derive from it) and the episode sample's seed."""
    navigate: str | None = None
    """A method run end to end on the episodes for each ``navigate_min_pixels`` candidate (at the
    replay's max_distance); the highest success rate chooses min_pixels (None: the replay's choice)."""
    navigate_min_pixels: str = "240,640,960,1280"
    """Candidate min_pixels of the navigation stage, comma-separated."""
    write: bool = True
    """Record the chosen thresholds in the checkpoint's JSON (the learned detector's defaults)."""
    out: str = "docs/perception_calibration.md"
    """Markdown file written (the grid and the choice)."""
    progress: bool = True
    """tqdm progress bar of the episodes."""


def parse_limits(text: str) -> list[float | None]:
    """``"none,2.5,4"`` -> ``[None, 2.5, 4.0]`` (positive distances; 'none' is the sensor's range)."""
    out: list[float | None] = []
    for part in (p.strip().lower() for p in str(text).split(",") if p.strip()):
        if part == "none":
            out.append(None)
            continue
        try:
            value = float(part)
        except ValueError:
            raise CalibrationError(f"max_distance candidate {part!r} is neither a number nor 'none'") from None
        if not value > 0 or not math.isfinite(value):
            raise CalibrationError(f"max_distance candidate {part!r} must be a positive number")
        out.append(value)
    if not out:
        raise CalibrationError("no max_distance candidate given")
    return out


def _parse_pixels(text: str) -> list[int]:
    try:
        values = [int(p) for p in str(text).split(",") if p.strip()]
    except ValueError:
        raise CalibrationError(f"min_pixels candidates must be integers, got {text!r}") from None
    if not values or min(values) < 1:
        raise CalibrationError(f"min_pixels candidates must be integers >= 1, got {text!r}")
    return values


def record_episode(job: Any) -> dict[str, Any]:
    """Runner function: one episode with an audited, probed detector; the row holds its view records
    (``views``: ``[call, view, truth_pixels, fired, blob per depth limit...]``)."""
    from imaginenav.compose.episode import agent_records
    from imaginenav.compose.episode import run_episode as run_config_episode
    from imaginenav.detectors.audit import DetectionAudit, LearnedBlobProbe
    from imaginenav.eval.episode import _env_for, audit_detector, outcome_fields
    from imaginenav.eval.methods import JobConfig
    from imaginenav.perception.segmenter import shared_segmenter

    config = dict(job.config)
    probe_config = config.pop("calibration")
    limits = [None if d is None else float(d) for d in probe_config["max_distances"]]
    probe = LearnedBlobProbe(shared_segmenter(probe_config["checkpoint"]), limits)
    run_config = JobConfig.from_dict(config).run_config(split=job.split, seed=job.seed)
    run = run_config_episode(
        run_config, make_env=_env_for, episode_id=job.episode_id, prepare_agent=lambda a, e: audit_detector(a, e, probe=probe)
    )
    audit = getattr(run.agent, "detector", None)
    if not isinstance(audit, DetectionAudit):
        raise CalibrationError(f"method of job {job.method!r} has no detector to calibrate against")
    _, events = agent_records(run.agent)
    row = dict(run.metrics)
    row.update(outcome_fields(run.env, run.agent, run.metrics, events, max_steps=run.env.max_steps))
    row["views"] = [[r.call, r.view, r.truth_pixels, int(r.fired), *r.learned_blobs] for r in audit.records]
    return row


def f_beta(precision: float | None, recall: float | None, beta: float) -> float:
    """F-beta of a precision and recall (0 when either is 0 or undefined)."""
    if not precision or not recall:
        return 0.0
    b2 = beta * beta
    return (1 + b2) * precision * recall / (b2 * precision + recall)


def replay_thresholds(
    rows: list[dict[str, Any]], min_pixels: list[int], limits: list[float | None], beta: float = 0.5
) -> list[dict[str, Any]]:
    """Per (min_pixels, max_distance): the first-detection event's precision, recall, F1 and
    F-beta over ``rows`` (each with its ``views`` records), and how many episodes fired and were
    truly seen."""
    from imaginenav.detectors.audit import GROUND_TRUTH_MIN_PIXELS

    grid = []
    for k, limit in enumerate(limits):
        for pixels in min_pixels:
            fired = true_first = seen = 0
            for row in rows:
                views = row["views"]
                seen += any(v[2] >= GROUND_TRUTH_MIN_PIXELS for v in views)
                first_call = next((v[0] for v in views if v[4 + k] >= pixels), None)
                if first_call is None:
                    continue
                fired += 1
                at_first = [v for v in views if v[0] == first_call and v[4 + k] >= pixels]
                true_first += any(v[2] >= GROUND_TRUTH_MIN_PIXELS for v in at_first)
            precision = true_first / fired if fired else None
            recall = true_first / seen if seen else None
            grid.append(
                {
                    "min_pixels": pixels,
                    "max_distance": limit,
                    "precision": precision,
                    "recall": recall,
                    "f1": f_beta(precision, recall, 1.0),
                    "f_beta": f_beta(precision, recall, beta),
                    "fired": fired,
                    "truly_seen": seen,
                    "true_first": true_first,
                }
            )
    return grid


def choose_thresholds(grid: list[dict[str, Any]]) -> dict[str, Any]:
    """The grid entry with the highest F-beta (``f_beta``, else F1 for a grid without it; ties:
    higher precision, then larger min_pixels)."""
    if not grid:
        raise CalibrationError("empty threshold grid")
    return max(grid, key=lambda g: (g.get("f_beta", g["f1"]), g["precision"] or 0.0, g["min_pixels"]))


def _markdown(
    result: dict[str, Any], grid: list[dict[str, Any]], command: str, navigation: list[dict[str, Any]] | None = None
) -> str:
    def pct(v: float | None) -> str:
        return "—" if v is None else f"{100 * v:.1f}"

    chosen = result["chosen"]
    lines = [
        "# The learned detector's thresholds, chosen on val episodes",
        "",
        f"Made by `{command}` (do not edit by hand): {result['episodes']} episodes of the `{result['split']}` split of",
        f"`{result['dataset']}` at {result['resolution']}² pixels, driven by `{result['method']}`; every view its detector was given was replayed",
        "through the learned model under each pair of thresholds (the module docstring of",
        "`imaginenav.eval.perception` says how). The event scored is the episode's first",
        '"target found": true when the ground truth has at least 20 in-range target pixels in that view.',
        "",
        f"Chosen ({'max_distance by the replay, then min_pixels by the success rate of ' + result['navigate'] + ' (below)' if navigation else 'highest F' + format(result['beta'], 'g')}): **min_pixels {chosen['min_pixels']}, max_distance "
        f"{'the sensor range' if chosen['max_distance'] is None else str(chosen['max_distance']) + ' m'}** — precision "
        f"{pct(chosen['precision'])} %, recall {pct(chosen['recall'])} % ({chosen['true_first']} true first detections, "
        f"{chosen['fired']} episodes fired, {chosen['truly_seen']} with the target truly seen).",
        "",
        f"Checkpoint: `{result['checkpoint']}`{' (thresholds written to its JSON)' if result['written'] else ''}.",
        "",
        f"| min_pixels | max_distance (m) | precision (%) | recall (%) | F1 | F{result['beta']:g} | fired | truly seen |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g in grid:
        limit = "sensor range" if g["max_distance"] is None else f"{g['max_distance']:g}"
        lines.append(
            f"| {g['min_pixels']} | {limit} | {pct(g['precision'])} | {pct(g['recall'])} | {g['f1']:.3f} | {g['f_beta']:.3f} | {g['fired']} | {g['truly_seen']} |"
        )
    if navigation:
        lines += [
            "",
            f"## Navigation: `{result['navigate']}` on the same episodes, per min_pixels (max_distance as chosen above)",
            "",
            "| min_pixels | SR (%) | SPL (%) | STOP away | never detected | episodes |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {n['min_pixels']} | {pct(n['success_rate'])} [{pct(n['success_rate_ci'][0])}, {pct(n['success_rate_ci'][1])}] | {pct(n['spl'])} | {n['stop_away']} | {n['never_detected']} | {n['episodes']} |"
            for n in navigation
        ]
    return "\n".join(lines) + "\n"


def _write_detector(
    config_path: Path,
    weights: Path,
    chosen: dict[str, Any],
    resolution: tuple[int, int],
    options: Any,
    episodes: int,
    *,
    objective: str,
) -> None:
    """The ``detector`` record of the checkpoint's JSON (the learned detector's defaults)."""
    from imaginenav.perception.checkpoint import read_checkpoint_config

    data = json.loads(config_path.read_text()) if config_path.is_file() else read_checkpoint_config(weights)
    data["detector"] = {
        "min_pixels": int(chosen["min_pixels"]),
        "max_distance": chosen["max_distance"],
        "resolution": list(resolution),
        "calibrated_on": {
            "dataset": Path(options.dataset).name,
            "split": options.split,
            "episodes": episodes,
            "method": options.method,
        },
        "precision": chosen["precision"],
        "recall": chosen["recall"],
        "objective": objective,
    }
    atomic_write_text(config_path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def _navigation_scores(
    options: PerceptionCalibrateOptions, ids: list[str], resolution: tuple[int, int], work: Path
) -> list[dict[str, Any]]:
    """Success rate and SPL of ``options.navigate`` on the episodes ``ids`` per min_pixels candidate
    (one results file each under ``<work>/navigate_<min_pixels>/``, resumable). Jobs are built as
    ``imaginenav eval --methods M --detector-opt min_pixels=N`` builds them, so such a run's rows
    are the same rows."""
    import dataclasses

    from imaginenav.eval.aggregate import aggregate, failure_counts
    from imaginenav.eval.jobs import build_jobs
    from imaginenav.eval.methods import JobConfig, resolve_methods
    from imaginenav.eval.runner import run_jobs
    from imaginenav.perception.checkpoint import checkpoint_paths, default_checkpoint_path

    name = str(options.navigate)
    base = resolve_methods([name])[name]
    # The packaged model is every run's default: named only when another one is calibrated, so
    # the jobs stay those of a plain `imaginenav eval --detector-opt min_pixels=N`.
    custom = bool(options.checkpoint) and (
        Path(checkpoint_paths(str(options.checkpoint))[0]).resolve()
        != Path(checkpoint_paths(default_checkpoint_path())[0]).resolve()
    )
    if base.detector != "learned":
        raise CalibrationError(f"--navigate {name}: its detector is {base.detector!r}, not the learned one being calibrated")
    out = []
    for pixels in _parse_pixels(options.navigate_min_pixels):
        detector_options: dict[str, Any] = {"min_pixels": pixels}
        planner_options = base.planner_options
        if custom:
            detector_options["checkpoint"] = str(options.checkpoint)
            if base.planner == "semantic":
                planner_options = {**(planner_options or {}), "perception_checkpoint": str(options.checkpoint)}
        method = dataclasses.replace(base, detector_options=detector_options, planner_options=planner_options)
        config = JobConfig(method=method, dataset_root=str(options.dataset), resolution=resolution).to_dict()
        jobs = build_jobs({name: config}, ids, split=options.split, run_seed=options.seed)
        rows = run_jobs(
            jobs, "imaginenav.eval.episode:run_episode", work / f"navigate_{pixels}" / "results.jsonl",
            workers=options.workers, progress=options.progress,
        )  # fmt: skip
        done = [r for r in rows if r.get("status", "ok") == "ok"]
        if not done:
            raise CalibrationError(f"no navigation episode finished at min_pixels {pixels} (see {work})")
        scores, failures = aggregate(done)[0], failure_counts(done)[0]
        out.append(
            {
                "min_pixels": pixels,
                "success_rate": scores["SR"] / 100.0,
                "success_rate_ci": [scores["SR_lo"] / 100.0, scores["SR_hi"] / 100.0],
                "spl": scores["SPL"] / 100.0,
                "stop_away": failures["stop_away"],
                "never_detected": failures["never_detected"],
                "episodes": len(done),
            }
        )
        log.info("navigation at min_pixels %d: SR %.3f over %d episodes", pixels, out[-1]["success_rate"], len(done))
    return out


def calibrate_detector(options: PerceptionCalibrateOptions, command: str = "imaginenav perception calibrate") -> dict[str, Any]:
    """Record the episodes (resuming), replay the grid, choose, write; returns the result."""
    from imaginenav.eval.jobs import build_jobs
    from imaginenav.eval.methods import JobConfig, resolve_methods
    from imaginenav.eval.runner import run_jobs
    from imaginenav.eval.sampling import episode_keys, sample_episodes
    from imaginenav.perception.checkpoint import checkpoint_paths, default_checkpoint_path, read_checkpoint_config
    from imaginenav.world.episode_io import read_dataset

    if not options.dataset or not options.work:
        raise CalibrationError("perception calibrate needs --dataset FOLDER (with a val split) and --work FOLDER")
    if options.split == "test":
        raise CalibrationError("thresholds are never tuned on test: calibrate on a val split")
    pixels, limits = _parse_pixels(options.min_pixels), parse_limits(options.max_distance)
    if not float(options.beta) > 0:
        raise CalibrationError(f"beta must be positive, got {options.beta}")
    if options.navigate and not options.write:
        raise CalibrationError("--navigate writes the checkpoint's thresholds (its runs read them): drop --no-write")
    weights, config_path = checkpoint_paths(options.checkpoint or default_checkpoint_path())
    read_checkpoint_config(weights)  # a clear error before any episode when it is missing
    ids = sample_episodes(episode_keys(read_dataset(options.dataset, options.split).episodes), options.episodes, options.seed)
    method = resolve_methods([options.method])[options.method]
    resolution = (int(options.resolution), int(options.resolution))
    job_config = JobConfig(method=method, dataset_root=str(options.dataset), resolution=resolution).to_dict()
    job_config["calibration"] = {"checkpoint": str(weights), "max_distances": limits}
    jobs = build_jobs({options.method: job_config}, ids, split=options.split, run_seed=options.seed)
    work = Path(options.work)
    rows = run_jobs(
        jobs, "imaginenav.eval.perception:record_episode", work / "results.jsonl", workers=options.workers,
        progress=options.progress,
    )  # fmt: skip
    ok = [r for r in rows if r.get("status", "ok") == "ok" and "views" in r]
    if len(ok) < len(rows):
        log.warning("%d of %d calibration episodes failed; calibrating on the rest", len(rows) - len(ok), len(rows))
    if not ok:
        raise CalibrationError(f"no calibration episode finished (see {work / 'results.jsonl'})")
    grid = replay_thresholds(ok, pixels, limits, float(options.beta))
    chosen = choose_thresholds(grid)
    result: dict[str, Any] = {
        "dataset": str(options.dataset),
        "split": options.split,
        "method": options.method,
        "episodes": len(ok),
        "checkpoint": str(weights),
        "resolution": resolution[0],
        "beta": float(options.beta),
        "navigate": options.navigate,
        "chosen": chosen,
        "written": False,
    }
    navigation: list[dict[str, Any]] = []
    if options.navigate:
        # The navigation runs read max_distance from the checkpoint, as every run does.
        _write_detector(config_path, weights, chosen, resolution, options, len(ok), objective=f"F{float(options.beta):g}")
        navigation = _navigation_scores(options, ids, resolution, work)
        best = max(navigation, key=lambda n: (n["success_rate"], n["spl"], n["min_pixels"]))
        chosen = dict(
            next(
                (g for g in grid if g["min_pixels"] == best["min_pixels"] and g["max_distance"] == chosen["max_distance"]), chosen
            ),
            min_pixels=best["min_pixels"],
        )
        result["chosen"] = chosen
        result["navigation"] = navigation
    if options.write:
        objective = f"success rate of {options.navigate}" if options.navigate else f"F{float(options.beta):g}"
        _write_detector(config_path, weights, chosen, resolution, options, len(ok), objective=objective)
        result["written"] = True
    out = Path(options.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, _markdown(result, grid, command, navigation))
    result["report"] = str(out)
    return result


def trajectory_detection(path: str | os.PathLike) -> dict[str, Any]:
    """Detection along trajectories per method of a results file (rows with a detection audit only),
    as ``imaginenav perception evaluate --trajectories`` reports it."""
    from imaginenav.eval.aggregate import detection_scores
    from imaginenav.eval.results import load_results

    if not Path(path).is_file():
        raise CalibrationError(f"--trajectories {path}: no such results file")
    rows = [r for r in load_results(path) if r.get("detection_fired") is not None]
    if not rows:
        raise CalibrationError(f"--trajectories {path}: no row carries a detection audit (rows of an older evaluation?)")
    if any(r.get("split") in ("train", "val") for r in rows):
        log.warning("--trajectories %s holds rows of a train or val split: these figures are not test figures", path)
    return {"trajectories": str(path), "trajectory_detection": detection_scores(rows)}
