"""Probe scenes written from a few Python values, and the pixel geometry of the flat ones.

Every probe of the check-up is one ``Probe``: a camera, materials, lights and shapes, written
in the assignment's text format (``text()``) so that any student's reader takes it. Values are
written with ``repr`` so that binary fractions (ka = v / 256) stay exact.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Camera:
    position: tuple = (1.0, 0.5, 6.0)
    gaze: tuple = (0.0, 0.0, -1.0)
    up: tuple = (0.0, 1.0, 0.0)
    plane: tuple = (-0.5, 0.5, -0.5, 0.5)  # l r b t
    near: float = 1.0
    size: tuple = (32, 32)  # nx ny


@dataclass(frozen=True)
class Material:
    ambient: tuple = (0, 0, 0)
    diffuse: tuple = (0, 0, 0)
    specular: tuple = (0, 0, 0)
    phong: float = 1
    mirror: tuple = (0, 0, 0)


@dataclass
class Probe:
    camera: Camera = field(default_factory=Camera)
    # Written at position - origin: the file's camera sits at (0, 0, 0), so a tracer that adds
    # the camera position twice still sees every probe but the camera family's.
    origin: tuple = Camera().position
    background: tuple = (0, 0, 0)
    ambient: tuple = (0, 0, 0)
    depth: int = 0
    epsilon: float = 1e-3
    materials: list = field(default_factory=list)  # [Material], ids from 1
    lights: list = field(default_factory=list)  # [(position, intensity)]
    vertices: list = field(default_factory=list)  # [(x, y, z)], ids from 1
    shapes: list = field(default_factory=list)  # [("sphere", material, centre, r) |
    #                                              ("triangle", material, (a, b, c)) |
    #                                              ("mesh", material, [(a, b, c), ...])]

    def material(self, m):
        self.materials.append(m)
        return len(self.materials)

    def vertex(self, p):
        self.vertices.append(tuple(float(x) for x in p))
        return len(self.vertices)

    def sphere(self, material, centre, radius):
        self.shapes.append(("sphere", material, self.vertex(centre), radius))

    def triangle(self, material, a, b, c):
        self.shapes.append(("triangle", material, tuple(self.vertex(p) for p in (a, b, c))))

    def quad(self, material, centre, du, dv, kind="triangle"):
        """Two triangles of the parallelogram centre +- du +- dv, front face toward du x dv."""
        c, du, dv = (np.asarray(x, float) for x in (centre, du, dv))
        a, b, cc, d = (self.vertex(p) for p in (c - du - dv, c + du - dv, c + du + dv, c - du + dv))
        faces = [(a, b, cc), (a, cc, d)]
        if kind == "mesh":
            self.shapes.append(("mesh", material, faces))
        else:
            self.shapes.extend(("triangle", material, f) for f in faces)

    def text(self):
        out = []

        def block(tag, *lines):
            out.append(f"#{tag}")
            out.extend(lines)
            out.append("")

        def vec(v):
            return " ".join(repr(float(x)) for x in v)

        def at(v):
            return vec(np.asarray(v, float) - self.origin)

        cam = self.camera
        block("BackgroundColor", vec(self.background))
        block("MaxRecursionDepth", str(self.depth))
        block("ShadowRayEpsilon", repr(float(self.epsilon)))
        block("Camera", at(cam.position), vec(cam.gaze), vec(cam.up), vec(cam.plane),
              repr(float(cam.near)), f"{cam.size[0]} {cam.size[1]}")
        for i, m in enumerate(self.materials, 1):
            block("Material", str(i), vec(m.ambient), vec(m.diffuse), vec(m.specular),
                  repr(float(m.phong)), vec(m.mirror))
        block("AmbientLight", vec(self.ambient))
        for i, (pos, intensity) in enumerate(self.lights, 1):
            block("PointLight", str(i), at(pos), vec(intensity))
        block("VertexList", *(at(v) for v in self.vertices))
        counts = {}
        for shape in self.shapes:  # in the file order the shapes were added
            kind = shape[0]
            counts[kind] = counts.get(kind, 0) + 1
            if kind == "sphere":
                block("Sphere", str(counts[kind]), str(shape[1]), str(shape[2]),
                      repr(float(shape[3])))
            elif kind == "triangle":
                block("Triangle", str(counts[kind]), str(shape[1]), " ".join(map(str, shape[2])))
            else:
                block("Mesh", str(counts[kind]), str(shape[1]),
                      *(" ".join(map(str, f)) for f in shape[2]))
        return "\n".join(out)


def pixel_rays(cam, mistakes=frozenset()):
    """(origin (3,), directions (ny, nx, 3)) of RULES.md's primary rays, or of a tracer with
    these geometric camera mistakes (no-pixel-half, square-pixels, basis-unnormalized)."""
    e = np.asarray(cam.position, float)
    w = -np.asarray(cam.gaze, float) / np.linalg.norm(cam.gaze)
    u = np.cross(cam.up, w)
    if "basis-unnormalized" not in mistakes:
        u /= np.linalg.norm(u)
    v = np.cross(w, u)
    left, right, bottom, top = cam.plane
    nx, ny = cam.size
    q = e - w * cam.near + u * left + v * top
    centre = 0.0 if "no-pixel-half" in mistakes else 0.5
    row = (right - left) / nx if "square-pixels" in mistakes else (top - bottom) / ny
    su = (np.arange(nx) + centre) * (right - left) / nx
    sv = (np.arange(ny) + centre) * row
    s = q + su[None, :, None] * u - sv[:, None, None] * v
    d = s - e
    return e, d / np.linalg.norm(d, axis=2, keepdims=True)


def plane_hits(cam, z, mistakes=frozenset()):
    """(points (ny, nx, 3), view vectors wo) where the primary rays meet the plane z = const."""
    e, d = pixel_rays(cam, mistakes)
    t = (z - e[2]) / d[..., 2]
    return e + d * t[..., None], -d
