"""The shipped Where2Imagine model, on houses it was not trained on (the val split's houses).

The model was trained on the train split's houses (``scripts/train_where2imagine.sh``); the
``builtin_dataset`` fixture draws its houses from the val block of seeds, so they are held out.
"""

import pytest

from imaginenav.proposers.where2imagine import default_checkpoint_path
from imaginenav.training.evaluate import compare_proposers, held_out_loss

pytestmark = pytest.mark.gl

SHIPPED = default_checkpoint_path()
if not SHIPPED.exists():  # pragma: no cover - the package ships it
    pytest.skip(f"no shipped model at {SHIPPED}; make it with `bash scripts/train_where2imagine.sh`", allow_module_level=True)


def test_shipped_model_beats_uniform_proposals_on_held_out_houses(builtin_dataset, tmp_path):
    result = compare_proposers(
        builtin_dataset, "val", SHIPPED, num_poses=16, seed=0, out_dir=tmp_path, num_figures=1, sensor_size=256
    )
    rows = {r["proposer"]: r for r in result["rows"]}
    learned, uniform = rows["where2imagine"], rows["uniform 2 m"]
    assert learned["navigable_fraction"] > uniform["navigable_fraction"]
    assert learned["new_area_per_proposal"] > uniform["new_area_per_proposal"]
    # Short hops are not a win: over all six views of each pose (walls included), and over the
    # open views (those the paper's depth filter keeps), the raw proposals go at least 1.5 m.
    assert learned["mean_distance"] >= 1.5, learned
    assert learned["mean_distance_open_views"] >= 1.5, learned


@pytest.mark.slow  # 24 s; the fast suite keeps the shipped model against uniform proposals
def test_shipped_model_held_out_loss_is_below_the_mean_predictor(builtin_dataset, tmp_path):
    from imaginenav.training.dataset import PairFilters, build_dataset, builtin_render_fn
    from imaginenav.training.demos import iter_trajectories, read_demonstrations
    from imaginenav.training.recording import record_demonstrations
    from imaginenav.where2imagine.checkpoint import read_checkpoint_config

    config = read_checkpoint_config(SHIPPED)
    record_demonstrations(builtin_dataset, "val", tmp_path / "demos", seed=5, progress=False, reference=False)
    trajectories = list(iter_trajectories(read_demonstrations(tmp_path / "demos", "val").episodes))
    build_dataset(
        trajectories,
        builtin_render_fn(builtin_dataset, 256),
        tmp_path / "pairs",
        T=int(config.get("T") or 11),
        image_size=int(config.get("dataset_image_size") or config["input_size"]),
        split_by_scene={t.house: "val" for t in trajectories},
        filters=PairFilters(),
        progress=False,
    )
    losses = held_out_loss(SHIPPED, tmp_path / "pairs", "val")
    assert losses["loss"] < losses["mean_predictor_loss"], losses
    assert losses["mean_predicted_distance"] >= 1.5, losses  # from the people's own views, too
