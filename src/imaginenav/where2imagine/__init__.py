"""Where2Imagine at run time (paper section 3.2): the network and its checkpoints.

* :mod:`~imaginenav.where2imagine.model`: the network (ResNet-18 from scratch, 3-value head) and
  the one image resize used for training and inference.
* :mod:`~imaginenav.where2imagine.checkpoint`: safetensors + JSON checkpoints.

The proposer that uses them is :mod:`imaginenav.proposers.where2imagine`; the demonstrator, the
demonstrations, datasets, training, evaluation and the T sweep are in :mod:`imaginenav.training`.
Imports: ``core`` only (and torch, torchvision, safetensors, PIL); never ``proposers`` or
``training``.
"""
