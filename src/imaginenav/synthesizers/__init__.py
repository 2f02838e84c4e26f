"""View synthesizers: imagine the view from a pose relative to a source view
(``core.protocols.ViewSynthesizer``): ``warp`` (RGB-D forward warping), ``oracle`` (the true render,
through any ``EpisodePoseRenderer`` env), ``remote`` (an NVS server over HTTP) and its reference
server, and the adapter for the YorkU CVIL diffusion models.

May import: ``core`` only (torch and the CVIL checkout lazily, where a backend needs them).
"""
