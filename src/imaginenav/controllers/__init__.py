"""Point-goal controllers: drive to a sub-goal with discrete actions
(``core.protocols.PointGoalController``): ``geometric`` (a local map from depth, on ``mapping``)
and ``ver`` (habitat-baselines' PointNav policy in plain torch).

May import: ``core`` and ``mapping`` (torch lazily, for ``ver``).
"""
