"""Run folders: what one episode saw and decided, written for a person to look at.

May import: ``core``, ``envs.base`` (the env contracts), ``world.topdown`` and ``vlm.stitch`` (pictures).
"""
