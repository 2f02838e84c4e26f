"""Where2Imagine (paper section 3.2, appendix A.3, tables 3-4): where to imagine the next view.

* :mod:`~imaginenav.where2imagine.model`: the network (ResNet-18 from scratch, 3-value head) and
  the one image resize used for training and inference.
* :mod:`~imaginenav.where2imagine.checkpoint`: safetensors + JSON checkpoints.
* :mod:`~imaginenav.where2imagine.demos`: Habitat-Web demonstration files (read and write) and
  trajectories.
* :mod:`~imaginenav.where2imagine.dataset`: the ``(I_t, P_{t+T})`` pairs, their filters, shards and
  manifest, and the torch dataset over them.
* :mod:`~imaginenav.where2imagine.train`: training, evaluation, resume, export
  (``imaginenav train where2imagine``).

Nothing is imported here, so ``import imaginenav.where2imagine.demos`` does not pull in torch.
"""
