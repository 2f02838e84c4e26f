"""Agents: the ImagineNav agent and the baselines (frontier exploration, random, the
shortest-path oracle), all habitat ``Agent``s (``reset``, ``act``) that take their components through
the Protocols of ``core.protocols``.

May import: ``core``, ``mapping``, ``controllers`` (FBE approaches a seen target with the geometric
controller) and ``world`` (only the ground-truth shortest-path oracle agent).
"""
