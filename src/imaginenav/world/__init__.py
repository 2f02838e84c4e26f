"""The built-in world: procedural houses, a renderer, navigation geometry and ObjectNav episodes.

What the built-in env adapter (``envs.builtin``) simulates, and what ``imaginenav world make``
writes: houses in habitat's world frame, their meshes rendered headless (RGB, depth, instance and
category ids), a navigable grid with geodesic distances and habitat-style steps, episodes in
habitat-lab's ObjectNav format, and habitat's metrics. The modules, bottom up:

* ``categories`` (the category tables), ``config`` (sensor and body settings), ``scene`` (the
  triangle soup and its annotations), ``io`` (scenes as .glb + JSON);
* houses: ``house_config``, ``layout``, ``furnishing`` (with ``furniture``'s builders),
  ``structure``, put together by ``house.generate_house``;
* geometry: ``raster`` (triangles to cells, rays), ``navgrid`` (the grid), ``follower``
  (the greedy shortest-path follower), ``viewpoints`` (where an object is in view from);
* episodes: ``episode_schema``, ``episode_io``, ``episode_generation`` (``episodes`` re-exports
  all three), ``dataset`` (``world make``), ``metrics``;
* ``render`` (moderngl), ``world`` (a loaded house: scene, grid, renderer), ``topdown`` and
  ``gallery`` (pictures).

May import ``imaginenav.core`` only, of the package, and numpy, scipy, scikit-fmm, trimesh,
moderngl, Pillow, matplotlib and tqdm; nothing here imports an env, an agent or a component, and
nothing makes a GL context at import time.
"""
