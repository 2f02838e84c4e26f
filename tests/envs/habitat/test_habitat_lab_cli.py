"""Our CLI with ``--env habitat`` on habitat-lab's real code, with a stand-in for habitat-sim alone.

Each command runs in the habitat-lab test venv (``habitat_lab_checks.py cli``): habitat-lab's own
``habitat.Env``, dataset reader, ObjectNav task, actions, sensors (gps, compass, objectgoal, depth
clipping) and measures (``DistanceToGoal``, ``Success``, ``SPL``, ``SoftSPL``), and its ``HabitatSim``
wrapper over ``standin_sim/habitat_sim`` (the built-in world's houses behind habitat-sim's API: the
scene an episode names is a ``world make`` house, rendered by our renderer, our nav grid its navmesh).
Our dependencies that venv lacks come from this venv's site-packages, appended after habitat-lab's
(habitat-lab's numpy 1.26.4 wins; see ``habitat_lab_checks.py``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sysconfig
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SRC = HERE.parents[2] / "src"
CHECKS = HERE / "habitat_lab_checks.py"

pytestmark = pytest.mark.gl  # the stand-in habitat-sim renders with the built-in renderer


def _imaginenav(python: str, args: list[str], cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    """``imaginenav ARGS`` in the habitat-lab venv on the stand-in habitat-sim."""
    env = dict(os.environ, PYTHONPATH=str(SRC), IMAGINENAV_PROJECT_SITE=sysconfig.get_paths()["purelib"], LP_NUM_THREADS="1")
    done = subprocess.run([python, str(CHECKS), "cli", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=timeout)
    assert done.returncode == 0, done.stderr[-4000:]
    return done


def _habitat_options(root: Path, steps: int) -> list[str]:
    """habitat's ObjectNav on the world make output: its episodes and scenes, a small camera."""
    opts = {"data_path": f"{root}/{{split}}/{{split}}.json.gz", "scenes_dir": str(root), "width": 64, "height": 48}
    out = ["--env", "habitat"]
    for key, value in {**opts, "max_episode_steps": steps}.items():
        out += ["--env-opt", f"{key}={value}"]
    return out


def _first_episode(root: Path) -> tuple[str, str]:
    """(habitat's id ``<scene>:<id>``, our built-in id) of the first episode of the first scene."""
    import gzip

    content = sorted((root / "val" / "content").glob("*.json.gz"))[0]
    episode = json.loads(gzip.open(content).read())["episodes"][1]
    scene = Path(episode["scene_id"]).name.split(".")[0]
    return f"{scene}:1", str(episode["episode_id"])


def test_run_on_habitat_lab_matches_the_builtin_worlds_metrics(habitat_lab_python, builtin_dataset, tmp_path):
    """``run --env habitat`` end to end; habitat-lab's own measures of a seeded random walk equal
    our built-in env's metrics of the same walk in the same house (same steps, collisions, and
    distance to the goal's view points)."""
    from imaginenav.cli import main

    root = Path(builtin_dataset)
    habitat_id, builtin_id = _first_episode(root)
    out = tmp_path / "habitat_run"
    args = ["run", *_habitat_options(root, 30), "--agent", "random", "--episode", habitat_id, "--out", str(out)]
    _imaginenav(habitat_lab_python, args, tmp_path)
    got = json.loads((out / "metrics.json").read_text())
    assert got["episode_id"] == habitat_id and got["num_steps"] == 30
    assert {"distance_to_goal", "success", "spl", "soft_spl", "collisions"} <= set(got)
    assert (out / "topdown.png").is_file() and (out / "index.html").is_file()
    ours = tmp_path / "builtin_run"
    rc = main(
        ["run", "--dataset", str(root), "--split", "val", "--agent", "random"]
        + ["--episode", builtin_id, "--max-steps", "30", "--out", str(ours)]
    )
    assert rc == 0
    want = json.loads((ours / "metrics.json").read_text())
    assert got["object_category"] == want["object_category"]
    assert got["collisions"] == want["collisions"] and got["success"] == want["success"]
    for key in ("distance_to_goal", "spl", "soft_spl"):
        assert got[key] == pytest.approx(want[key], abs=1e-4), key  # float32 positions in habitat-sim


def test_eval_with_run_folders_and_report_on_habitat_lab(habitat_lab_python, builtin_dataset, tmp_path):
    """``eval --env habitat`` (random and imaginenav) with run folders and the HTML report."""
    out = tmp_path / "eval"
    args = ["eval", *_habitat_options(Path(builtin_dataset), 25), "--methods", "random,imaginenav"]
    args += ["--episodes", "2", "--run-folders", "--out", str(out), "--no-progress"]
    _imaginenav(habitat_lab_python, args, tmp_path)
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["method"] for r in rows) == ["imaginenav", "imaginenav", "random", "random"]
    assert not [r["error"] for r in rows if r.get("error")]
    assert all(":" in r["episode_id"] for r in rows), "habitat's <scene>:<id> episode names"
    assert all(r["num_steps"] <= 25 for r in rows)
    assert all((Path(r["run_folder"]) / "topdown.png").is_file() for r in rows)
    assert (out / "report.html").is_file()


def test_where2imagine_build_renders_with_habitat_lab(habitat_lab_python, builtin_dataset, tmp_path):
    """``where2imagine build --env habitat``: demonstrations' world-frame poses rendered through
    habitat-lab's simulator (``render_world_pose``, the scene switched by ``load_scene``)."""
    from imaginenav.cli import main

    root = Path(builtin_dataset)
    demos = tmp_path / "demos"
    assert main(["where2imagine", "demos", "--world", str(root), "--split", "val", "--episodes", "2", "--out", str(demos)]) == 0
    out = tmp_path / "pairs"
    env_options = [f"data_path={root}/{{split}}/{{split}}.json.gz", f"scenes_dir={root}", "width=64", "height=48"]
    args = ["where2imagine", "build", "--env", "habitat", "--demos", str(demos), "--env-options", *env_options]
    args += ["--train-split", "val", "--val-split", "", "--T", "11", "--image-size", "32", "--out", str(out)]
    _imaginenav(habitat_lab_python, args, tmp_path)
    manifest = json.loads((out / "manifest.json").read_text())
    # The habitat env's camera (64x48 here, HFOV 79 degrees), not the built-in renderer's.
    intrinsics = manifest["render"]["intrinsics"]
    assert (intrinsics["width"], intrinsics["height"]) == (64, 48)
    assert intrinsics["fx"] == pytest.approx(32 / 0.8243, rel=1e-3)  # tan(79/2 degrees) = 0.8243
    assert sum(info["count"] for info in manifest["splits"].values()) > 0


@pytest.mark.slow
def test_eval_of_every_named_method_on_habitat_lab(habitat_lab_python, builtin_dataset, tmp_path):
    """``eval --table all`` (every named method, with habitat's semantic sensor) on habitat-lab."""
    from imaginenav.eval.methods import TABLE1_METHODS, TABLE2_METHODS

    out = tmp_path / "eval"
    args = ["eval", *_habitat_options(Path(builtin_dataset), 30), "--env-opt", "semantic=true", "--table", "all"]
    args += ["--episodes", "2", "--run-folders", "--out", str(out), "--no-progress"]
    _imaginenav(habitat_lab_python, args, tmp_path, timeout=1800)
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    methods = set(TABLE1_METHODS + TABLE2_METHODS)
    assert {r["method"] for r in rows} == methods and len(rows) == 2 * len(methods)
    assert not [r["error"] for r in rows if r.get("error")]
    assert all((Path(r["run_folder"]) / "topdown.png").is_file() for r in rows)
    assert (out / "report.html").is_file()
