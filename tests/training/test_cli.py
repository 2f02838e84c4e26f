"""``imaginenav where2imagine``: subcommands, one-line errors, and the pipeline end to end at a tiny size."""

from __future__ import annotations

import json

import pytest

from imaginenav.core.flags import dataclass_from_args
from imaginenav.training import cli
from imaginenav.training.cli import build_parser, main
from imaginenav.training.config import TrainConfig
from imaginenav.training.sweep import SweepConfig


def test_every_subcommand_is_documented_with_an_example():
    doc = cli.__doc__
    for sub in ("demos", "build", "train", "evaluate", "sweep"):
        assert f"imaginenav where2imagine {sub} " in doc
        args = build_parser().parse_args(
            {
                "demos": ["demos", "--world", "w", "--out", "o"],
                "build": ["build", "--demos", "d", "--world", "w", "--out", "o"],
                "train": ["train", "--data", "p", "--out", "r"],
                "evaluate": ["evaluate", "--checkpoint", "c", "--world", "w"],
                "sweep": ["sweep", "--demos", "d", "--world", "w", "--out", "o"],
            }[sub]
        )
        assert args.w2i_command == sub


def test_flags_come_from_the_config_dataclasses_and_a_config_file(tmp_path, capsys):
    parser = build_parser()
    args = parser.parse_args(["train", "--data", "p", "--max-steps", "7", "--no-augment", "--backbone", "resnet34"])
    config = dataclass_from_args(TrainConfig, args)
    assert (config.data_dir, config.max_steps, config.augment, config.backbone) == ("p", 7, False, "resnet34")
    assert config.lr == TrainConfig().lr
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--backbone", "vgg"])
    (tmp_path / "sweep.yaml").write_text("ts: [8, 11]\nmax_steps: 5\nworld_root: w\n")
    args = parser.parse_args(["sweep", "--config", str(tmp_path / "sweep.yaml"), "--max-steps", "9"])
    config = dataclass_from_args(SweepConfig, args)
    assert (config.ts, config.max_steps, config.world_root) == ((8, 11), 9, "w")
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--help"])
    assert "Mirror half the images left-right" in capsys.readouterr().out  # the field's docstring


def test_required_inputs_are_named(capsys):
    with pytest.raises(SystemExit):
        main(["demos", "--split", "val"])
    assert "--world, --out" in capsys.readouterr().err


def test_missing_inputs_are_one_line_errors(tmp_path, capsys):
    assert main(["demos", "--world", str(tmp_path / "nowhere"), "--split", "val", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("imaginenav where2imagine demos: error:") and "\n" not in err
    assert main(["build", "--demos", str(tmp_path / "nowhere"), "--world", str(tmp_path), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert "demonstration" in err and "\n" not in err
    assert main(["evaluate", "--checkpoint", str(tmp_path / "none.safetensors"), "--world", str(tmp_path), "--poses", "1"]) == 2
    assert "\n" not in capsys.readouterr().err.strip()
    with pytest.raises(SystemExit):
        main(["sweep", "--demos", "d", "--world", "w", "--out", str(tmp_path / "s"), "--ts", "8", "x"])
    assert "--ts" in capsys.readouterr().err


def test_top_level_command_reaches_these_subcommands(tmp_path, capsys):
    from imaginenav.cli import main as imaginenav_main

    assert imaginenav_main(["where2imagine", "demos", "--world", str(tmp_path / "nowhere"), "--out", str(tmp_path)]) == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.gl
@pytest.mark.slow
def test_pipeline_end_to_end_at_a_tiny_size(builtin_dataset, tmp_path, capsys):
    demos, pairs, run = tmp_path / "demos", tmp_path / "pairs", tmp_path / "run"
    assert main(["demos", "--world", str(builtin_dataset), "--split", "val", "--out", str(demos), "--no-progress"]) == 0
    assert "success" in capsys.readouterr().out
    assert (
        main(
            [
                "build",
                "--demos",
                str(demos),
                "--world",
                str(builtin_dataset),
                "--train-split",
                "val",
                "--val-split",
                "",
                "--val-fraction",
                "0.5",
                "--T",
                "4",
                "--image-size",
                "32",
                "--render-size",
                "64",
                "--out",
                str(pairs),
                "--no-progress",
            ]
        )
        == 0
    )
    manifest = json.loads((pairs / "manifest.json").read_text())
    assert manifest["T"] == 4 and manifest["splits"]["train"]["count"] > 0 and manifest["splits"]["val"]["count"] > 0
    assert (
        main(
            [
                "train",
                "--data-dir",
                str(pairs),
                "--out-dir",
                str(run),
                "--input-size",
                "32",
                "--max-steps",
                "2",
                "--batch-size",
                "8",
                "--num-workers",
                "0",
                "--no-progress",
            ]
        )
        == 0
    )
    model = run / "where2imagine_t4.safetensors"
    assert model.is_file()
    assert (
        main(
            [
                "evaluate",
                "--checkpoint",
                str(model),
                "--world",
                str(builtin_dataset),
                "--split",
                "val",
                "--data-dir",
                str(pairs),
                "--poses",
                "2",
                "--figures",
                "1",
                "--sensor-size",
                "64",
                "--out",
                str(run / "eval"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "held-out loss" in out and "| where2imagine |" in out
    report = json.loads((run / "eval" / "evaluation.json").read_text())
    assert report["held_out"]["pairs"] == manifest["splits"]["val"]["count"]
    assert (run / "eval" / "figure7_0.png").is_file()

    sweep = tmp_path / "sweep"
    args = [
        "sweep",
        "--demos",
        str(demos),
        "--world",
        str(builtin_dataset),
        "--out",
        str(sweep),
        "--ts",
        "3",
        "5",
        "--train-split",
        "val",
        "--val-split",
        "",
        "--eval-split",
        "val",
        "--image-size",
        "32",
        "--render-size",
        "64",
        "--max-steps",
        "2",
        "--batch-size",
        "8",
        "--poses",
        "2",
    ]
    assert main(args) == 0
    rows = (sweep / "sweep.csv").read_text().splitlines()
    assert rows[0].startswith("T,train_pairs,val_pairs,held_out_loss,mean_predictor_loss,navigable_fraction")
    assert [r.split(",")[0] for r in rows[1:]] == ["3", "5"]
    assert (sweep / "sweep.md").read_text().count("\n") == 4
    # A second run reads the finished rows back instead of training again.
    assert main(args) == 0
    assert json.loads((sweep / "t03" / "result.json").read_text())["T"] == 3
