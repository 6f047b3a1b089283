"""The scene model into a Mitsuba 3 scene dict that models no more than the scene needs.

- each material that some shape uses: one ``ceng2mi_material`` BSDF (``material_id`` = file id),
  created once and shared by its shapes, so every material is one BSDF object;
- each sphere: a Mitsuba ``sphere``;
- all triangles and mesh faces of one material: ONE in-memory ``mi.Mesh`` holding only the
  vertices those faces use, vertices in file order within each face (the normal's orientation);
- the camera: ``ceng2mi_camera``; the rendering rules: ``ceng2mi_whitted``.

Coordinates are shifted (in double precision, before Mitsuba rounds them to float32) so that
the camera sits at the origin: the image does not change, but float32 keeps its precision where
the rays start, so that large coordinates and small shadow epsilons agree with the native
(double precision) tracer. ``scene_dict(..., recenter=False)`` keeps the file's coordinates.

Needs a Mitsuba variant set and ``ceng2mi_plugins`` registered (``engine.py`` does both).
Keys (stable, for export and tests): ``camera``, ``integrator``, ``material_<id>``,
``sphere_<id>``, ``mesh_material_<id>``.
"""

import numpy as np

REFLECTION_MISS = ("background", "black")


def _floats(values):
    return [float(c) for c in values]


def material_dict(m):
    return {"type": "ceng2mi_material", "material_id": int(m.id),
            "ambient": _floats(m.ambient), "diffuse": _floats(m.diffuse),
            "specular": _floats(m.specular), "phong": float(m.phong),
            "mirror": _floats(m.mirror)}


def camera_dict(c, shift=(0.0, 0.0, 0.0)):
    left, right, bottom, top = c.near_plane
    position = [p - o for p, o in zip(_floats(c.position), shift)]
    return {"type": "ceng2mi_camera", "position": position, "gaze": _floats(c.gaze),
            "up": _floats(c.up), "left": float(left), "right": float(right),
            "bottom": float(bottom), "top": float(top), "near_distance": float(c.near_distance),
            "film": {"type": "hdrfilm", "width": int(c.width), "height": int(c.height),
                     "pixel_format": "rgb", "rfilter": {"type": "box"}}}


def integrator_dict(scene, reflection_miss="background", shift=(0.0, 0.0, 0.0)):
    from ceng2mi_plugins.settings import format_light_table

    if reflection_miss not in REFLECTION_MISS:
        raise ValueError(f"reflection_miss must be one of {REFLECTION_MISS}")
    return {"type": "ceng2mi_whitted", "max_depth": int(scene.max_depth),
            "shadow_epsilon": float(scene.shadow_epsilon), "ambient": _floats(scene.ambient),
            "background": _floats(scene.background), "reflection_miss": reflection_miss,
            "lights": format_light_table([([p - o for p, o in zip(l.position, shift)], l.intensity)
                                            for l in scene.lights])}


def faces_by_material(scene, dtype=np.int64):
    """{material id: (F, 3) array of 0-based vertex indices}, triangles then mesh faces in
    file order, materials in order of first use. ``dtype=np.uint32`` gives them as the
    mi.Mesh stores them (the parser has checked every index against the vertex count)."""
    groups = {}
    for t in scene.triangles:
        groups.setdefault(t.material, []).append(np.asarray([t.vertices], dtype=np.int64))
    for m in scene.meshes:
        if len(m.faces):
            groups.setdefault(m.material, []).append(np.asarray(m.faces, dtype=np.int64))
    result = {}
    for mid, parts in groups.items():
        # One new array per material, in its final type (a 1M-face mesh's faces are 24 MB as
        # int64: no concatenated copy of a single part, no int64 temporary for uint32).
        faces = np.concatenate(parts, dtype=dtype, casting="unsafe") if len(parts) > 1 \
            else parts[0].astype(dtype, casting="unsafe")
        faces -= 1
        result[mid] = faces
    return result


def compact(vertices, faces):
    """(used vertices in index order, faces re-indexed into them), faces in their own type."""
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    if used.all():  # one mesh using the whole list: nothing to drop, no re-indexing
        return vertices, faces
    # The usual layout of several meshes: each uses one block of the vertex list. Then the
    # block is a view and the faces only move down (a 1M-face mesh: no 12 MB vertex copy and
    # no 3M-index gather).
    first = int(np.argmax(used))
    count = int(np.count_nonzero(used))
    if used[first:first + count].all():
        return vertices[first:first + count], faces - faces.dtype.type(first)
    # (Only the entries of used vertices are read, so the wrapped -1 of unsigned types before
    # the first used vertex does not matter.)
    new_index = np.cumsum(used, dtype=faces.dtype) - faces.dtype.type(1)
    return vertices[used], new_index[faces]


def used_material_ids(scene, groups=None):
    """Ids of the materials some shape uses, in file order (``groups``: faces_by_material)."""
    ids = {s.material for s in scene.spheres}
    ids.update(faces_by_material(scene) if groups is None else groups)
    return [mid for mid in scene.materials if mid in ids]


def build_mesh(name, vertices, faces, bsdf, shift=None):
    """An in-memory mi.Mesh from numpy arrays: ``vertices - shift`` in double precision,
    rounded once to float32."""
    import mitsuba as mi

    props = mi.Properties()
    props["bsdf"] = bsdf
    mesh = mi.Mesh(name, len(vertices), len(faces), props)
    params = mi.traverse(mesh)
    # Flat arrays in the mesh's own storage types (Dr.Jit arrays on llvm/cuda, dynamic
    # arrays on scalar), vertex-major: x0 y0 z0 x1 ...
    positions = type(params["vertex_positions"])
    indices = type(params["faces"])
    vertices32 = np.empty(np.shape(vertices), dtype=np.float32)
    # The subtraction runs in double (the inputs' type) and only its result is rounded to
    # float32: the same numbers as float32(vertices - shift), without a float64 temporary.
    np.subtract(vertices, 0.0 if shift is None else shift, out=vertices32, casting="same_kind")
    params["vertex_positions"] = positions(vertices32.ravel())
    params["faces"] = indices(np.ascontiguousarray(faces, dtype=np.uint32).ravel())
    params.update()
    return mesh


def scene_dict(scene, reflection_miss="background", recenter=True, geometry64=None):
    """The Mitsuba scene dict (materials and meshes already as Mitsuba objects).

    ``geometry64``: a dict to fill with the primitives in double precision, keyed by shape id,
    for the integrator's precise mode (``ceng2mi_whitted.precise_geometry``)."""
    import mitsuba as mi

    import ceng2mi_plugins  # noqa: F401  (registers the plugins for the current variant)

    ceng2mi_plugins.register()
    shift = _floats(scene.camera.position) if recenter else [0.0, 0.0, 0.0]
    # The file's vertices: each mesh shifts its own (no moved copy of all of them).
    vertices = np.asarray(scene.vertices, dtype=np.float64)
    shift64 = np.asarray(shift, dtype=np.float64)
    result = {"type": "scene", "camera": camera_dict(scene.camera, shift),
              "integrator": integrator_dict(scene, reflection_miss, shift)}
    groups = faces_by_material(scene, dtype=np.uint32)
    bsdfs = {}
    for mid in used_material_ids(scene, groups):
        bsdfs[mid] = mi.load_dict(material_dict(scene.materials[mid]))
        result[f"material_{mid}"] = bsdfs[mid]
    for s in scene.spheres:
        center = vertices[s.center - 1] - shift64
        result[f"sphere_{s.id}"] = {"type": "sphere", "center": _floats(center),
                                    "radius": float(s.radius), "bsdf": bsdfs[s.material]}
        if geometry64 is not None:
            geometry64[f"sphere_{s.id}"] = ("sphere", center, float(s.radius))
    for mid, faces in groups.items():
        used, local_faces = compact(vertices, faces)
        name = f"mesh_material_{mid}"
        result[name] = build_mesh(name, used, local_faces, bsdfs[mid], shift64)
        if geometry64 is not None:
            moved = used - shift64
            a = moved[local_faces[:, 0]]
            geometry64[name] = ("mesh", a, moved[local_faces[:, 1]] - a,
                                moved[local_faces[:, 2]] - a)
    return result


def watertight_geometry(scene):
    """The primitives in the native tracer's (file) order, with the Mitsuba shape and primitive
    each one became: ceng2mi_plugins.watertight.Geometry (the integrator's native edge
    decisions). No copy of the geometry: the model's own arrays, looked up when needed."""
    from ceng2mi_plugins.geometry import Geometry

    objects = sorted([(s.line, "sphere", s) for s in scene.spheres]
                     + [(t.line, "triangle", t) for t in scene.triangles]
                     + [(m.line, "mesh", m) for m in scene.meshes], key=lambda x: x[0])
    entries, first, start = [], {}, 0
    for _, kind, obj in objects:
        first[id(obj)] = start
        if kind == "sphere":
            entries.append(("sphere", int(obj.center), float(obj.radius)))
            start += 1
        elif kind == "triangle":
            entries.append(("triangle", tuple(int(v) for v in obj.vertices)))
            start += 1
        else:
            entries.append(("mesh", obj.faces))
            start += len(obj.faces)
    by_shape = {f"sphere_{s.id}": (np.array([0]), np.array([first[id(s)]])) for s in scene.spheres}
    # a material's mesh: its triangles, then its mesh faces (faces_by_material's order), as runs
    materials = {t.material for t in scene.triangles} | {m.material for m in scene.meshes if len(m.faces)}
    for mid in materials:
        runs = [(first[id(t)], 1) for t in scene.triangles if t.material == mid]
        runs += [(first[id(m)], len(m.faces)) for m in scene.meshes if m.material == mid and len(m.faces)]
        sizes = np.array([n for _, n in runs], dtype=np.int64)
        local = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        by_shape[f"mesh_material_{mid}"] = (local, np.array([f for f, _ in runs], dtype=np.int64))
    return Geometry(np.asarray(scene.vertices, dtype=np.float64), entries, by_shape, scene.camera,
                    _floats(scene.camera.position),
                    lights=[_floats(l.position) for l in scene.lights], epsilon=scene.shadow_epsilon)
