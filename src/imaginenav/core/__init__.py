"""The kernel every other package builds on: data types and frames, the Protocols of the
pluggable parts, registries, the one episode loop, command-line flags from config dataclasses, and
the shared utilities (files, provenance, errors, the habitat body constants, category names).

May import: the standard library, numpy and PyYAML only; nothing else of ``imaginenav``.
"""
