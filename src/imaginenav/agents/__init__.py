"""Agents: the ImagineNav agent and the baselines, all habitat ``Agent``s (``reset``, ``act``)."""
