"""Training Where2Imagine (paper section 3.2, appendix A.3, tables 3-4), apart from the runtime.

What it is for: making the data the waypoint model learns from (human-like demonstrations in the
built-in world, or Habitat-Web's own files, turned into ``(I_t, P_{t+T})`` pairs), training the
model, and measuring it against other proposers. The runtime only loads the checkpoint it exports.

* :mod:`~imaginenav.training.demonstrator`: :class:`~imaginenav.training.demonstrator.HumanLikeDemonstrator`,
  the agent that moves as Habitat-Web's people did, and its settings.
* :mod:`~imaginenav.training.recording`: running it over a split of ``imaginenav world make`` (one
  house per job, workers, resume), the shortest-path reference and the summary.
* :mod:`~imaginenav.training.demos`: Habitat-Web demonstration files (read and write) and the
  trajectories in them.
* :mod:`~imaginenav.training.dataset`: the ``(I_t, P_{t+T})`` pairs, their filters, shards and
  manifest, and the torch dataset over them; frames are rendered through any env's
  ``PoseRenderer`` (the built-in world's: ``envs.builtin_render``).
* :mod:`~imaginenav.training.config`: the settings of every step (importable without torch; the
  command line's flags are generated from them).
* :mod:`~imaginenav.training.trainer`: :class:`~imaginenav.training.trainer.Where2ImagineTrainer`
  (training, held-out evaluation, resume, export).
* :mod:`~imaginenav.training.evaluate`: the held-out loss and the appendix A.2 comparison.
* :mod:`~imaginenav.training.sweep`: the paper's table 3 (build, train, evaluate for several T).
* :mod:`~imaginenav.training.cli`: ``imaginenav where2imagine demos|build|train|evaluate|sweep``.

Imports (arrows point down): ``core``; ``mapping`` (the demonstrator's own map); ``world`` and
``envs`` (the houses, the env the demonstrator drives, the renderer of the pairs' frames); the
runtime it trains and measures (``where2imagine`` model and checkpoint, ``proposers``, ``agents``,
``controllers``), and ``compose`` once it exists. Never ``eval``. Nothing in the runtime imports
this package; only the top-level ``imaginenav.cli`` does. Nothing is imported here, so
``import imaginenav.training.demos`` does not pull in torch.
"""
