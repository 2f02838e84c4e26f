"""run.json: git revision, hashes (from ``imaginenav.core``), config and seeds, older records kept."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import subprocess
from pathlib import Path

import pytest

from imaginenav.core.files import file_sha256
from imaginenav.core.provenance import git_revision
from imaginenav.eval.runinfo import RunRecordError, write_run_record

REPO = Path(__file__).resolve().parents[2]


def test_git_revision_inside_and_outside_a_checkout(tmp_path):
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True)
    if head.returncode != 0:
        pytest.skip("this copy is not a git checkout with a commit: clone the repository to test git_revision")
    rev = git_revision(REPO)
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?", rev) and rev.startswith(head.stdout.strip())
    assert git_revision(tmp_path) is None
    assert git_revision(tmp_path / "does-not-exist") is None


def test_file_sha256_of_a_file_and_a_folder(tmp_path):
    (tmp_path / "w").mkdir()
    blob = b"weights" * 100_000
    (tmp_path / "w" / "a.bin").write_bytes(blob)
    assert file_sha256(tmp_path / "w" / "a.bin", chunk_bytes=4096) == hashlib.sha256(blob).hexdigest()
    folder = file_sha256(tmp_path / "w")
    (tmp_path / "w" / "b.json").write_text("{}")
    assert file_sha256(tmp_path / "w") != folder


@dataclasses.dataclass
class _Cfg:
    planner: str = "vlm"
    out: Path = Path("/tmp/x")


def test_write_run_record_fields_and_previous_record_kept(tmp_path):
    ckpt = tmp_path / "w2i.safetensors"
    ckpt.write_bytes(b"abc")
    path = write_run_record(tmp_path / "run", _Cfg(), {"run_seed": 7}, {"where2imagine": ckpt, "vlm": None})
    record = json.loads(path.read_text())
    assert path.name == "run.json"
    assert record["config"] == {"planner": "vlm", "out": "/tmp/x"}
    assert record["seeds"] == {"run_seed": 7}
    assert record["checkpoints"]["where2imagine"]["sha256"] == hashlib.sha256(b"abc").hexdigest()
    assert record["checkpoints"]["vlm"] is None
    assert record["package_version"] and record["python"] and record["platform"] and record["time_utc"]
    assert "numpy" in record["libraries"]

    write_run_record(tmp_path / "run", {"planner": "random"}, {"run_seed": 7})
    kept = sorted(p.name for p in (tmp_path / "run").glob("run.*.json"))
    assert len(kept) == 1 and json.loads((tmp_path / "run" / kept[0]).read_text())["config"]["planner"] == "vlm"
    assert json.loads(path.read_text())["config"] == {"planner": "random"}

    with pytest.raises(RunRecordError, match="'vlm' not found"):
        write_run_record(tmp_path / "run", {}, {}, {"vlm": tmp_path / "nope.pth"})
