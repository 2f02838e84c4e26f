"""Waypoint proposers: one relative pose per panorama view, in that view's camera frame.

* ``where2imagine`` (:class:`~imaginenav.proposers.where2imagine.Where2ImagineProposer`): the
  paper's learned proposer (section 3.2), a ResNet-18 regressing ``(dx, dy, theta)`` from one RGB
  view, distilled from Habitat-Web human demonstrations.
* ``uniform`` (:class:`~imaginenav.proposers.uniform.UniformProposer`): 2 m straight along each
  view's direction, the paper's "w/o Where2Imagine" ablation row (table 2).
* ``none`` (:class:`~imaginenav.proposers.uniform.NoImaginationProposer`): the same 2 m poses for
  the "w/o imagination" row, flagged so the agent shows the current views instead of imagined ones.

Every proposer pulls a waypoint that lies in or beyond an obstacle back to the free space the
view's depth shows (:func:`~imaginenav.proposers.common.pull_back_to_free`); each
``core.protocols.Proposal`` it returns says whether it was moved (both from
:class:`~imaginenav.proposers.common.PullBackProposer`).

May import: ``core`` and ``where2imagine`` (the model and its checkpoint; torch lazily).
"""
