"""Target detectors: find the goal category in the current views."""
