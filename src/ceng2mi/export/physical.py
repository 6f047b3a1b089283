"""The homework scene as a Mitsuba scene dict of stock plugins only (the ``--physical`` export).

Every choice is an approximation of RULES.md by a physically based renderer; docs/export.md
states each one and the table of how far the result is from the exact render. Radiance is in
the homework's 0..255 scale, as in the exact flavour: the film holds the homework colour, and
``ceng2mi render`` (or any Mitsuba program) truncates it to the 8-bit image.

``physical_dict(scene)`` returns ``(scene_dict, warnings, mesh_children)``; the dict holds
in-memory ``mi.Mesh``es (per material: the faces the camera sees from the front, and those it
sees from behind with reversed winding), which ``xml_writer.write_scene`` writes as PLY, giving
each the BSDF reference and ambient emitter ``mesh_children(mesh, key)`` names.
"""

import math

import mitsuba as mi
import numpy as np

from ..render.translate import compact, faces_by_material, used_material_ids
from .highlights import highlight_view_cos

DEFAULT_SPP = 64
# Point lights x k, diffuse and glossy reflectances / k: direct light stays as it is, light that
# reaches a surface after a diffuse or glossy bounce (which the homework does not have) is k
# times weaker. 1 gives the plausible physical scene; see docs/export.md for the comparison.
DEFAULT_LIGHT_FACTOR = 1000.0


def material_key(material_id):
    return f"material_{material_id}"


def _rgb(values):
    return {"type": "rgb", "value": [float(v) for v in values]}


def _blinn_phong_alpha(phong):
    """Beckmann roughness with the same highlight width as cos^n (Walter et al. 2007)."""
    return math.sqrt(2.0 / (max(phong, 0.0) + 2.0))


def _glossy_weight(material, view_cos=1.0):
    """Reflectance of the microfacet lobe whose peak radiance matches ks*(n.h)^n under point light.

    A Beckmann lobe with specular_reflectance s and alpha^2 = 2/(n+2) gives, for intensity pi*I,
    a peak radiance I/d^2 * s*(n+2)/(8 cos(theta_o)) (the microfacet 1/(4 cos_o) term, G ~ 1);
    s = 8 ks cos_o/(n+2) matches ks where the surface is seen at cos_o = ``view_cos``.
    """
    return [8.0 * k * view_cos / (max(material.phong, 0.0) + 2.0) for k in material.specular]


def light_exchange_factor(scene, glossy, mirror, requested=None):
    """The factor k: at least the smallest k such that every material's diffuse/k + glossy/k +
    mirror fits one blendbsdf, and at least ``requested`` (default DEFAULT_LIGHT_FACTOR).

    Mitsuba RGB reflectances must lie in [0, 1] and blendbsdf mixes (weights sum to 1), so the
    sum of a material's components must not exceed 1. Dividing diffuse and glossy reflectances by
    k and multiplying point-light intensities by k leaves all direct lighting unchanged.
    ``glossy``: (material id, shape group) -> the glossy lobe's reflectance; ``mirror``:
    material id -> the mirror's.
    """
    k = 1.0
    for (mid, _), g in glossy.items():
        km = max(mirror[mid])
        rest = max(scene.materials[mid].diffuse) + max(g)
        if rest > 0 and km < 1.0:
            k = max(k, rest / (1.0 - km))
    return max(k, DEFAULT_LIGHT_FACTOR if requested is None else requested)


def material_bsdf(material, k, glossy, mirror):
    """A blend of diffuse, Beckmann roughconductor and smooth conductor, component sum <= 1.
    ``glossy``: the Beckmann lobe's reflectance before the division by k; ``mirror``: the
    mirror's."""
    parts = []  # (max channel, rgb, kind)
    # Mitsuba refuses negative reflectances (the homework would subtract light): 0 instead
    kd = [max(c, 0.0) / k for c in material.diffuse]
    ks = [max(c, 0.0) / k for c in glossy]
    km = [max(c, 0.0) for c in mirror]
    for rgb, kind in ((kd, "diffuse"), (ks, "glossy"), (km, "mirror")):
        if max(rgb) > 0:
            parts.append([max(rgb), rgb, kind])
    clipped = False
    total = sum(p[0] for p in parts)
    if total > 1.0:  # only a mirror reflectance near 1 with other components gets here
        clipped = True
        for p in parts:
            p[1] = [c / total for c in p[1]]
            p[0] /= total
        total = 1.0
    if not parts:
        return {"type": "diffuse", "reflectance": _rgb((0, 0, 0))}, clipped

    def leaf(weight, rgb, kind):
        # Each component scaled by 1/weight so that the blend's sum reproduces it exactly.
        value = _rgb([c / weight for c in rgb])
        if kind == "diffuse":
            return {"type": "diffuse", "reflectance": value}
        if kind == "glossy":
            return {"type": "roughconductor", "material": "none", "distribution": "beckmann",
                    "alpha": _blinn_phong_alpha(material.phong), "specular_reflectance": value}
        return {"type": "conductor", "material": "none", "specular_reflectance": value}

    # Weights proportional to each component's largest channel (importance sampling follows
    # the weights), normalised to 1; each leaf's largest channel is then `total` <= 1.
    weights = [p[0] / total for p in parts]
    leaves = [leaf(w, p[1], p[2]) for w, p in zip(weights, parts)]
    # Nest: blend(w0 | rest) where rest = blend(w1 | w2); blendbsdf's weight selects the second.
    bsdf = leaves[-1]
    remaining = weights[-1]
    for w, node in zip(reversed(weights[:-1]), reversed(leaves[:-1])):
        bsdf = {"type": "blendbsdf", "weight": remaining / (remaining + w), "a": node, "b": bsdf}
        remaining += w
    return bsdf, clipped


def back_side_bsdf(mirror):
    """What the homework does on a triangle's back side: no light from that side (n.l < 0 with
    the front normal), but the mirror still reflects (r = d - 2 (d.n) n works on both sides)."""
    if max(mirror) > 0:
        return {"type": "conductor", "material": "none",
                "specular_reflectance": _rgb([min(max(c, 0.0), 1.0) for c in mirror])}
    return {"type": "diffuse", "reflectance": _rgb((0, 0, 0))}


def two_sided(front, back):
    """``twosided`` with one BSDF per side: the first nested BSDF is the front."""
    return {"type": "twosided", "front": front, "back": back}


def _split_by_side(vertices, faces, eye):
    """(faces the camera sees from the front, faces it sees from behind with reversed winding).

    The homework shades both sides with the front normal; Mitsuba's area emitter (the ambient
    term) shines from the front only. Reversing the back-seen faces puts their emitter on the
    camera's side; their BSDF swaps sides to match (``_reversed``). A plane has the camera on
    one side only, so the split is exact for primary rays.
    """
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    back = np.einsum("ij,ij->i", np.cross(v1 - v0, v2 - v0), eye - v0) < 0
    return faces[~back], faces[back][:, [0, 2, 1]]


def _mesh(name, vertices, faces):
    """An in-memory mi.Mesh of the faces (0-based), holding only the vertices it uses (the
    translator's grouping: vertices rounded to float32 once)."""
    used, local = compact(vertices, faces)
    mesh = mi.Mesh(name, len(used), len(local))
    params = mi.traverse(mesh)
    # flat vertex-major arrays in the mesh's own storage types (any variant, scalar included)
    positions, indices = type(params["vertex_positions"]), type(params["faces"])
    params["vertex_positions"] = positions(np.ascontiguousarray(used, np.float32).ravel())
    params["faces"] = indices(np.ascontiguousarray(local, dtype=np.uint32).ravel())
    params.update()
    return mesh


def _scene_bounds(scene):
    points = [np.asarray(scene.vertices, dtype=np.float64).reshape(-1, 3)]
    for s in scene.spheres:
        c = np.asarray(scene.vertices[s.center - 1], dtype=np.float64)
        points.append(np.array([c - s.radius, c + s.radius]))
    pts = np.concatenate(points) if points else np.zeros((0, 3))
    if len(pts) == 0:
        return None
    return pts.min(axis=0), pts.max(axis=0)


def sensor_dict(scene, spp, warnings):
    cam = scene.camera
    l, r, b, t = (float(x) for x in cam.near_plane)
    d = float(cam.near_distance)
    width, height = int(cam.width), int(cam.height)
    pixel_w, pixel_h = (r - l) / width, (t - b) / height
    if not math.isclose(pixel_w, pixel_h, rel_tol=1e-9):
        # perspective has square pixels: keep the width and the horizontal field of view, fit
        # the height; what rounding leaves is a vertical stretch.
        fitted = max(1, round(width * (t - b) / (r - l)))
        stretch = abs(fitted * pixel_w - (t - b)) / (t - b)
        film = (f"the film is {width} x {fitted} instead of {width} x {height}" if fitted != height
                else f"the film keeps {width} x {height}")
        warnings.append(
            f"non-square pixels ({pixel_w:.6g} x {pixel_h:.6g} on the near plane) cannot be "
            f"expressed: {film}, same horizontal field of view, vertical extent off by "
            f"{stretch:.2%}")
        height = fitted
    e = np.asarray(cam.position, dtype=np.float64)
    bounds = _scene_bounds(scene)
    far = 1e4
    if bounds is not None:
        lo, hi = bounds
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        far = max(far, 2.0 * float(np.max(np.linalg.norm(corners - e, axis=1))) + 1.0)
    to_world = mi.ScalarTransform4d().look_at(
        [float(x) for x in e], [float(x) for x in e + np.asarray(cam.gaze, dtype=np.float64)],
        [float(x) for x in cam.up])
    return {
        "type": "perspective",
        "fov_axis": "x",
        "fov": math.degrees(2.0 * math.atan((r - l) / (2.0 * d))),
        # The near plane's centre ((l+r)/2, (b+t)/2) in film widths/heights (Mitsuba's film y
        # points down).
        "principal_point_offset_x": (l + r) / 2.0 / (r - l) + 0.0,  # + 0.0: no "-0"
        "principal_point_offset_y": -(b + t) / 2.0 / (t - b) + 0.0,
        "near_clip": far * 1e-7,
        "far_clip": far,
        "to_world": to_world,
        "film": {"type": "hdrfilm", "width": width, "height": height, "pixel_format": "rgb",
                 "component_format": "float32", "rfilter": {"type": "box"}},
        # stratified samples: next-event estimation picks one light per sample, and spreading
        # those picks evenly over a pixel halves the error of the independent sampler (measured)
        "sampler": {"type": "multijitter", "sample_count": int(spp)},
    }


def physical_dict(scene, spp=DEFAULT_SPP, light_factor=None):
    """(Mitsuba scene dict of stock plugins, one-line warnings, mesh_children) for a scene."""
    warnings = []
    used = used_material_ids(scene)
    grouped = faces_by_material(scene)
    # The glossy lobe's view compensation, per shape: a material's triangles (one group) and
    # each of its spheres, which the camera may see at very different angles (a floor at
    # grazing angles, a sphere head on).
    glossy = {}  # (material id, None for its triangles or a sphere id) -> lobe reflectance
    no_faces = np.zeros((0, 3), dtype=np.int64)
    for mid in used:
        m = scene.materials[mid]
        _, lost = highlight_view_cos(scene, mid, grouped.get(mid, no_faces))
        if mid in grouped:
            glossy[(mid, None)] = _glossy_weight(m, highlight_view_cos(scene, mid, grouped[mid],
                                                                       [])[0])
        for sphere in scene.spheres:
            if sphere.material == mid:
                glossy[(mid, sphere.id)] = _glossy_weight(
                    m, highlight_view_cos(scene, mid, no_faces, [sphere])[0])
        if lost > 0.05:
            warnings.append(f"material {mid}: {lost:.0%} of its specular highlight in view comes "
                            "from lights behind the surface or is seen from behind, which no "
                            "physical BSDF reflects (RULES.md does not gate it by n.l)")
    mirrors = any(scene.materials[mid].mirrors for mid in used)
    depth = int(scene.max_depth) if mirrors else 0
    # Depth 0: the homework follows no mirror ray, and a mirror lobe would still show the
    # emitters (background, ambient) it reflects, so there is none.
    mirror = {mid: tuple(scene.materials[mid].mirror) if depth > 0 else (0.0, 0.0, 0.0)
              for mid in used}
    k = light_exchange_factor(scene, glossy, mirror, light_factor)
    if light_factor is not None and k > light_factor:
        warnings.append(f"light factor {light_factor:g} is too small for these materials, "
                        f"using {k:.6g}")
    weak = k >= 100  # indirect light at most 1 % of its physical strength
    # path: max_depth 1 = emitters seen directly, 2 = + direct lighting, each mirror bounce +1.
    max_depth = depth + 2
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": max_depth,
                        # no Russian roulette: the homework never terminates paths at random
                        "rr_depth": max_depth + 1},
         "sensor": sensor_dict(scene, spp, warnings)}
    if depth > 0 and not weak:
        warnings.append(f"the path tracer follows {depth} bounce(s) for the mirrors, so it also "
                        f"adds diffuse interreflection the homework does not have (at 1/{k:.3g})")

    eye = np.asarray(scene.camera.position, dtype=np.float64)
    vertices = np.asarray(scene.vertices, dtype=np.float64)
    faces = {mid: _split_by_side(vertices, f, eye) for mid, f in grouped.items()}

    def bsdf_key(mid, group):
        return material_key(mid) + ("" if group is None else f"_sphere_{group}")

    for mid in used:
        m = scene.materials[mid]
        if min(*m.diffuse, *m.specular, *m.mirror) < 0:
            warnings.append(f"material {mid}: negative reflectances cannot be expressed, "
                            "using 0")
        back = back_side_bsdf(mirror[mid])
        clipped = False
        for (gmid, group), lobe in glossy.items():
            if gmid != mid:
                continue
            bsdf, scaled = material_bsdf(m, k, lobe, mirror[mid])
            clipped |= scaled
            # the key is the id the shapes refer to
            d[bsdf_key(mid, group)] = two_sided(bsdf, back)
            if group is None and len(faces[mid][1]):
                # for the faces written with reversed winding, the sides swap
                d[material_key(mid) + "_reversed"] = two_sided(back, bsdf)
        if clipped:
            warnings.append(f"material {mid}: mirror {max(m.mirror):g} plus diffuse/specular "
                            "exceed a reflectance of 1; all its components are scaled down")

    ambient = [float(a) for a in scene.ambient]
    has_points = bool(scene.lights)

    def ambient_emitter(material):
        radiance = [ka * ia for ka, ia in zip(material.ambient, ambient)]
        if max(radiance) <= 0:
            return None
        # Never picked by next-event estimation (weight 0) while point lights exist: the
        # ambient term is what a camera or mirror ray sees on the surface itself.
        return {"type": "area", "radiance": _rgb(radiance),
                "sampling_weight": 0.0 if has_points else 1.0}

    self_meshes = {}
    for mid, (front_faces, back_faces) in faces.items():
        for part, suffix in ((front_faces, ""), (back_faces, "_reversed")):
            if len(part):
                key = f"mesh_{material_key(mid)}{suffix}"
                d[key] = _mesh(key, vertices, part)
                self_meshes[key] = (mid, material_key(mid) + suffix)
    for s in scene.spheres:
        c = scene.vertices[s.center - 1]
        node = {"type": "sphere", "center": [float(x) for x in c], "radius": float(s.radius),
                "bsdf": {"type": "ref", "id": bsdf_key(s.material, s.id)}}
        emitter = ambient_emitter(scene.materials[s.material])
        if emitter:
            node["emitter"] = emitter
        d[f"sphere_{s.id}"] = node

    for light in scene.lights:
        d[f"light_{light.id}"] = {
            "type": "point", "position": [float(x) for x in light.position],
            # E = I_mitsuba/d^2 and a diffuse surface returns rho/pi * E: with I_mitsuba = pi*k*I
            # and rho = kd/k that is kd*I/d^2
            "intensity": _rgb([math.pi * k * i for i in light.intensity]),
            # next-event estimation picks one light per sample: by power, to lower the noise
            "sampling_weight": max(sum(float(i) for i in light.intensity), 1e-6)}

    background = [float(c) for c in scene.background]
    if max(background) > 0:
        d["background"] = {"type": "constant", "radiance": _rgb(background),
                           "sampling_weight": 0.0 if has_points else 1.0}
        if not weak:
            warnings.append("the background colour is a constant environment light: it also "
                            f"lights the scene (at 1/{k:.3g})")

    def mesh_children(mesh, key):
        mid, bsdf_key = self_meshes[key]
        children = {"bsdf": {"type": "ref", "id": bsdf_key}}
        emitter = ambient_emitter(scene.materials[mid])
        if emitter:
            children["emitter"] = emitter
        return children

    return d, warnings, mesh_children
