"""``imaginenav perception``: one-line errors on bad files and missing flags; evaluate end to end."""

from __future__ import annotations

import json

import pytest

from imaginenav.cli import main

from .conftest import write_synthetic_view_set


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("imaginenav: error:")]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


def test_evaluate_with_a_damaged_checkpoint_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    write_synthetic_view_set(tmp_path / "test", views=2)
    (tmp_path / "seg.safetensors").write_bytes(b"not safetensors")
    (tmp_path / "seg.json").write_text(
        json.dumps({"format": "imaginenav.perception/v1", "architecture": "lraspp_mobilenet_v3_small"})
    )
    rc = main(
        [
            "perception",
            "evaluate",
            "--test-views",
            str(tmp_path / "test"),
            "--checkpoint",
            str(tmp_path / "seg"),
            "--out",
            str(tmp_path / "p.md"),
        ]
    )
    assert rc == 2 and "cannot read segmentation checkpoint" in _one_line_error(capsys)
    assert not (tmp_path / "p.md").exists()


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["perception", "make-views", "--out", "x"], "--dataset"),
        (["perception", "train", "--train-views", "x"], "--val-views"),
        (["perception", "evaluate"], "--test-views"),
    ],
)
def test_missing_flags_are_one_line_errors(argv, expected, capsys) -> None:
    assert main(argv) == 2
    assert expected in _one_line_error(capsys)


@pytest.mark.parametrize("timed", [pytest.param(True, marks=pytest.mark.slow), False])
def test_evaluate_writes_the_report_and_prints_json_last(timed, tiny_net, tmp_path, capsys, monkeypatch) -> None:
    from imaginenav.perception import evaluate
    from imaginenav.perception.checkpoint import save_segmentation_checkpoint

    if not timed:  # timing 2 threads on a loaded machine takes seconds; the slow variant does it
        monkeypatch.setattr(evaluate, "time_segmenter", lambda segmenter, batch, threads, repeats=30: 1.5 * batch)

    write_synthetic_view_set(tmp_path / "test", views=3)
    save_segmentation_checkpoint(tiny_net, tmp_path / "seg")
    argv = ["perception", "evaluate", "--test-views", str(tmp_path / "test"), "--checkpoint", str(tmp_path / "seg"),
            "--imagined", "0", "--timing-repeats", "2", "--out", str(tmp_path / "perception.md")]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(result["per_category"]) == {"chair", "bed", "wall"}
    assert result["test_views"] == 3 and result["miou_imagined_warp"] is None
    assert 0.0 <= result["miou_test"] <= 1.0 and result["ms_per_view"]["batch1_threads1"] > 0
    text = (tmp_path / "perception.md").read_text()
    assert "miou_test" in text and "| chair | yes |" in text and "closed-set" in text


def test_evaluate_reports_detection_along_trajectories(tiny_net, tmp_path, capsys, monkeypatch) -> None:
    from imaginenav.perception import evaluate
    from imaginenav.perception.checkpoint import save_segmentation_checkpoint

    monkeypatch.setattr(evaluate, "time_segmenter", lambda segmenter, batch, threads, repeats=30: 1.0)
    write_synthetic_view_set(tmp_path / "test", views=2)
    save_segmentation_checkpoint(tiny_net, tmp_path / "seg")
    head = {"episode_id": "1", "split": "test", "status": "ok"}
    rows = [
        {**head, "method": "a", "detection_fired": True, "first_detection_true": False, "target_truly_seen": True,
         "failure_kind": "stop_away"},
        {**head, "episode_id": "2", "method": "a", "detection_fired": True, "first_detection_true": True,
         "target_truly_seen": True, "failure_kind": "success"},
        {**head, "method": "old", "failure_kind": "success"},  # no audit: left out
    ]  # fmt: skip
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    argv = ["perception", "evaluate", "--test-views", str(tmp_path / "test"), "--checkpoint", str(tmp_path / "seg"),
            "--imagined", "0", "--trajectories", str(tmp_path / "results.jsonl"), "--out", str(tmp_path / "p.md")]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    (scores,) = result["trajectory_detection"]
    assert scores["method"] == "a" and scores["DetP"] == 50.0 and scores["DetR"] == 50.0 and scores["FalseStops"] == 50.0
    assert "| a | 50.0 [" in (tmp_path / "p.md").read_text()
    (tmp_path / "old.jsonl").write_text(json.dumps(rows[2]) + "\n")
    assert main([*argv[:-4], "--trajectories", str(tmp_path / "old.jsonl"), "--out", str(tmp_path / "q.md")]) == 2
    assert "detection audit" in _one_line_error(capsys)
