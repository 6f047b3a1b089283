"""Where the physical export's glossy lobes must be right: the camera's view of each material's
highlights (``highlight_view_cos``: the cosine that compensates the Beckmann lobe's 1/cos_o, and
the share of the homework's highlight no physical BSDF gives), from fixed pseudo-random samples
of its surface. docs/export.md, materials, has the measurements.
"""

import math

import numpy as np

from ..render.translate import faces_by_material


def _surface_samples(scene, material_id, vertices, faces, spheres=None):
    """(points, front normals, areas, on_sphere) over the surfaces of a material: points on its
    ``faces`` (0-based), and 256 Fibonacci points per sphere (``spheres``, default: all of this
    material's)."""
    points, normals, areas, on_sphere = [], [], [], []
    if faces is not None and len(faces):
        v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
        cross = np.cross(v1 - v0, v2 - v0)
        length = np.linalg.norm(cross, axis=1)
        keep = length > 0
        v0, v1, v2, cross, length = v0[keep], v1[keep], v2[keep], cross[keep], length[keep]
        # m fixed pseudo-random points per face (a big floor of two triangles needs many, a
        # 5k-face mesh one each, its centroid)
        m = int(np.clip(4096 // max(len(v0), 1), 1, 256))
        if m == 1:
            a, b = np.full((1, 1), 1 / 3), np.full((1, 1), 1 / 3)
        else:
            r1, r2 = np.random.default_rng(0).random((2, 1, m))
            a, b = 1 - np.sqrt(r1), np.sqrt(r1) * (1 - r2)  # uniform on the triangle
        p = v0[:, None] + a[..., None] * (v1 - v0)[:, None] + b[..., None] * (v2 - v0)[:, None]
        points.append(p.reshape(-1, 3))
        normals.append(np.repeat(cross / length[:, None], m, axis=0))
        areas.append(np.repeat(0.5 * length / m, m))
        on_sphere.append(np.zeros(len(v0) * m, dtype=bool))
    n = 256
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    unit = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
    if spheres is None:
        spheres = [sphere for sphere in scene.spheres if sphere.material == material_id]
    for sphere in spheres:
        points.append(vertices[sphere.center - 1] + sphere.radius * unit)
        normals.append(unit)
        areas.append(np.full(n, 4.0 * math.pi * sphere.radius ** 2 / n))
        on_sphere.append(np.ones(n, dtype=bool))
    if not points:
        return None
    return tuple(np.concatenate(x) for x in (points, normals, areas, on_sphere))


def _in_view(cam, points):
    """Which points lie inside the camera's frustum (occlusion not considered)."""
    e = np.asarray(cam.position, dtype=np.float64)
    w = -np.asarray(cam.gaze, dtype=np.float64) / np.linalg.norm(cam.gaze)
    u = np.cross(cam.up, w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    depth = -(points - e) @ w
    l, r, b, t = cam.near_plane
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (points - e) @ u / depth * cam.near_distance
        y = (points - e) @ v / depth * cam.near_distance
    return (depth > 0) & (x >= min(l, r)) & (x <= max(l, r)) & (y >= min(b, t)) & (y <= max(b, t))


def highlight_view_cos(scene, material_id, faces=None, spheres=None):
    """(cos(theta_o) where this material's highlights are, share of the highlights no physical
    BSDF can give), as the camera sees them.

    The first is the harmonic mean of n.wo over the material's surface in view, weighted by
    the projected area and by the homework highlight strength sum_L I_L/d^2 (n.h)^phong over
    the lights a physical lobe sees (n.l > 0, camera on the front side): the value that makes
    the Beckmann lobe's 1/cos_o factor right on average where the highlights are (1 when no
    highlight is in view). The second is the part of the homework's highlight strength in view
    that comes from lights behind the surface or is seen from behind (RULES.md does not gate
    the specular term by n.l). ``faces``, ``spheres``: the surfaces to look at (default: all
    of the material's).
    """
    vertices = np.asarray(scene.vertices, dtype=np.float64)
    if faces is None:
        faces = faces_by_material(scene).get(material_id)
    samples = _surface_samples(scene, material_id, vertices, faces, spheres)
    material = scene.materials[material_id]
    if samples is None or not scene.lights or max(material.specular) <= 0:
        return 1.0, 0.0
    points, normals, areas, on_sphere = samples
    to_eye = np.asarray(scene.camera.position, dtype=np.float64) - points
    wo = to_eye / np.maximum(np.linalg.norm(to_eye, axis=1), 1e-300)[:, None]
    cos_o = np.einsum("ij,ij->i", normals, wo)
    # a sphere hides its own back; a triangle seen from behind is seen
    seen = _in_view(scene.camera, points) & ~(on_sphere & (cos_o <= 0))
    front = cos_o > 0
    everything = np.zeros(len(points))
    physical = np.zeros(len(points))
    for light in scene.lights:
        to_light = np.asarray(light.position, dtype=np.float64) - points
        dist2 = np.maximum(np.einsum("ij,ij->i", to_light, to_light), 1e-300)
        wi = to_light / np.sqrt(dist2)[:, None]
        h = wi + wo
        h /= np.maximum(np.linalg.norm(h, axis=1), 1e-300)[:, None]
        n_h = np.maximum(np.einsum("ij,ij->i", normals, h), 0.0)
        term = sum(light.intensity) / dist2 * n_h ** material.phong
        everything += term
        physical += np.where(front & (np.einsum("ij,ij->i", normals, wi) > 0), term, 0.0)
    # the solid angle each sample covers from the eye: what its share of the pixels is
    projected = areas * np.abs(cos_o) / np.maximum(np.einsum("ij,ij->i", to_eye, to_eye), 1e-300)
    total = float(np.where(seen, projected * everything, 0.0).sum())
    weight = np.where(seen, projected * physical, 0.0)
    lost = 1.0 - float(weight.sum()) / total if total > 0 else 0.0
    if not weight.sum() > 0:
        return 1.0, lost
    cos_o = np.maximum(np.abs(cos_o), 0.05)
    return float(weight.sum() / (weight / cos_o).sum()), lost
