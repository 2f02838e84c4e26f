"""Run folders: what one episode saw and decided, written for a person to look at."""
