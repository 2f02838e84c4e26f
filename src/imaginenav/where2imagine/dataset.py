"""TEMPORARY: the name ``where2imagine/demonstrator.py`` imports from this old path.

The pairs dataset moved to :mod:`imaginenav.training.dataset`. The demonstrator is being edited on
another branch and moves to ``training/`` when the branches merge; its import then points at
``imaginenav.training.dataset`` and this file is deleted. Nothing else may import it.
"""

from imaginenav.training.dataset import render_fn_from_pose_renderers  # noqa: F401
