"""ImagineNav: mapless, open-vocabulary object-goal navigation by imagining future views.

Reference implementation of "ImagineNav: Prompting Vision-Language Models as Embodied Navigator
through Scene Imagination" (ICLR 2025).
"""

__version__ = "0.1.0"
