"""Relabelling rows of a results file (``--adopt-oracle-rows``)."""

from __future__ import annotations

import json

from imaginenav.eval.results import read_results, rename_rows


def test_only_rows_of_the_old_name_and_fingerprint_move(tmp_path) -> None:
    path = tmp_path / "results.jsonl"
    rows = [
        {"method": "imaginenav", "episode_id": "1", "config_sha256": "old", "success": 1.0},
        {"method": "imaginenav", "episode_id": "2", "config_sha256": "other", "success": 0.0},  # another config: stays
        {"method": "imaginenav", "episode_id": "3", "config_sha256": "old", "success": 0.0},
        {"method": "imaginenav-oracle-perception", "episode_id": "3", "config_sha256": "new", "success": 1.0},  # taken
        {"method": "fbe", "episode_id": "1", "config_sha256": "old", "success": 1.0},
    ]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    counts = rename_rows(path, {("imaginenav", "old"): ("imaginenav-oracle-perception", "new")})
    assert counts == {"imaginenav-oracle-perception": 1}
    after = [(r["method"], r["episode_id"], r["config_sha256"]) for r in read_results(path)]
    assert after == [
        ("imaginenav-oracle-perception", "1", "new"),
        ("imaginenav", "2", "other"),
        ("imaginenav", "3", "old"),
        ("imaginenav-oracle-perception", "3", "new"),
        ("fbe", "1", "old"),
    ]
    assert rename_rows(tmp_path / "missing.jsonl", {("a", "x"): ("b", "y")}) == {"b": 0}
