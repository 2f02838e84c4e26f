"""The settings of each step of Where2Imagine training, one dataclass per command.

``imaginenav where2imagine demos|build|train|evaluate|sweep`` generate their flags from these (and
from :class:`~imaginenav.training.sweep.SweepConfig`) with :mod:`imaginenav.core.flags`: each field's
attribute docstring is its help. This module imports neither torch nor numpy, so building the
command line stays fast; ``tests/training/test_config.py`` checks the two constants written out here
against :mod:`imaginenav.where2imagine.model`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["Backbone", "DemosConfig", "BuildConfig", "TrainConfig", "EvaluateConfig"]

Backbone = Literal["resnet18", "resnet34", "mobilenet_v3_small"]
"""``where2imagine.model.BACKBONES``, as a type (the flag's choices)."""


@dataclass
class DemosConfig:
    """``imaginenav where2imagine demos``: human-like demonstrations of one world split, written as
    Habitat-Web episodes (resumes per house)."""

    world: str | None = None
    """Root written by ``imaginenav world make`` (required)."""
    split: str = "train"
    """The world split whose episodes are demonstrated."""
    out: str | None = None
    """Demonstrations root; the split goes to OUT/SPLIT (required)."""
    episodes: int | None = None
    """Only the first N episodes of the split (default: all)."""
    seed: int = 0
    """Seeds the demonstrator's choices."""
    workers: int = 1
    """Processes, one house per job."""
    sensor_size: int = 128
    """The demonstrator's own camera, pixels."""
    reference: bool = True
    """Also run the shortest-path follower on each episode, for the summary's SPL comparison."""
    progress: bool = True
    """tqdm progress bars."""


@dataclass
class BuildConfig:
    """``imaginenav where2imagine build``: the ``(I_t, P_{t+T})`` pairs dataset from demonstrations
    (resumes an unfinished build)."""

    demos: str | None = None
    """Demonstrations root (required)."""
    world: str | None = None
    """The ``imaginenav world make`` root the demonstrations were recorded in; renders the frames
    (required with --env builtin)."""
    env: Literal["builtin", "habitat"] = "builtin"
    """Renderer of the frames: the built-in world's houses, or habitat-sim through the habitat env
    (Habitat-Web demonstrations on MP3D: --env-options benchmark=objectnav_mp3d; its episodes, not
    the demonstrations' files, are the env's dataset: habitat-lab 0.3's ObjectNav reader refuses
    Habitat-Web's ``reference_replay`` episodes, and the env needs only an episode per scene to
    switch scenes; the env's camera, 640x480 at 79 degrees and 0.88 m by default)."""
    env_options: tuple[str, ...] = ()
    """habitat env options as KEY=VALUE (``envs.habitat.HabitatEnvConfig`` fields; values read as JSON where they are)."""
    train_split: str = "train"
    """Demonstration split whose houses train."""
    val_split: str = "val"
    """Demonstration split of held-out houses ('': val_fraction of the training houses)."""
    val_fraction: float = 0.1
    """Held-out share of the houses when there is no val_split."""
    T: int = 11
    """Sampling step: the label of frame t is the pose of frame t + T (the paper's best: 11)."""
    image_size: int = 128
    """Stored image side, pixels."""
    render_size: int = 256
    """Rendered frame side before the resize, pixels (the env's camera)."""
    depth_threshold: float = 0.3
    """Normalised mean depth below which a view is dropped (< 0: no depth filter)."""
    max_theta_deg: float = 30.0
    """Keep pairs with |theta| up to this, degrees (< 0: no heading filter)."""
    min_distance: float | None = None
    """Drop pairs that moved less than this in T frames, metres (default: keep them, as the paper)."""
    seed: int = 0
    """Seeds the val houses drawn with val_fraction."""
    out: str | None = None
    """Dataset folder; an unfinished build there resumes (required)."""
    overwrite: bool = False
    """Replace a dataset built there from other inputs."""
    progress: bool = True
    """tqdm progress bars."""


@dataclass
class TrainConfig:
    """``imaginenav where2imagine train``: one Where2Imagine training run (rerunning it resumes)."""

    data_dir: str = "data/where2imagine_t11"
    """A pairs dataset folder (``manifest.json`` + shards) made by ``imaginenav where2imagine build``."""
    out_dir: str = "runs/where2imagine"
    """Where checkpoints, the log and the exported model go; rerunning resumes from it."""
    backbone: Backbone = "resnet18"
    """resnet18 (the paper's), resnet34 or mobilenet_v3_small; always from scratch."""
    input_size: int = 128
    """Square network input, pixels (images are resized to it); the shipped model uses <= 128
    (``where2imagine.model.DEFAULT_INPUT_SIZE``)."""
    batch_size: int = 64
    """Samples per step."""
    lr: float = 1e-3
    """Peak learning rate."""
    weight_decay: float = 1e-4
    """Weight decay (decoupled for AdamW)."""
    optimizer: Literal["adamw", "adam"] = "adamw"
    """adamw or adam."""
    epochs: int = 30
    """Passes over the training split, when max_steps is not given."""
    max_steps: int | None = None
    """Total optimisation steps; overrides epochs."""
    warmup_steps: int = 200
    """Linear warm-up steps (capped at a tenth of the run)."""
    lr_schedule: Literal["cosine", "constant"] = "cosine"
    """cosine (to zero after warm-up) or constant."""
    loss: Literal["mse", "smooth_l1"] = "mse"
    """mse or smooth_l1, on the normalised targets."""
    seed: int = 0
    """Seeds the weights, the data order and the augmentations."""
    num_workers: int = 2
    """DataLoader worker processes (0: load in the main process)."""
    device: str = "auto"
    """auto (cuda when there is one), cpu, cuda, cuda:1, ..."""
    amp: bool = True
    """bfloat16 autocast on a GPU (ignored on the CPU)."""
    threads: int | None = None
    """torch CPU threads (None: torch's default)."""
    eval_every: int = 500
    """Steps between held-out evaluations (and at the end)."""
    checkpoint_every: int = 500
    """Steps between training checkpoints (and at the end)."""
    keep_checkpoints: int = 3
    """Training checkpoints kept in out_dir/checkpoints (the latest ones)."""
    log_every: int = 50
    """Steps between logged training losses."""
    augment: bool = True
    """Colour jitter and blur (labels unchanged)."""
    color_jitter: float = 0.3
    """Brightness, contrast and saturation factors drawn from [1 - j, 1 + j]."""
    blur_prob: float = 0.2
    """Share of images blurred (Gaussian, sigma 0.1-1.2 px)."""
    hflip: bool = False
    """Mirror half the images left-right, negating dx and theta with them."""
    eval_batch_size: int = 256
    """Batch size for the held-out evaluation."""
    resume: bool = True
    """Resume from the latest checkpoint in out_dir when there is one."""
    stop_after: int | None = None
    """Stop (after a checkpoint) once this run has done this many steps; rerun to go on."""
    export_name: str | None = None
    """Name of the exported model in out_dir (default where2imagine_t{T})."""
    export_fp16: bool = True
    """Export the final weights as float16 (about 22 MB for a ResNet-18)."""
    export_weights: Literal["last", "best"] = "last"
    """Which weights the export holds: last (the final step's) or best (the lowest held-out loss of
    the evaluations, kept in out_dir/best_val.safetensors as training goes; early stopping without
    stopping, for runs that overfit a small dataset)."""
    progress: bool | None = None
    """tqdm progress bar (None: only on a terminal)."""


@dataclass
class EvaluateConfig:
    """``imaginenav where2imagine evaluate``: a checkpoint's held-out loss and the appendix A.2
    comparison with uniform 2 m proposals."""

    checkpoint: str | None = None
    """A Where2Imagine .safetensors (required)."""
    world: str | None = None
    """``imaginenav world make`` root of the evaluation houses (required)."""
    split: str = "val"
    """World split of the evaluation houses (held out from training)."""
    data_dir: str | None = None
    """Pairs dataset for the held-out loss (default: no held-out loss)."""
    data_split: str = "val"
    """Its held-out split."""
    poses: int = 50
    """Random poses for the proposer comparison (0: skip it)."""
    figures: int = 3
    """Figure-7 pictures to draw."""
    sensor_size: int = 256
    """Camera side, pixels (the env's default)."""
    seed: int = 0
    """Seeds the random poses."""
    threads: int | None = None
    """torch CPU threads (default: torch's)."""
    out: str | None = None
    """Folder for the table, the figures and evaluation.json (default: print only)."""
    progress: bool = False
    """tqdm progress bars."""
