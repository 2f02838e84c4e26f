"""Env adapters: the built-in world and real simulators, behind one env API (``envs.base``:
``NavEnv``, and ``SceneIntrospection`` for envs that can show their scene), checked by
``envs.conformance.check_nav_env``.

May import: ``core`` and ``world`` (the built-in env is built on it); habitat-lab and habitat-sim
lazily, inside ``envs.habitat`` only.
"""
