"""``ceng2mi_camera``: the homework camera (RULES.md, Camera) as a Mitsuba sensor.

Parameters: ``position``, ``gaze``, ``up`` (3-vectors), ``left``, ``right``, ``bottom``, ``top``
(the near plane, may be asymmetric), ``near_distance``, and a film giving the resolution. The
stock ``perspective`` sensor cannot express non-square pixels or an off-centre near plane; this
one can, and keeps every parameter in double precision. ``ceng2mi_whitted`` builds its
pixel-centre rays from ``pixel_geometry()``; ``sample_ray`` serves any other integrator.
"""

import math

import drjit as dr
import mitsuba as mi

VARIANT = mi.variant()


def _vec(props, name):
    if name not in props:
        raise ValueError(f"ceng2mi_camera: '{name}' is required")
    value = tuple(float(c) for c in props.get(name))
    if len(value) != 3:
        raise ValueError(f"ceng2mi_camera: '{name}' needs 3 values")
    return value


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _normalize(a):
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if n == 0:
        raise ValueError("ceng2mi_camera: zero-length gaze, or up parallel to gaze")
    return (a[0] / n, a[1] / n, a[2] / n)


class HomeworkCamera(mi.Sensor):
    def __init__(self, props):
        super().__init__(props)
        self.position = _vec(props, "position")
        self.gaze = _vec(props, "gaze")
        self.up = _vec(props, "up")
        self.left, self.right = float(props.get("left")), float(props.get("right"))
        self.bottom, self.top = float(props.get("bottom")), float(props.get("top"))
        self.near_distance = float(props.get("near_distance"))
        if self.near_distance <= 0:
            raise ValueError("ceng2mi_camera: 'near_distance' must be positive")
        if self.left == self.right or self.bottom == self.top:
            raise ValueError("ceng2mi_camera: the near plane is empty")
        # RULES.md: w = -normalize(gaze), u = normalize(cross(up, w)), v = cross(w, u).
        self.w = tuple(-c for c in _normalize(self.gaze))
        self.u = _normalize(_cross(self.up, self.w))
        self.v = _cross(self.w, self.u)

    def pixel_geometry(self, mistakes=frozenset()):
        """(e, q, du, dv) in double precision, with the pixel (i, j) centre at
        s = q + (i + 0.5) * du - (j + 0.5) * dv; du, dv are 3-vectors along u and v.
        ``mistakes`` (ceng2mi.diagnose.catalogue ids): the camera mistakes basis-unnormalized
        (u = cross(up, w), v = cross(w, u)) and square-pixels (rows (r-l)/nx apart)."""
        width, height = self.film().size()
        e, u, v, w, d = self.position, self.u, self.v, self.w, self.near_distance
        if "basis-unnormalized" in mistakes:
            u = _cross(self.up, w)
            v = _cross(w, u)
        m = tuple(e[k] - w[k] * d for k in range(3))
        q = tuple(m[k] + self.left * u[k] + self.top * v[k] for k in range(3))
        su = (self.right - self.left) / width
        sv = (self.top - self.bottom) / height
        if "square-pixels" in mistakes:
            sv = su
        return e, q, tuple(su * c for c in u), tuple(sv * c for c in v)

    def sample_ray(self, time, wavelength_sample, position_sample, aperture_sample,
                   active=True):
        # position_sample spans the film: (0, 0) top-left corner, (1, 1) bottom-right.
        width, height = self.film().size()
        e, q, du, dv = self.pixel_geometry()
        x = position_sample.x * width
        y = position_sample.y * height
        s = mi.Point3f(q[0] + x * du[0] - y * dv[0], q[1] + x * du[1] - y * dv[1],
                       q[2] + x * du[2] - y * dv[2])
        origin = mi.Point3f(e[0], e[1], e[2])
        ray = mi.Ray3f(origin, dr.normalize(s - origin), dr.inf, time, mi.Color0f())
        return ray, mi.Color3f(1.0)

    def sample_ray_differential(self, time, wavelength_sample, position_sample,
                                aperture_sample, active=True):
        ray, weight = self.sample_ray(time, wavelength_sample, position_sample, aperture_sample,
                                      active)
        return mi.RayDifferential3f(ray), weight

    def traverse(self, callback):
        pass

    def to_string(self):
        return (f"HomeworkCamera[position={self.position}, gaze={self.gaze}, up={self.up}, "
                f"near_plane=({self.left}, {self.right}, {self.bottom}, {self.top}), "
                f"near_distance={self.near_distance}, film={tuple(self.film().size())}]")


mi.register_sensor("ceng2mi_camera", lambda props: HomeworkCamera(props))
