"""Hostile input, tried end to end: every case below is run here, and the README's reliability
section is this table (``scripts/reliability_table.py`` writes it from :data:`CASES` and
:data:`MEASURED`; a test below fails when the two differ).

A case is one command run through ``imaginenav``'s ``main``: its exit status, and the fragment its
one line on stderr must hold. The words of :data:`PLACEHOLDERS` in a command stand for what the
test makes.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import json
import re
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


PLACEHOLDERS: dict[str, str] = {
    "DATASET": "a small built-in dataset",
    "OUT": "a folder not yet made",
    "FILE": "a plain file",
    "GARBLED.safetensors": "a file of garbage bytes",
    "DAMAGED": "an eval folder whose results.jsonl is not JSON",
    "OFF_START": "DATASET with episode 0's start moved outside the house",
    "OFF_GOAL": "DATASET with the view points of episode 0's goal moved outside the house",
    "LOCKED": "an eval folder whose results file another eval is writing (its lock held)",
    "CHANGED": "an eval folder where method random's first episode was run with another config",
}
"""The words that stand for what the test makes, in a command, and what each is."""

RUN_JSON = b'{"the run that made this folder": true}\n'
"""``run.json`` of the LOCKED and CHANGED folders, which a refused eval must leave byte for byte."""


@dataclass(frozen=True)
class ReliabilityCase:
    """One hostile input and what ``imaginenav`` answers."""

    input: str
    """What was tried, in words."""
    command: str
    """The command line (after ``imaginenav``), with the placeholders of the module docstring."""
    exit_code: int
    """The exit status expected."""
    expect: str
    """A fragment of the one-line error expected on stderr (with ``traceback``: of its last line)."""
    traceback: bool = False
    """``--debug``: stderr is the full traceback instead of the one line."""


CASES: tuple[ReliabilityCase, ...] = (
    ReliabilityCase(
        "a split name that climbs out of --out",
        "world make --split ../../evil --houses 1 --out OUT",
        2,
        "not a plain folder name",
    ),
    ReliabilityCase("zero houses", "world make --houses 0 --out OUT", 2, "--houses must be between 1"),
    ReliabilityCase(
        "negative episodes per house",
        "world make --episodes-per-house -3 --out OUT",
        2,
        "--episodes-per-house must be at least 1",
    ),
    ReliabilityCase("no output folder", "world make --houses 1", 2, "world make needs --out FOLDER"),
    ReliabilityCase("making a split that exists", "world make --houses 1 --out DATASET", 2, "pass --overwrite"),
    ReliabilityCase("a step limit of 0", "run --dataset DATASET --max-steps 0", 2, "--max-steps must be at least 1"),
    ReliabilityCase("a 20000 x 20000 image", "run --dataset DATASET --resolution 20000 20000", 2, "--resolution takes"),
    ReliabilityCase("an unknown planner", "run --dataset DATASET --planner nope", 2, "unknown planner 'nope'"),
    ReliabilityCase(
        "a plugin that is not a component",
        "run --dataset DATASET --planner os:getcwd --resolution 32 32",
        2,
        "does not implement Planner",
    ),
    ReliabilityCase(
        "an option the component lacks",
        "run --dataset DATASET --proposer-opt foo=1 --resolution 32 32",
        2,
        "unknown option(s) ['foo']",
    ),
    ReliabilityCase(
        "a component the agent has none of", "run --dataset DATASET --agent fbe --planner vlm", 2, "agent 'fbe' has no planner"
    ),
    ReliabilityCase("a run folder under a file", "run --dataset DATASET --out FILE/run", 2, "a file is in the way"),
    ReliabilityCase(
        "an episode starting outside the house",
        "run --dataset OFF_START --episode 0 --resolution 32 32 --out OUT",
        2,
        "is not on the house's navigable floor",
    ),
    ReliabilityCase(
        "an episode whose goal is outside the house",
        "run --dataset OFF_GOAL --episode 0 --resolution 32 32 --out OUT",
        2,
        "view points is on the house's navigable floor",
    ),
    ReliabilityCase(
        "a negative episode count",
        "eval --dataset DATASET --methods random --episodes -1 --out OUT",
        2,
        "--episodes must be at least 1",
    ),
    ReliabilityCase(
        "no workers", "eval --dataset DATASET --methods random --workers 0 --out OUT", 2, "--workers must be at least 1"
    ),
    ReliabilityCase(
        "a component name with --methods",
        "eval --dataset DATASET --methods imaginenav --planner semantic --out OUT",
        2,
        "--planner: --methods names each method's agent and components",
    ),
    ReliabilityCase(
        "an option no method takes",
        "eval --dataset DATASET --methods random,fbe --proposer-opt margin=1 --out OUT",
        2,
        "--proposer-opt: none of the methods",
    ),
    ReliabilityCase(
        "a damaged checkpoint with --methods",
        "eval --dataset DATASET --methods imaginenav --proposer-opt checkpoint=GARBLED.safetensors --out OUT",
        2,
        "cannot read Where2Imagine checkpoint",
    ),
    ReliabilityCase(
        "a damaged results file", "eval --dataset DATASET --methods random --episodes 1 --out DAMAGED", 2, "results.jsonl"
    ),
    ReliabilityCase(
        "an option the component lacks, with --methods",
        "eval --dataset DATASET --methods random,imaginenav --planner-opt foo=1 --out OUT",
        2,
        "method 'imaginenav': unknown option(s) ['foo'] for planner 'semantic' (--planner-opt); known: ['band', 'min_target_pixels', 'perception_checkpoint', 'semantics']",
    ),
    ReliabilityCase(
        "an option the env lacks", "run --dataset DATASET --env-opt foo=1", 2, "unknown option(s) ['foo'] for env 'builtin'"
    ),
    ReliabilityCase(
        "a plugin whose module does not exist",
        "run --dataset DATASET --planner no_such_package.planners:Planner",
        2,
        "there is no module 'no_such_package'",
    ),
    ReliabilityCase(
        "an episode the split lacks",
        "run --dataset DATASET --episode 999 --resolution 32 32 --out OUT",
        2,
        "episode '999' is not in split 'val'",
    ),
    ReliabilityCase(
        "a second eval on a folder another eval is writing (run.json left as it was)",
        "eval --dataset DATASET --methods random --episodes 1 --out LOCKED",
        2,
        "is being written by another run",
    ),
    ReliabilityCase(
        "a resume with a changed config (run.json left as it was)",
        "eval --dataset DATASET --methods random --episodes 1 --out CHANGED",
        2,
        "use a new results file for a changed run",
    ),
    ReliabilityCase(
        "--debug with any error",
        "--debug world make --houses 0 --out OUT",
        2,
        "OptionError: --houses must be between 1 and 100000, got 0",
        traceback=True,
    ),
)
"""The hostile inputs run below, in the README's order."""


@dataclass(frozen=True)
class MeasuredFact:
    """A row of the table that another test measures (it is too slow or too unusual to repeat here)."""

    input: str
    command: str
    exit_code: int
    expect: str
    test: str
    """``path::function`` of the test that measures it."""


MEASURED: tuple[MeasuredFact, ...] = (
    MeasuredFact(
        "SIGKILL part-way (1 and 2 workers), then the same command again",
        "eval ... (killed after at least 3 of 12 episodes), then eval ...",
        0,
        "every episode in results.jsonl exactly once, none done before the kill run again, the table that of an unkilled run",
        "tests/eval/test_eval_runner.py::test_sigkill_part_way_then_resume_gives_every_episode_once",
    ),
)
"""Facts measured elsewhere; each stays in the table only while its test exists."""


# ---------------------------------------------------------------------------------- running the cases
@pytest.fixture(scope="module")
def placeholders(builtin_dataset, tmp_path_factory) -> Iterator[dict[str, Path]]:
    from imaginenav.eval.results import exclusive_lock
    from imaginenav.eval.sampling import episode_keys, sample_episodes
    from imaginenav.world.episodes import read_dataset, write_dataset

    made = tmp_path_factory.mktemp("reliability")
    plain = made / "FILE"
    plain.write_text("a file, not a folder")
    garbled = made / "GARBLED.safetensors"
    garbled.write_bytes(b"garbage")
    damaged = made / "DAMAGED"
    damaged.mkdir()
    (damaged / "results.jsonl").write_text('not json\n{"method": "random"}\n')

    def edited(name: str, edit) -> Path:
        root = made / name
        shutil.copytree(builtin_dataset, root)
        shutil.rmtree(root / "val")
        dataset = read_dataset(builtin_dataset, "val")
        edit(dataset, dataset.episodes[0])
        write_dataset(dataset, root, "val")
        return root

    def move_start(dataset, first) -> None:
        dataset.episodes[0] = dataclasses.replace(first, start_position=[500.0, first.start_position[1], 500.0])

    def move_goal(dataset, first) -> None:
        goals = copy.deepcopy(dataset.goals_for(first.scene_id, first.object_category))
        for vp in (vp for g in goals for vp in g.view_points):
            vp.agent_state.position = [500.0, vp.agent_state.position[1], 500.0]
        dataset.goals_by_category[first.goals_key] = goals

    def eval_folder(name: str, rows: list[dict]) -> Path:
        folder = made / name
        folder.mkdir()
        (folder / "run.json").write_bytes(RUN_JSON)
        (folder / "results.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
        return folder

    # --episodes 1 runs the sample's first episode (eval.sampling), not the file's
    first = sample_episodes(episode_keys(read_dataset(builtin_dataset, "val").episodes), 1, seed=0)[0]
    other_config = {"method": "random", "episode_id": first, "seed": 0, "status": "ok", "config_sha256": "0" * 16}
    made_here = {
        "DATASET": Path(builtin_dataset),
        "FILE": plain,
        "GARBLED.safetensors": garbled,
        "DAMAGED": damaged,
        "OFF_START": edited("OFF_START", move_start),
        "OFF_GOAL": edited("OFF_GOAL", move_goal),
        "LOCKED": eval_folder("LOCKED", []),
        "CHANGED": eval_folder("CHANGED", [other_config]),
    }
    assert set(made_here) | {"OUT"} == set(PLACEHOLDERS)
    with exclusive_lock(made_here["LOCKED"] / "results.jsonl"):  # the other eval, running all along
        yield made_here
    for name in ("LOCKED", "CHANGED"):
        assert (made_here[name] / "run.json").read_bytes() == RUN_JSON, f"a refused eval rewrote {name}/run.json"


def _argv(command: str, placeholders: dict[str, Path], out: Path) -> list[str]:
    argv = []
    for word in command.split():
        for name, path in sorted(placeholders.items(), key=lambda item: -len(item[0])):
            word = re.sub(rf"(?<![\w.]){re.escape(name)}(?![\w.])", str(path), word)
        argv.append(re.sub(r"(?<![\w.])OUT(?![\w.])", str(out), word))
    return argv


@pytest.mark.gl
@pytest.mark.parametrize("case", CASES, ids=[c.input for c in CASES])
def test_hostile_input_gets_its_exit_code_and_one_line(case, placeholders, tmp_path, capsys):
    from imaginenav.cli import main

    dataset = placeholders["DATASET"]
    before = sorted((str(p), p.stat().st_mtime_ns) for p in dataset.rglob("*"))
    rc = main(_argv(case.command, placeholders, tmp_path / "out"))
    err = capsys.readouterr().err
    assert rc == case.exit_code, err
    lines = [line for line in err.splitlines() if line.startswith("imaginenav: error:")]
    if case.traceback:
        assert err.startswith("Traceback (most recent call last)") and not lines, err
        assert case.expect in err.strip().splitlines()[-1], err
    else:
        assert "Traceback" not in err, err
        assert len(lines) == 1 and case.expect in lines[0], err
    assert sorted((str(p), p.stat().st_mtime_ns) for p in dataset.rglob("*")) == before  # the dataset is untouched


def test_measured_facts_have_their_tests():
    for fact in MEASURED:
        path, _, name = fact.test.partition("::")
        source = (ROOT / path).read_text(encoding="utf-8")
        assert re.search(rf"^def {re.escape(name)}\(", source, re.MULTILINE), fact.test


# ------------------------------------------------------------------------------------- the README section
def _table_script():
    spec = importlib.util.spec_from_file_location("reliability_table", ROOT / "scripts" / "reliability_table.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_readme_section_is_the_table_of_these_cases():
    script = _table_script()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert script.readme_section(readme) == script.render_table(CASES, MEASURED, PLACEHOLDERS), (
        "README.md's reliability section differs from the cases: run python scripts/reliability_table.py"
    )
