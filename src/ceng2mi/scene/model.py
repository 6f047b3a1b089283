"""The scene model: the homework scene as plain data, independent of Mitsuba.

Values are kept in double precision, as the file gives them. Line numbers are kept where a later
step (reference resolution, error messages) needs to point back into the file.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Camera:
    position: tuple
    gaze: tuple
    up: tuple
    near_plane: tuple  # (left, right, bottom, top)
    near_distance: float
    width: int
    height: int
    line: int = 0


@dataclass
class Material:
    id: int
    ambient: tuple
    diffuse: tuple
    specular: tuple
    phong: float
    mirror: tuple
    line: int = 0  # the id's line

    @property
    def mirrors(self):
        return any(c != 0.0 for c in self.mirror)


@dataclass
class PointLight:
    id: int
    position: tuple
    intensity: tuple
    line: int = 0


@dataclass
class Sphere:
    id: int
    material: int
    center: int  # 1-based vertex index
    radius: float
    line: int = 0
    material_line: int = 0
    center_line: int = 0


@dataclass
class Triangle:
    id: int
    material: int
    vertices: tuple  # three 1-based vertex indices, file order
    line: int = 0
    material_line: int = 0
    vertices_line: int = 0


@dataclass
class Mesh:
    id: int
    material: int
    faces: np.ndarray  # (F, 3) int64, 1-based vertex indices, file order
    line: int = 0
    material_line: int = 0
    face_lines: np.ndarray = None  # (F,) line number of each face


@dataclass
class Scene:
    camera: Camera
    background: tuple = (0.0, 0.0, 0.0)
    max_depth: int = 0
    shadow_epsilon: float = 1e-3
    ambient: tuple = (0.0, 0.0, 0.0)
    materials: dict = field(default_factory=dict)  # id -> Material, file order
    lights: list = field(default_factory=list)
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) float64
    spheres: list = field(default_factory=list)
    triangles: list = field(default_factory=list)
    meshes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)  # "no #Tag, using value" (no file prefix)

    @property
    def face_count(self):
        return len(self.triangles) + sum(len(m.faces) for m in self.meshes)
