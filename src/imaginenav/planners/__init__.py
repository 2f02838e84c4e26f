"""Planners: pick the most promising option (imagined view) for finding the target."""
