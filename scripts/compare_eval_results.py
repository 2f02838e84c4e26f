"""Are two evaluations the same, job by job? For checking that a change kept behaviour.

    .venv/bin/python scripts/compare_eval_results.py OLD_OUT NEW_OUT

Reads each folder's ``results.jsonl`` (one row per job, as the eval runner keeps them) and compares
every row of the same (method, episode_id) after dropping the keys that differ between two runs of
one job (``wall_time_s``) and those that hold the output folder's path (``run_folder``; and
``config_sha256``, which fingerprints a config holding the dataset's path: with both runs made
from the same paths, pass ``--keep-fingerprint``). Where both runs wrote run folders, their
``events.jsonl`` are compared byte for byte. Exit status 0 when everything matches, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from imaginenav.eval.results import NONDETERMINISTIC_KEYS, load_results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", type=Path, help="the first eval's --out folder")
    parser.add_argument("new", type=Path, help="the second eval's --out folder")
    parser.add_argument("--keep-fingerprint", action="store_true", help="compare config_sha256 too")
    args = parser.parse_args(argv)
    skip = {*NONDETERMINISTIC_KEYS, "run_folder", *(() if args.keep_fingerprint else ("config_sha256",))}
    old = {(r["method"], r["episode_id"]): r for r in load_results(args.old / "results.jsonl")}
    new = {(r["method"], r["episode_id"]): r for r in load_results(args.new / "results.jsonl")}
    problems = [f"only in {args.old}: {k}" for k in sorted(set(old) - set(new))]
    problems += [f"only in {args.new}: {k}" for k in sorted(set(new) - set(old))]
    same_events = compared_events = 0
    for key in sorted(set(old) & set(new)):
        a = {k: v for k, v in old[key].items() if k not in skip}
        b = {k: v for k, v in new[key].items() if k not in skip}
        if a != b:
            changed = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            problems.append(f"{key}: {', '.join(f'{k} {a.get(k)!r} -> {b.get(k)!r}' for k in changed)}")
        folders = [Path(r["run_folder"]) / "events.jsonl" for r in (old[key], new[key]) if r.get("run_folder")]
        if len(folders) == 2 and all(f.exists() for f in folders):
            compared_events += 1
            same_events += folders[0].read_bytes() == folders[1].read_bytes()
    for line in problems:
        print(line)
    identical = len(set(old) & set(new)) - sum(1 for p in problems if p.startswith("("))
    print(
        f"{identical} of {len(old)} / {len(new)} jobs identical (ignoring {', '.join(sorted(skip))}); "
        f"events.jsonl identical in {same_events} of {compared_events} run folders"
    )
    return 0 if not problems and same_events == compared_events else 1


if __name__ == "__main__":
    sys.exit(main())
