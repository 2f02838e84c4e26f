"""The ``imaginenav`` command line: one-line errors with exit status 2, and ``run`` leaving its folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from imaginenav.cli import main
from imaginenav.compose.registry import PLANNERS

BUILT_PLANNERS: list[CountingSemanticPlanner] = []
"""Every CountingSemanticPlanner made, so a test can look at the one the CLI built."""


class CountingSemanticPlanner:
    """A user's planner (``--planner module:Class``): the semantic stand-in, counting its calls."""

    needs_semantics = True
    """It reads the imagined views' semantic channel, as the stand-in it wraps."""

    def __init__(self, tag: str = "") -> None:
        self.tag = tag
        self.calls = 0
        self._inner = None
        BUILT_PLANNERS.append(self)

    def bind(self, env) -> None:
        from imaginenav.planners.semantic import SemanticPlanner

        self._inner = SemanticPlanner(category_table=env.category_table)

    def choose(self, target, options):
        self.calls += 1
        return self._inner.choose(target, options)

    def prompt_hashes(self) -> dict[str, str]:
        """``core.protocols.UsesPrompts``: run.json records these."""
        return {"my_prompt.txt": "ab" * 32}


def _error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("imaginenav: error:")]


def _assert_one_line_error(rc: int, stderr: str) -> str:
    assert rc == 2, stderr
    assert "Traceback" not in stderr, stderr
    lines = _error_lines(stderr)
    assert len(lines) == 1, stderr
    return lines[0]


# ------------------------------------------------------------------------------------ world make
def test_world_make_into_a_path_under_a_file_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    out = blocker / "dataset"
    rc = main(["world", "make", "--houses", "1", "--episodes-per-house", "1", "--out", str(out)])
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert str(out) in line


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_world_make_into_a_read_only_folder_is_a_one_line_error(tmp_path, capsys):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        rc = main(["world", "make", "--houses", "1", "--episodes-per-house", "1", "--out", str(folder / "ds")])
    finally:
        folder.chmod(0o700)
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert str(folder) in line


def test_world_make_error_from_the_console_script(tmp_path):
    """The installed entry point's real exit status and stderr (no traceback, one line)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    proc = subprocess.run(
        [sys.executable, "-m", "imaginenav.cli", "world", "make", "--houses", "1", "--out", str(blocker / "ds")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    _assert_one_line_error(proc.returncode, proc.stderr)
    assert proc.stdout == ""


# ------------------------------------------------------------------------------------ run: bad input
RUN_FAST = ["--proposer", "uniform", "--synthesizer", "oracle", "--resolution", "64", "64"]


def _categories(root) -> list[str]:
    from imaginenav.world.episodes import read_dataset

    dataset = read_dataset(root, "val")
    return sorted({c for s in dataset.scene_ids() for c in dataset.categories_in_scene(s)})


def test_run_with_an_unknown_planner_names_the_choices(builtin_dataset, tmp_path, capsys):
    rc = main(["run", "--dataset", str(builtin_dataset), "--planner", "nope", "--out", str(tmp_path / "run"), *RUN_FAST])
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert "'nope'" in line
    assert all(name in line for name in PLANNERS.names()), line
    assert not (tmp_path / "run").exists()


def test_run_with_a_goal_the_dataset_lacks_lists_what_it_has(builtin_dataset, tmp_path, capsys):
    rc = main(["run", "--dataset", str(builtin_dataset), "--goal", "unicorn", "--out", str(tmp_path / "run"), *RUN_FAST])
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert "unicorn" in line
    have = _categories(builtin_dataset)
    assert all(c in line for c in have), line


def test_run_one_episode_with_a_goal_its_house_lacks_lists_what_it_has(builtin_dataset, tmp_path, capsys):
    rc = main(
        [
            "run",
            "--dataset",
            str(builtin_dataset),
            "--episode",
            "0",
            "--goal",
            "unicorn",
            "--out",
            str(tmp_path / "run"),
            *RUN_FAST,
        ]
    )
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert "unicorn" in line and "bed" in line


# ------------------------------------------------------------------------------------ run: a folder
@pytest.mark.gl
def test_run_with_a_user_planner_writes_its_folder(two_room_dataset, tmp_path, capsys):
    """``imaginenav run`` on the two-room house (tests/conftest.py) with ``--planner module:Class``."""
    root, episode = two_room_dataset["root"], two_room_dataset["episode"]
    planner = f"{__name__}:CountingSemanticPlanner"
    out = tmp_path / "run"
    BUILT_PLANNERS.clear()
    rc = main(
        [
            "run",
            "--dataset",
            str(root),
            "--episode",
            str(episode.episode_id),
            "--planner",
            planner,
            "--planner-opt",
            "tag=mine",
            "--out",
            str(out),
            *RUN_FAST,
        ]
    )
    assert rc == 0
    stdout = capsys.readouterr().out
    assert f"episode {episode.episode_id} (bed)" in stdout and f"{out}/index.html" in stdout

    (used,) = BUILT_PLANNERS
    assert used.tag == "mine" and used.calls >= 1
    for name in ("metrics.json", "run.json", "events.jsonl", "topdown.png", "index.html"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["episode_id"] == str(episode.episode_id) and metrics["num_steps"] >= 1
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["planner"] == {"name": planner, "options": {"tag": "mine"}}
    assert record["config"]["sim"]["sensor"]["width"] == 64
    assert "git_revision" in record and record["seeds"] == {"run": 0}
    assert record["prompts"] == {"CountingSemanticPlanner": {"my_prompt.txt": "ab" * 32}}
    cycles = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines() if '"type": "cycle"' in line]
    assert len([c for c in cycles if c["decision"]["choice"] is not None]) == used.calls
    assert len(list(Path(out, "cycles").glob("cycle_*.png"))) == len(cycles)


# ------------------------------------------------------------------------------------ flags
def test_every_command_takes_a_config_file_and_refuses_unknown_keys(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("planner: semantic\nno_such_flag: 1\n")
    for command in (["run"], ["eval"], ["demo"], *(["world", c] for c in ("make", "show", "gallery", "stats", "card"))):
        with pytest.raises(SystemExit) as info:
            main([*command, "--config", str(path)])
        assert info.value.code == 2
        assert "no_such_flag" in capsys.readouterr().err


def test_run_help_lists_every_registered_component(capsys):
    from imaginenav.compose.registry import COMPONENT_KINDS

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    for flag in ("--planner-opt", "--resolution", "--episode", "--goal", "--max-steps", "--config"):
        assert flag in out
    assert all(name in out for kind in COMPONENT_KINDS for name in kind.registry.names())


def test_world_make_without_out_is_a_one_line_error(capsys):
    rc = main(["world", "make", "--houses", "1"])
    assert "--out" in _assert_one_line_error(rc, capsys.readouterr().err)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["world", "make", "--split", "../../evil", "--houses", "1", "--out", "OUT"], "not a plain folder name"),
        (["world", "make", "--houses", "0", "--out", "OUT"], "--houses must be between 1"),
        (["world", "make", "--houses", "-2", "--out", "OUT"], "--houses must be between 1"),
        (["world", "make", "--episodes-per-house", "0", "--out", "OUT"], "--episodes-per-house must be at least 1"),
        (["run", "--max-steps", "0", "--dataset", "OUT"], "--max-steps must be at least 1"),
        (["run", "--resolution", "20000", "20000", "--dataset", "OUT"], "--resolution takes"),
    ],
    ids=["split-outside", "houses-0", "houses-neg", "episodes-per-house-0", "max-steps-0", "resolution-huge"],
)
def test_bad_input_is_one_line_and_exit_2_and_writes_nothing_outside(argv, expected, tmp_path, capsys):
    from imaginenav.cli import main

    argv = [a.replace("OUT", str(tmp_path / "data")) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("imaginenav: error:")
    assert expected in err[0]
    assert not (tmp_path.parent / "evil.json.gz").exists() and not list(tmp_path.rglob("*.json.gz"))


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["run", "--planner", "os:getcwd", "--resolution", "32", "32"], "does not implement Planner"),
        (["run", "--proposer-opt", "foo=1", "--resolution", "32", "32"], "unknown option(s) ['foo']"),
        (["eval", "--episodes", "-1", "--methods", "random"], "--episodes must be at least 1"),
        (["eval", "--methods", "imaginenav", "--planner", "semantic"], "--planner: --methods names"),
        (["eval", "--methods", "random,fbe", "--proposer-opt", "margin=1"], "--proposer-opt: none of the methods"),
        (["run", "--agent", "fbe", "--planner", "vlm"], "--planner: agent 'fbe' has no planner"),
        (["run", "--agent-opt", "map_size=3"], "unknown option(s) ['map_size'] for the imaginenav agent (--agent-opt)"),
    ],
    ids=[
        "plugin-not-a-component",
        "unknown-proposer-option",
        "eval-episodes-neg",
        "eval-methods-with-a-component-name",
        "eval-methods-option-no-method-takes",
        "run-component-the-agent-lacks",
        "run-agent-option-imaginenav",
    ],
)
def test_bad_component_input_is_one_line_on_a_real_dataset(argv, expected, builtin_dataset, tmp_path, capsys):
    from imaginenav.cli import main

    argv = [*argv, "--dataset", str(builtin_dataset), "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("imaginenav: error:") and expected in err[0]
    assert not (tmp_path / "out" / "results.jsonl").exists()


@pytest.mark.slow  # tests/test_reliability.py runs the same refusal fast (CI keeps under 15 minutes)
def test_world_make_refuses_an_existing_split_unless_overwrite(tmp_path, capsys):
    from imaginenav.cli import main

    out = tmp_path / "ds"
    assert main(["world", "make", "--houses", "2", "--episodes-per-house", "1", "--out", str(out)]) == 0
    assert len(list((out / "val" / "content").glob("*.json.gz"))) == 2
    capsys.readouterr()
    assert main(["world", "make", "--houses", "1", "--episodes-per-house", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pass --overwrite" in err[0]
    assert len(list((out / "val" / "content").glob("*.json.gz"))) == 2  # untouched
    assert main(["world", "make", "--houses", "1", "--episodes-per-house", "1", "--out", str(out), "--overwrite"]) == 0
    assert len(list((out / "val" / "content").glob("*.json.gz"))) == 1  # the old house's file is gone
    assert main(["world", "make", "--split", "train", "--houses", "1", "--episodes-per-house", "1", "--out", str(out)]) == 0


def test_run_out_under_a_file_fails_before_the_episode(builtin_dataset, tmp_path, capsys, monkeypatch):
    import imaginenav.compose.episode as episode
    from imaginenav.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    ran = []
    monkeypatch.setattr(episode, "run_episode", lambda *a, **k: ran.append(1))
    assert main(["run", "--dataset", str(builtin_dataset), "--out", str(blocker / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a file is in the way" in err[0] and not ran


def test_a_damaged_results_file_is_one_line_not_a_traceback(builtin_dataset, tmp_path, capsys):
    from imaginenav.cli import main

    out = tmp_path / "eval"
    out.mkdir()
    (out / "results.jsonl").write_text('not json\n{"method": "random"}\n')
    argv = ["eval", "--methods", "random", "--episodes", "1", "--dataset", str(builtin_dataset), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("imaginenav: error:") and "results.jsonl" in err[0]


@pytest.mark.parametrize("damage", [b"garbage", b""], ids=["garbled", "empty"])
def test_eval_methods_use_a_given_checkpoint_and_refuse_a_damaged_one_before_any_job(builtin_dataset, tmp_path, capsys, damage):
    corrupt = tmp_path / "corrupt.safetensors"
    corrupt.write_bytes(damage)
    out = tmp_path / "eval"
    argv = ["eval", "--methods", "imaginenav,random", "--proposer-opt", f"checkpoint={corrupt}", "--episodes", "1"]
    rc = main([*argv, "--dataset", str(builtin_dataset), "--out", str(out), "--no-progress"])
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert str(corrupt) in line and "Where2Imagine checkpoint" in line
    assert not out.exists()  # nothing written: not a run.json, not a results file


# ------------------------------------------------------------------------------------ one error path
@pytest.mark.parametrize(
    "argv",
    [
        ["--debug", "world", "make", "--houses", "0", "--out", "OUT"],
        ["world", "make", "--debug", "--houses", "0", "--out", "OUT"],
        ["world", "make", "--houses", "0", "--out", "OUT", "--debug"],
    ],
    ids=["before-the-command", "after-the-command", "last"],
)
def test_debug_prints_the_traceback_instead_of_one_line(argv, tmp_path, capsys):
    rc = main([a.replace("OUT", str(tmp_path / "data")) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback (most recent call last)" in err and "check_make_arguments" in err, err
    assert err.strip().splitlines()[-1] == "imaginenav.core.errors.OptionError: --houses must be between 1 and 100000, got 0"
    assert not _error_lines(err)


def test_debug_reaches_the_where2imagine_commands(tmp_path, capsys):
    argv = ["where2imagine", "evaluate", "--checkpoint", str(tmp_path / "none.safetensors"), "--world", str(tmp_path)]
    assert main(argv) == 2
    plain = capsys.readouterr().err
    assert "Traceback" not in plain and "error:" in plain
    assert main(["--debug", *argv]) == 2
    assert "Traceback (most recent call last)" in capsys.readouterr().err


@pytest.mark.parametrize("verbosity", [[], ["-v"], ["-vv"], ["-q"]], ids=["default", "v", "vv", "q"])
def test_verbosity_flags_keep_their_levels_and_errors_stay_one_line(verbosity, tmp_path, capsys):
    import logging

    rc = main([*verbosity, "world", "make", "--houses", "0", "--out", str(tmp_path / "data")])
    line = _assert_one_line_error(rc, capsys.readouterr().err)
    assert "--houses must be between 1" in line
    level = {"default": logging.INFO, "v": logging.DEBUG, "vv": logging.DEBUG, "q": logging.WARNING}
    name = {(): "default", ("-v",): "v", ("-vv",): "vv", ("-q",): "q"}[tuple(verbosity)]
    assert logging.getLogger("imaginenav").level == level[name]


def test_an_error_that_is_not_an_input_error_points_to_debug(monkeypatch, capsys):
    import imaginenav.cli as cli

    def broken(args):
        raise RuntimeError("the renderer stopped")

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    parser._subparsers._group_actions[0].choices["demo"].set_defaults(func=broken)
    line = _assert_one_line_error(main(["demo"]), capsys.readouterr().err)
    assert line == "imaginenav: error: the renderer stopped (run with --debug for the traceback)"
