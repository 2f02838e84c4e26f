"""Env adapters: the built-in world and real simulators, behind one env API (``envs.base``)."""
