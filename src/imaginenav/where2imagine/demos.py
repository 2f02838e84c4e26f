"""TEMPORARY: the names ``where2imagine/demonstrator.py`` (and its test) import from this old path.

The Habitat-Web demonstration files moved to :mod:`imaginenav.training.demos`. The demonstrator is
being edited on another branch and moves to ``training/`` when the branches merge; its imports then
point at ``imaginenav.training.demos`` and this file is deleted. Nothing else may import it.
"""

from imaginenav.training.demos import (  # noqa: F401
    demo_episode,
    iter_trajectories,
    read_demonstrations,
    scene_key,
    write_demonstrations,
)
