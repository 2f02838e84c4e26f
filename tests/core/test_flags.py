"""Flags generated from config dataclasses, and config files read into them."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from typing import Literal

import pytest

from imaginenav.core.flags import (
    FlagsError,
    add_config_argument,
    add_dataclass_arguments,
    dataclass_from_args,
    field_docs,
    given_flags,
)


@dataclass
class _Base:
    steps: int = 10
    """How many steps."""


@dataclass
class _Config(_Base):
    rate: float = 0.5
    """Learning rate, 50% by default."""
    name: str = "x"
    flip: bool = False
    """Mirror the images."""
    loss: Literal["mse", "l1"] = "mse"
    """The loss."""
    size: tuple[int, int] = (4, 4)
    headings: tuple[float, ...] = (0.0, 60.0)
    out_dir: str | None = None
    """Where to write."""
    nested: dict = field(default_factory=dict)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="t")
    add_dataclass_arguments(parser, _Config, aliases={"out_dir": ["--out"]})
    parser.add_argument("--opt", action="append", metavar="KEY=VALUE")
    add_config_argument(parser)
    return parser


def test_field_docs_include_bases() -> None:
    docs = field_docs(_Config)
    assert docs["steps"] == "How many steps."
    assert docs["flip"] == "Mirror the images."
    assert "name" not in docs


def test_defaults_round_trip_to_the_dataclass() -> None:
    args = _parser().parse_args([])
    assert dataclass_from_args(_Config, args) == _Config()


def test_flags_are_typed_and_converted() -> None:
    args = _parser().parse_args(
        [
            "--steps",
            "3",
            "--rate",
            "0.1",
            "--flip",
            "--loss",
            "l1",
            "--size",
            "2",
            "3",
            "--headings",
            "0",
            "90",
            "180",
            "--out",
            "o",
        ]
    )
    cfg = dataclass_from_args(_Config, args)
    assert cfg.steps == 3 and cfg.rate == 0.1 and cfg.flip is True and cfg.loss == "l1"
    assert cfg.size == (2, 3) and isinstance(cfg.size, tuple)
    assert cfg.headings == (0.0, 90.0, 180.0)
    assert cfg.out_dir == "o"
    assert not hasattr(args, "nested")  # no flag form: left to the command


def test_bad_choice_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _parser().parse_args(["--loss", "huber"])
    assert "invalid choice" in capsys.readouterr().err


def test_help_shows_docstring_and_default() -> None:
    text = _parser().format_help()
    assert "Learning rate, 50% by default. (default: 0.5)" in " ".join(text.split())


def test_config_file_sets_flags_and_later_flags_win(tmp_path) -> None:
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"steps": 7, "rate": 2, "max-unused": None} | {"flip": True}))
    with pytest.raises(SystemExit):  # unknown key named
        _parser().parse_args(["--config", str(path)])
    path.write_text(json.dumps({"steps": 7, "rate": 2, "flip": True, "size": [5, 6], "opt": {"a": 1, "b": "x"}}))
    args = _parser().parse_args(["--steps", "1", "--config", str(path), "--rate", "3"])
    cfg = dataclass_from_args(_Config, args)
    assert cfg.steps == 7  # the file came after --steps 1
    assert cfg.rate == 3.0  # the flag came after the file
    assert cfg.flip is True and cfg.size == (5, 6)
    assert args.opt == ["a=1", "b=x"]


def test_yaml_config_and_one_line_errors(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "c.yaml"
    good.write_text("loss: l1\nheadings: [0, 30]\n")
    cfg = dataclass_from_args(_Config, _parser().parse_args(["--config", str(good)]))
    assert cfg.loss == "l1" and cfg.headings == (0.0, 30.0)
    for text, expected in (
        ("loss: huber\n", "not one of"),
        ("steps: [1, 2]\n", "expected one value"),
        ("- a\n", "one mapping"),
        ("a: [\n", "not valid YAML"),
    ):
        good.write_text(text)
        with pytest.raises(SystemExit):
            _parser().parse_args(["--config", str(good)])
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert expected in err
    with pytest.raises(SystemExit):
        _parser().parse_args(["--config", str(tmp_path / "missing.yaml")])
    assert "cannot read the config file" in capsys.readouterr().err


def test_not_a_dataclass() -> None:
    with pytest.raises(FlagsError):
        add_dataclass_arguments(argparse.ArgumentParser(), int)


def test_given_flags_tell_a_flag_set_to_its_default_from_one_left_out(tmp_path) -> None:
    assert given_flags(_parser().parse_args([])) == frozenset()
    args = _parser().parse_args(["--steps", "10", "--no-flip", "--out", "o"])  # two of them the defaults
    assert given_flags(args) == {"steps", "flip", "out_dir"}
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"loss": "mse"}))
    assert given_flags(_parser().parse_args(["--config", str(path), "--rate", "0.5"])) == {"loss", "rate"}
    # Through a subcommand too (argparse copies the subparser's namespace into its parent's).
    top = argparse.ArgumentParser(prog="t")
    sub = top.add_subparsers(dest="command")
    add_dataclass_arguments(sub.add_parser("go"), _Config)
    assert given_flags(top.parse_args(["go", "--name", "x"])) == {"name"}
