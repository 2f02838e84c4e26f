"""Training Where2Imagine (paper section 3.2, appendix A.3, tables 3-4), apart from the runtime.

* :mod:`~imaginenav.training.demos`: Habitat-Web demonstration files (read and write) and the
  trajectories in them.
* :mod:`~imaginenav.training.dataset`: the ``(I_t, P_{t+T})`` pairs, their filters, shards and
  manifest, and the torch dataset over them.
* :mod:`~imaginenav.training.config`: the settings of every step (importable without torch; the
  command line's flags are generated from them).
* :mod:`~imaginenav.training.trainer`: :class:`~imaginenav.training.trainer.Where2ImagineTrainer`
  (training, held-out evaluation, resume, export).
* :mod:`~imaginenav.training.evaluate`: the held-out loss and the appendix A.2 comparison.
* :mod:`~imaginenav.training.sweep`: the paper's table 3 (build, train, evaluate for several T).
* :mod:`~imaginenav.training.cli`: ``imaginenav where2imagine demos|build|train|evaluate|sweep``.

The human-like demonstrator and its recording pipeline are, for now, in
``imaginenav.where2imagine.demonstrator`` (to move here).

Imports: ``core``, the runtime it trains and measures (``where2imagine`` model and checkpoint,
``proposers``), and what makes and renders the houses (``world``, ``envs``). Nothing in the runtime
imports this package; only the top-level ``imaginenav.cli`` does. Nothing is imported here, so
``import imaginenav.training.demos`` does not pull in torch.
"""
