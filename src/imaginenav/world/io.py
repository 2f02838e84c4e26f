"""Scenes on disk: ``<scene_id>.glb`` (geometry, any glTF viewer shows it) + ``<scene_id>.json`` (the rest).

The .glb holds one mesh (and node) per group of triangles that share (instance, category, material),
named ``inst<I>_cat<C>_mat<M>``, so the ids are exact and a viewer lists objects by name. Each
vertex carries the standard ``POSITION``, ``NORMAL`` (float32) and ``COLOR_0`` (8-bit, for viewers),
and two application attributes (glTF's ``_NAME`` convention): ``_COLOR_EXACT`` (float32 RGB, the
albedo exactly) and ``_TRIANGLE_INDEX`` (float32, exact below 2^24 triangles): the triangle's index in
the original soup, so loading restores the original order and ``load_scene(export_scene(s))``
equals ``s`` array for array.

The .json holds the format name and version, scene id, seed, category table, rooms, doors, object
annotations, meta, the .glb's file name and its triangle count.

Any malformed, truncated or inconsistent file raises ``SceneFormatError`` with one line naming the
file and the problem.
"""

from __future__ import annotations

import io
import json
import logging
import re
import struct
from pathlib import Path
from typing import Any

import numpy as np

from imaginenav.core.errors import InputError
from imaginenav.core.files import atomic_write_bytes
from imaginenav.world.scene import Door, ObjectAnnotation, Room, Scene, SceneMesh

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "SceneFormatError", "export_scene", "load_scene"]

logger = logging.getLogger(__name__)

FORMAT_NAME = "imaginenav-scene"
FORMAT_VERSION = 1
_GROUP_NAME = re.compile(r"^inst(\d+)_cat(\d+)_mat(\d+)$")
_MAX_TRIANGLES = 1 << 24  # float32 holds every integer below this exactly


class SceneFormatError(InputError, ValueError):
    """A scene file that cannot be read: malformed, truncated, or not matching its partner file."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def export_scene(scene: Scene, directory) -> Path:
    """Write ``<scene_id>.glb`` and ``<scene_id>.json`` into ``directory`` (created); returns the .glb's path."""
    import trimesh

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if not scene.scene_id or "/" in scene.scene_id or "\\" in scene.scene_id:
        raise ValueError(f"export_scene: scene_id {scene.scene_id!r} is not a usable file name")
    mesh = scene.mesh
    n_tri = mesh.num_triangles
    if n_tri == 0:
        raise ValueError(f"export_scene: scene {scene.scene_id!r} has no triangles")
    if n_tri >= _MAX_TRIANGLES:
        raise ValueError(f"export_scene: {n_tri} triangles is more than this format's {_MAX_TRIANGLES - 1}")
    ids = np.stack([mesh.instance, mesh.category, mesh.material], axis=1).reshape(n_tri, 3, 3)
    if not (ids == ids[:, :1, :]).all():
        raise ValueError("export_scene: ids vary within a triangle; the SceneMesh contract wants them per triangle")
    if (ids < 0).any():
        raise ValueError("export_scene: negative instance, category or material ids cannot be named")
    tri_ids = ids[:, 0, :]
    groups, inverse = np.unique(tri_ids, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    positions = mesh.positions.astype(np.float32, copy=False).reshape(n_tri, 3, 3)
    normals = mesh.normals.astype(np.float32, copy=False).reshape(n_tri, 3, 3)
    colors = mesh.colors.astype(np.float32, copy=False).reshape(n_tri, 3, 3)

    tm_scene = trimesh.Scene()
    group_table = []
    for g, (instance, category, material) in enumerate(groups.tolist()):
        tris = np.flatnonzero(inverse == g)
        verts = positions[tris].reshape(-1, 3)
        col = colors[tris].reshape(-1, 3)
        col8 = np.concatenate([np.clip(np.round(col * 255.0), 0, 255), np.full((len(col), 1), 255.0)], axis=1).astype(np.uint8)
        part = trimesh.Trimesh(
            vertices=verts,
            faces=np.arange(len(verts), dtype=np.int64).reshape(-1, 3),
            vertex_normals=normals[tris].reshape(-1, 3),
            vertex_colors=col8,
            process=False,
            validate=False,
        )
        part.vertex_attributes["_COLOR_EXACT"] = col
        part.vertex_attributes["_TRIANGLE_INDEX"] = np.repeat(tris, 3).astype(np.float32)
        name = f"inst{instance}_cat{category}_mat{material}"
        tm_scene.add_geometry(part, node_name=name, geom_name=name)
        group_table.append(
            {"name": name, "instance": instance, "category": category, "material": material, "triangles": int(len(tris))}
        )
    glb_bytes = tm_scene.export(file_type="glb", include_normals=True, unitize_normals=False)

    glb_path = directory / f"{scene.scene_id}.glb"
    doc = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "scene_id": scene.scene_id,
        "seed": scene.seed,
        "glb": glb_path.name,
        "num_triangles": n_tri,
        "categories": {str(k): int(v) for k, v in scene.categories.items()},
        "rooms": [r.to_dict() for r in scene.rooms],
        "doors": [d.to_dict() for d in scene.doors],
        "objects": [o.to_dict() for o in scene.objects],
        "meta": scene.meta,
        "groups": group_table,
    }
    try:
        json_text = json.dumps(doc, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"export_scene: scene {scene.scene_id!r} has annotations JSON cannot hold ({_one_line(exc)})") from exc
    atomic_write_bytes(glb_path, glb_bytes)
    atomic_write_bytes(directory / f"{scene.scene_id}.json", json_text.encode("utf-8"))
    logger.debug("exported %s: %d triangles in %d groups", glb_path, n_tri, len(groups))
    return glb_path


def _read_json(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneFormatError(f"{path}: scene annotation file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneFormatError(f"{path}: cannot read ({_one_line(exc)})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneFormatError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    if not isinstance(doc, dict):
        raise SceneFormatError(f"{path}: expected a JSON object at the top, got {type(doc).__name__}")
    if doc.get("format") != FORMAT_NAME:
        raise SceneFormatError(f"{path}: not an {FORMAT_NAME} file (format is {doc.get('format')!r})")
    version = doc.get("format_version")
    if not isinstance(version, int) or version < 1 or version > FORMAT_VERSION:
        raise SceneFormatError(f"{path}: format_version {version!r} is not one this code reads (1..{FORMAT_VERSION})")
    for key in ("scene_id", "glb", "num_triangles", "categories", "rooms", "doors", "objects"):
        if key not in doc:
            raise SceneFormatError(f"{path}: missing field {key!r}")
    return doc


def _read_glb(path: Path, expected_triangles: int) -> SceneMesh:
    import trimesh

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SceneFormatError(f"{path}: scene geometry file not found") from None
    except OSError as exc:
        raise SceneFormatError(f"{path}: cannot read ({_one_line(exc)})") from None
    if len(data) < 12:
        raise SceneFormatError(f"{path}: truncated, {len(data)} bytes is shorter than a GLB header")
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF":
        raise SceneFormatError(f"{path}: not a GLB file (magic {magic!r})")
    if version != 2:
        raise SceneFormatError(f"{path}: GLB version {version}, expected 2")
    if length != len(data):
        raise SceneFormatError(f"{path}: truncated or padded, header says {length} bytes, file has {len(data)}")
    try:
        tm_scene = trimesh.load(io.BytesIO(data), file_type="glb", force="scene", process=False)
    except Exception as exc:  # trimesh raises many kinds on bad input; all mean the same here
        raise SceneFormatError(f"{path}: cannot parse glTF ({_one_line(exc)})") from None

    n_tri = expected_triangles
    positions = np.zeros((n_tri, 3, 3), np.float32)
    normals = np.zeros((n_tri, 3, 3), np.float32)
    colors = np.zeros((n_tri, 3, 3), np.float32)
    tri_ids = np.zeros((n_tri, 3), np.int32)
    seen = np.zeros(n_tri, bool)
    for node in tm_scene.graph.nodes_geometry:
        transform, geom_name = tm_scene.graph[node]
        part = tm_scene.geometry[geom_name]
        match = _GROUP_NAME.match(str(node)) or _GROUP_NAME.match(str(geom_name))
        if match is None:
            raise SceneFormatError(f"{path}: mesh {geom_name!r} is not named inst<I>_cat<C>_mat<M>")
        attrs = getattr(part, "vertex_attributes", {}) or {}
        for key in ("_COLOR_EXACT", "_TRIANGLE_INDEX"):
            if key not in attrs:
                raise SceneFormatError(f"{path}: mesh {geom_name!r} lacks the vertex attribute {key}")
        faces = np.asarray(part.faces)
        verts = np.asarray(part.vertices)
        if not np.allclose(transform, np.eye(4)):
            verts = verts @ np.asarray(transform)[:3, :3].T + np.asarray(transform)[:3, 3]
        tri_index = np.asarray(attrs["_TRIANGLE_INDEX"]).reshape(-1)[faces[:, 0]]
        index = tri_index.astype(np.int64)
        if (index != tri_index).any() or (index < 0).any() or (index >= n_tri).any():
            raise SceneFormatError(f"{path}: mesh {geom_name!r} has triangle indices outside 0..{n_tri - 1}")
        if seen[index].any() or len(np.unique(index)) != len(index):
            raise SceneFormatError(f"{path}: mesh {geom_name!r} repeats triangles")
        seen[index] = True
        positions[index] = verts[faces].astype(np.float32)
        normals[index] = np.asarray(part.vertex_normals)[faces].astype(np.float32)
        colors[index] = np.asarray(attrs["_COLOR_EXACT"], np.float32).reshape(-1, 3)[faces]
        tri_ids[index] = [int(v) for v in match.groups()]
    if not seen.all():
        raise SceneFormatError(f"{path}: holds {int(seen.sum())} of the {n_tri} triangles its annotation file announces")
    return SceneMesh(
        positions.reshape(-1, 3),
        normals.reshape(-1, 3),
        colors.reshape(-1, 3),
        np.repeat(tri_ids[:, 2], 3).astype(np.int32),
        np.repeat(tri_ids[:, 0], 3).astype(np.int32),
        np.repeat(tri_ids[:, 1], 3).astype(np.int32),
    )


def load_scene(path) -> Scene:
    """Load a scene written by ``export_scene``, from its .glb or its .json path."""
    path = Path(path)
    if path.suffix.lower() == ".glb":
        json_path = path.with_suffix(".json")
        doc = _read_json(json_path)
        glb_path = path
    elif path.suffix.lower() == ".json":
        json_path = path
        doc = _read_json(json_path)
        glb_name = doc["glb"]
        if not isinstance(glb_name, str) or Path(glb_name).name != glb_name:
            raise SceneFormatError(f"{json_path}: field 'glb' must be a file name beside it, got {glb_name!r}")
        glb_path = json_path.parent / glb_name
    else:
        raise SceneFormatError(f"{path}: expected a scene's .glb or .json file")

    n_tri = doc["num_triangles"]
    if not isinstance(n_tri, int) or n_tri < 0:
        raise SceneFormatError(f"{json_path}: num_triangles must be a non-negative integer, got {n_tri!r}")

    def parse(section: str, reader):
        items = doc[section]
        if not isinstance(items, list):
            raise SceneFormatError(f"{json_path}: {section!r} must be a list")
        out = []
        for k, item in enumerate(items):
            try:
                out.append(reader(item))
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                raise SceneFormatError(f"{json_path}: {section}[{k}] is malformed ({_one_line(exc)})") from None
        return out

    rooms = parse("rooms", Room.from_dict)
    doors = parse("doors", Door.from_dict)
    objects = parse("objects", ObjectAnnotation.from_dict)
    categories = doc["categories"]
    if not isinstance(categories, dict) or not all(isinstance(v, int) for v in categories.values()):
        raise SceneFormatError(f"{json_path}: 'categories' must map names to integer ids")
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise SceneFormatError(f"{json_path}: 'meta' must be an object")
    seed = doc.get("seed")
    if seed is not None and not isinstance(seed, int):
        raise SceneFormatError(f"{json_path}: 'seed' must be an integer or null, got {seed!r}")
    mesh = _read_glb(glb_path, n_tri)
    return Scene(
        scene_id=str(doc["scene_id"]),
        mesh=mesh,
        objects=objects,
        rooms=rooms,
        doors=doors,
        categories={str(k): int(v) for k, v in categories.items()},
        seed=seed,
        meta=meta,
    )
