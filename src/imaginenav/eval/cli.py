"""``imaginenav eval``: methods x episodes, in parallel and resumable, into tables and a report.

Examples::

    imaginenav eval --dataset data/builtin --split val --episodes 50 --table 2 --workers 2 --out outputs/eval
    imaginenav eval --proposer uniform --synthesizer oracle --episodes 20   # one method from component flags
    imaginenav eval --methods imaginenav,fbe,random --episodes 20 --out outputs/eval_t1
    imaginenav eval --methods imaginenav-vlm --vlm-model gpt-4o-mini --episodes 100 --dry-run
    imaginenav eval ... --ray auto          # Ray tasks on a cluster

Running the same command again skips the episodes already in ``<out>/results.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)

__all__ = ["add_eval_arguments", "run_eval_command", "evaluate"]

EPISODE_FN = "imaginenav.eval.episode:run_episode"
EST_CYCLES_PER_EPISODE = 12
"""Planning cycles per episode assumed by the dry run's estimate (measured on the built-in world)."""


def add_eval_arguments(p: argparse.ArgumentParser) -> None:
    from imaginenav.factory import add_component_arguments

    add_component_arguments(p)  # --dataset --split --env --env-opt, components, --panorama, --vlm-*, --seed
    p.add_argument("--episodes", type=int, default=None, help="first N episodes of the split (default: all)")
    p.add_argument("--methods", default=None, help="comma-separated named methods (imaginenav.eval.methods)")
    p.add_argument("--table", choices=["1", "2", "all"], default=None, help="the paper's table 1 or 2 methods")
    p.add_argument("--max-steps", type=int, default=None, help="episode step limit (default 500, habitat's)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="'auto', 'local' or host:port: run episodes as Ray tasks")
    p.add_argument("--out", default="outputs/eval")
    p.add_argument("--run-folders", action="store_true", help="write a run folder per episode (pictures)")
    p.add_argument("--vlm-cache", default=None, help="VLM response cache folder (default <out>/vlm_cache)")
    p.add_argument("--max-vlm-calls", type=int, default=None, help="cap on VLM calls for the run")
    p.add_argument("--max-cost-usd", type=float, default=None, help="cap on estimated VLM cost for the run")
    p.add_argument("--dry-run", action="store_true", help="print the job count and VLM cost estimate, call nothing")
    p.add_argument("--no-progress", action="store_true")


def _custom_method(args) -> dict[str, dict[str, Any]]:
    """Without --methods/--table: one method from the component flags (as ``imaginenav run``)."""
    from imaginenav.factory import _parse_opts

    method: dict[str, Any] = {"agent": "imaginenav"}
    for kind in ("proposer", "synthesizer", "planner", "detector", "controller"):
        method[kind] = getattr(args, kind)
        method[f"{kind}_options"] = _parse_opts(getattr(args, f"{kind}_opt"))
    name = "-".join(str(method[k]).split(":")[-1] for k in ("proposer", "synthesizer", "planner", "controller"))
    return {name: method}


def _method_names(args) -> list[str]:
    from imaginenav.eval.methods import TABLE1_METHODS, TABLE2_METHODS

    if args.methods:
        names = [m.strip() for m in args.methods.split(",") if m.strip()]
    elif args.table == "1":
        names = list(TABLE1_METHODS)
    elif args.table == "2":
        names = list(TABLE2_METHODS)
    else:
        names = list(dict.fromkeys(TABLE1_METHODS + TABLE2_METHODS))
    if args.vlm_model or args.vlm_base_url:
        names += [f"{n}-vlm" for n in names if n not in ("random", "fbe") and not n.endswith("-vlm")]
    return names


def _vlm_options(args, out: Path, workers: int) -> dict[str, Any] | None:
    if not (args.vlm_model or args.vlm_base_url):
        return None
    opts: dict[str, Any] = {"cache_dir": str(args.vlm_cache or out / "vlm_cache")}
    if args.vlm_model:
        opts["model"] = args.vlm_model
    if args.vlm_base_url:
        opts["base_url"] = args.vlm_base_url
    if args.vlm_api_key_env:
        opts["api_key_env"] = args.vlm_api_key_env
    # Caps are enforced by each worker's client: the run's cap is shared out evenly.
    if args.max_vlm_calls is not None:
        opts["max_calls"] = max(1, args.max_vlm_calls // workers)
    if args.max_cost_usd is not None:
        opts["max_cost_usd"] = args.max_cost_usd / workers
    return opts


def dry_run_estimate(num_vlm_episodes: int, vlm: dict[str, Any], cycles_per_episode: int = EST_CYCLES_PER_EPISODE) -> dict[str, Any]:
    """Calls, tokens and USD a VLM run would cost, before any call (one call per cycle)."""
    from imaginenav.vlm.client import VLMConfig, estimate_cost, estimate_image_tokens

    config = VLMConfig(**{k: v for k, v in vlm.items() if k in VLMConfig.__dataclass_fields__})
    calls = num_vlm_episodes * cycles_per_episode
    # Six 256x256 tiles stitched 3x2 with label strips: about 780 x 560 pixels, plus ~350 prompt tokens.
    prompt_tokens = estimate_image_tokens(780, 560, detail=config.image_detail, model=config.model) + 350
    return {
        "vlm_episodes": num_vlm_episodes,
        "calls": calls,
        "prompt_tokens_per_call": prompt_tokens,
        "estimated_cost_usd": round(estimate_cost(calls, prompt_tokens, 120, config=config), 4),
    }


def evaluate(args) -> dict[str, Any]:
    """Run the evaluation described by ``args``; returns the aggregate rows and output paths."""
    from imaginenav.eval.aggregate import aggregate, aggregate_by_category, to_csv, to_markdown
    from imaginenav.eval.methods import resolve_methods
    from imaginenav.eval.report import write_report
    from imaginenav.eval.runinfo import write_run_record
    from imaginenav.eval.runner import build_jobs, run_jobs
    out = Path(args.out)
    workers = max(1, int(args.workers))
    vlm = _vlm_options(args, out, workers)
    if args.methods or args.table:
        methods = resolve_methods(_method_names(args), vlm=vlm)
    else:
        methods = _custom_method(args)
        for m in methods.values():
            if m["planner"] == "vlm" or m["detector"] == "vlm":
                for kind in ("planner", "detector"):
                    if m[kind] == "vlm":
                        m[f"{kind}_options"] = {**(vlm or {}), **m[f"{kind}_options"]}
    episode_ids = _episode_ids(args)
    if args.episodes is not None:
        episode_ids = episode_ids[: args.episodes]
    common = {
        "dataset_root": str(args.dataset),
        "env": args.env,
        "env_options": _parse_env_opts(args),
        "resolution": args.resolution,
        "panorama": args.panorama,
        "max_steps": args.max_steps,
    }
    if args.run_folders:
        common["run_folders"] = str(out / "episodes")
    jobs = build_jobs({name: {**common, "method": m} for name, m in methods.items()}, episode_ids, split=args.split, run_seed=args.seed)
    vlm_episodes = sum(1 for j in jobs if j.config["method"].get("planner") == "vlm")
    if args.dry_run:
        estimate = dry_run_estimate(vlm_episodes, vlm or {}) if vlm else {"vlm_episodes": 0, "calls": 0, "estimated_cost_usd": 0.0}
        return {"dry_run": True, "jobs": len(jobs), "methods": list(methods), **estimate}
    out.mkdir(parents=True, exist_ok=True)
    write_run_record(out, {"methods": methods, "args": {k: v for k, v in vars(args).items() if k != "func"}}, {"run": args.seed}, _checkpoints(methods))
    ray_address = args.ray
    rows = run_jobs(
        jobs, EPISODE_FN, out / "results.jsonl", workers=workers, ray_address=ray_address, progress=not args.no_progress
    )
    ok = [r for r in rows if r.get("status") == "ok"]
    table = aggregate(rows)
    table_md = to_markdown(table)
    (out / "table.md").write_text(table_md + "\n")
    to_csv(table, out / "table.csv")
    by_cat = aggregate_by_category(rows)
    (out / "table_by_category.md").write_text(to_markdown(by_cat, columns=("method", "object_category", "SR", "SPL", "N")) + "\n")
    to_csv(by_cat, out / "table_by_category.csv")
    links = {(r["method"], r["episode_id"]): str(Path(r["run_folder"]).relative_to(out)) for r in ok if r.get("run_folder")}
    report = write_report(out, rows, title=f"ImagineNav evaluation: {args.split}, {len(episode_ids)} episodes", episode_links=links)
    usage = {
        "vlm_calls": sum(int(r.get("vlm_calls", 0)) for r in ok),
        "vlm_cost_usd": round(sum(float(r.get("vlm_cost_usd", 0.0)) for r in ok), 4),
    }
    return {"table": table_md, "report": str(report), "results": str(out / "results.jsonl"), "episodes": len(ok), "errors": len(rows) - len(ok), **usage}


def _parse_env_opts(args) -> dict[str, Any]:
    from imaginenav.factory import _parse_opts

    return _parse_opts(args.env_opt)


def _episode_ids(args) -> list[str]:
    """The split's episode ids: read from the built-in dataset, or asked of the env adapter."""
    if args.env == "builtin":
        from imaginenav.world.episodes import read_dataset

        return [str(e.episode_id) for e in read_dataset(args.dataset, args.split).episodes]
    from imaginenav.factory import RunConfig, build_env

    env = build_env(RunConfig(env=args.env, env_options=_parse_env_opts(args), dataset_root=args.dataset, split=args.split))
    try:
        return [str(e.episode_id) for e in env.episodes]
    finally:
        env.close()


def _checkpoints(methods: dict[str, dict[str, Any]]) -> dict[str, str]:
    """Checkpoints the methods load, for the run record's hashes."""
    out = {}
    if any(m.get("proposer") == "where2imagine" for m in methods.values()):
        from imaginenav.proposers.where2imagine import default_checkpoint_path

        path = default_checkpoint_path()
        if Path(path).exists():
            out["where2imagine"] = str(path)
    return out


def run_eval_command(args) -> int:
    result = evaluate(args)
    if result.get("dry_run"):
        print(json.dumps(result, indent=2))
        return 0
    print(result["table"])
    print(f"\n{result['episodes']} episodes ({result['errors']} errors); VLM calls {result['vlm_calls']}, "
          f"estimated cost ${result['vlm_cost_usd']}\nreport: {result['report']}")
    return 0 if result["errors"] == 0 else 1
