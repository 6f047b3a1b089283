"""The check-up's probe families: small scenes that isolate one rule each.

Each function returns {probe name: Probe}. Everything a family does not ask about is trivial
(no lights where none is needed, one term per colour channel: ambient in red, diffuse in green,
specular in blue where a family needs more than one), so a broken rule elsewhere changes at most
the level of what is read, which the fits take as a free gain.
"""

import importlib.resources

import numpy as np

from .scenes import Camera, Material, Probe

Z = -2.0  # the flat probes' plane; the default camera sits at (1, 0.5, 6), 8 in front of it
FOOT = (1.0, 0.5, Z)  # where the centre pixel's ray meets it
AMBIENT_VALUE = 120.25  # ka * Ia in red: truncation and rounding both give 120
PEAK = 60.25  # the diffuse and specular probes' value at the foot of the light


def _floor(probe, material, z=Z):
    probe.quad(material, (FOOT[0], FOOT[1], z), (9, 0, 0), (0, 9, 0))


def camera():
    """Five markers of distinct hues in a view with non-square pixels, an up vector that is
    neither unit length nor perpendicular to the gaze, and the camera away from the origin."""
    cam = Camera(position=(0.7, 1.3, 7.0), up=(0.3, 2.0, -0.5), plane=(-0.6, 0.6, -0.32, 0.32),
                 size=(96, 64))
    p = Probe(camera=cam, ambient=(200, 200, 200), origin=(0, 0, 0))  # off the origin
    p.lights.append((cam.position, (9800, 9800, 9800)))
    hues = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1)]
    spots = [(-2.5, 1.2), (2.8, 0.9), (-1.2, -1.4), (1.5, -1.1), (0.3, 0.2)]
    for hue, (x, y) in zip(hues, spots):
        m = p.material(Material(ambient=tuple(0.5 * c for c in hue),
                                diffuse=tuple(0.5 * c for c in hue)))
        p.sphere(m, (0.7 + x, 1.3 + y, 0.0), 0.35)
    at_origin = Probe(**{**p.__dict__, "origin": cam.position})
    return {"camera-markers": p, "camera-markers-origin": at_origin}


MARKER_HUES = ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1))


AMBIENT_Z = Camera().position[2] - 1.5  # the ambient probes' quad, 1.5 before the camera


def ambient():
    """A flat quad 1.5 before the camera (the file's origin) with ka 0.5 and kd 0.25 in red, under
    0, 1 and 2 lights that add only green: red is ka * Ia = 120.25 everywhere; kd * Ia is 60.1;
    Ia taken for a point light at (0, 0, 0) gives 26.7 * cos^3 of the view angle."""
    out = {}
    for n in (0, 1, 2):
        p = Probe(ambient=(240.5, 0, 0))
        _floor(p, p.material(Material(ambient=(0.5, 0, 0), diffuse=(0.25, 0.5, 0))), AMBIENT_Z)
        p.lights = [((1, 0.5, 5.5), (0, 60, 0)), ((0, 1.5, 5.5), (0, 60, 0))][:n]
        out[f"ambient-{n}-lights"] = p
    return out


DISTANCES = (1.0, 2.0, 4.0)


def diffuse():
    """kd in green only, one light on the axis at 1, 2 and 4 from the quad (the peak is 60.25
    at every distance under 1/d^2); a radius-2 sphere lit from 1 above its top."""
    out = {}
    for dist in DISTANCES:
        p = Probe()
        _floor(p, p.material(Material(diffuse=(0, 0.5, 0))))
        p.lights.append(((FOOT[0], FOOT[1], Z + dist), (0, PEAK * dist * dist / 0.5, 0)))
        out[f"diffuse-at-{dist:g}"] = p
    p = Probe()
    p.sphere(p.material(Material(diffuse=(0, 0.5, 0))), (FOOT[0], FOOT[1], Z - 2), 2.0)
    p.lights.append(((FOOT[0], FOOT[1], Z + 1), (0, PEAK / 0.5, 0)))
    out["diffuse-sphere-r2"] = p
    return out


SPECULAR_LIGHT = (FOOT[0], FOOT[1], Z + 2)


def specular():
    """ks in blue only: the light 2 above the foot at exponents 5 and 40; a light below the
    quad's plane (n.l < 0 everywhere, n.h > 0 on part of it); exponent 2 where n.h < 0."""
    out = {}
    for phong in (5, 40):
        p = Probe()
        _floor(p, p.material(Material(specular=(0, 0, 0.5), phong=phong)))
        p.lights.append((SPECULAR_LIGHT, (0, 0, PEAK * 4 / 0.5)))
        out[f"specular-phong-{phong}"] = p
    for name, light, phong in (("specular-light-below", (7.0, 0.5, Z - 0.3), 5),
                               ("specular-negative-nh", (4.0, 0.5, Z - 1.5), 2)):
        p = Probe()
        _floor(p, p.material(Material(specular=(0, 0, 0.5), phong=phong)))
        p.lights.append((light, (0, 0, 3000)))
        out[name] = p
    return out


def shadows():
    """Light 1 (green) blocked by a sphere, light 2 (blue) free with a sphere beyond it; then
    ShadowRayEpsilon 0.5 and an occluder 0.75 above the quad."""
    p = Probe()
    _floor(p, p.material(Material(diffuse=(0, 0.5, 0.5))))
    occluder = p.material(Material(diffuse=(0, 0.5, 0.5)))
    p.lights = [((-1.5, 0.5, 1.0), (0, 1500, 0)), ((3.0, 0.5, 1.0), (0, 0, 1500))]
    p.sphere(occluder, (-1.1, 0.5, -0.5), 0.5)  # light 1's shadow: x in -1.7..0.3
    p.sphere(occluder, (3.4, 0.5, 3.4), 0.5)  # beyond light 2, out of view: x in 1.9..3.1
    out = {"shadows-two-lights": p}
    side = Camera(position=(5.0, 0.5, Z + 3), gaze=(-4.0, 0.0, -3.0))  # sees under the occluder
    q = Probe(camera=side, origin=side.position, epsilon=0.5, ambient=(100, 0, 0))
    _floor(q, q.material(Material(diffuse=(0, 0.5, 0))))
    q.lights = [((1.5, 0.5, Z + 3), (0, 1500, 0))]
    # red (ambient only), facing the floor: a shadow ray meets its front (back-face culling
    # leaves its shadow), 0.1-0.35 past the shadow rays' origins
    q.quad(q.material(Material(ambient=(1, 0, 0))), (1.5, 0.5, Z + 0.6), (0, 0.6, 0),
           (0.6, 0, 0))
    out["shadows-epsilon-0.5"] = q
    r = Probe(epsilon=0.15)  # a sphere 0.05 above the floor, a grazing light (offsets.txt's idea)
    _floor(r, r.material(Material(diffuse=(0, 0.6, 0))))
    r.sphere(r.material(Material(diffuse=(0, 0.6, 0))), (1.0, 0.5, Z + 0.55), 0.5)
    r.lights = [((-3.0, 0.5, Z + 0.6), (0, 3000, 0))]
    out["shadows-grazing-eps-0.15"] = r
    return out


def offsets():
    """A mirror wall with a sphere 0.05 before it, ShadowRayEpsilon 0.15: a reflected ray that
    starts along the normal starts inside the sphere's reflection."""
    cam = Camera(position=(5.0, 0.5, Z + 3), gaze=(-4.0, 0.0, -3.0))  # oblique: the gap shows
    p = Probe(camera=cam, origin=cam.position, epsilon=0.15, depth=1, background=(0, 0, 120),
              ambient=(60, 60, 60))
    p.quad(p.material(Material(ambient=(0.2, 0.2, 0.2), mirror=(0.8, 0.8, 0.8))), FOOT,
           (6, 0, 0), (0, 6, 0))
    p.sphere(p.material(Material(ambient=(1, 0, 0), diffuse=(0.6, 0, 0))),
             (1.2, 0.5, Z + 0.55), 0.5)
    p.lights = [((3.0, 3.0, 3.0), (3000, 3000, 3000))]
    return {"reflection-offset": p}


class FileProbe:
    """A probe kept as a file of this package (its text is the file's)."""

    def __init__(self, name):
        self.name = name
        self.camera = None

    def text(self):
        return importlib.resources.files(__package__).joinpath(self.name).read_text()


def cracks():
    """cracks.txt (also scenes/probes/, the dense suite's): a floor of quads whose diagonals
    run through pixel centres. Package data, so that a wheel or an autograder has it too."""
    return {"cracks": FileProbe("cracks.txt")}


def without_last_shape(probe):
    """The probe with its last shape (an occluder) left out: where that shape's shadow falls."""
    q = Probe(**{**probe.__dict__, "shapes": list(probe.shapes)})
    kind = q.shapes[-1][0]
    q.shapes = q.shapes[:-2] if kind == "triangle" else q.shapes[:-1]
    return q


TILT = np.radians(30)
MIRROR_LOCAL = 400.0  # the second mirror's own red (ka * Ia), over 255 on purpose
BACKGROUND_BLUE = 200.0
SECOND_MIRROR = ((10.0, 0.5, 4.0), (0, 0, 12), (0, 12, 0))  # x = 10 facing -x, z in -8..16


def _mirror_pair(p, first, second):
    """The first mirror, tilted 30 degrees before the camera, and the second, off to the side
    (out of view, and out of reach of the primary rays behind the camera)."""
    t1 = (8 * np.cos(TILT), 0, -8 * np.sin(TILT))
    p.quad(p.material(first), FOOT, t1, (0, 8, 0))
    p.quad(p.material(second), *SECOND_MIRROR)


def mirrors():
    """Every primary ray of the centre reflects off the first mirror onto the second (red
    ambient 400), whose reflection leaves to the background (blue 200): depth 0, 1 and 2 read
    as (0, 0), (200, 0) and (200, 50). Then a highlight seen only in the first mirror."""
    out = {}
    mirror = Material(mirror=(0.5, 0.5, 0.5))
    for depth in (0, 1, 2):
        p = Probe(depth=depth, background=(0, 0, BACKGROUND_BLUE), ambient=(MIRROR_LOCAL, 0, 0))
        # one far light: the second mirror's green is kd * I / d^2 (~160, the ambient aside)
        p.lights.append(((-40.0, 0.5, 3.2), (0, 160 * 2500, 0)))
        _mirror_pair(p, mirror, Material(ambient=(1, 0, 0), diffuse=(0, 1, 0),
                                         mirror=(0.5, 0.5, 0.5)))
        out[f"mirror-depth-{depth}"] = p
    p = Probe(depth=1)  # the second mirror lit to 400 in green by one far light: 200 seen
    _mirror_pair(p, mirror, Material(diffuse=(0, 1, 0)))
    p.lights.append(((-40.0, 0.5, 3.2), (0, 400 * 2500, 0)))
    out["mirror-lit-400"] = p
    p = Probe(depth=1)
    _mirror_pair(p, mirror, Material(specular=(0, 0.5, 0), phong=20))
    p.lights.append(((6.5, 0.5, 5.2), (0, 4800, 0)))
    out["mirror-highlight"] = p
    return out


def nearest():
    """Overlaps: a far sphere before a near triangle in the file, a far triangle before a near
    sphere, a mesh's far face before its near one, a mesh face and a triangle on the same
    vertices (the first in the file wins the tie), and a sphere behind the camera."""
    out = {}
    lamp = ((1, 0.5, 6), (9000, 9000, 9000))
    red, green = Material(ambient=(0.4, 0, 0), diffuse=(0.6, 0, 0)), \
        Material(ambient=(0, 0.4, 0), diffuse=(0, 0.6, 0))
    for name, far_kind in (("nearest-sphere-first", "sphere"), ("nearest-triangle-first", "quad")):
        p = Probe(ambient=(100, 100, 100))
        p.lights.append(lamp)
        r, g = p.material(red), p.material(green)
        if far_kind == "sphere":
            p.sphere(r, (0.0, 0.5, Z), 1.5)
            p.quad(g, (1.5, 0.5, 0.0), (1.2, 0, 0), (0, 1.2, 0))
        else:
            p.quad(r, (0.0, 0.5, Z), (1.5, 0, 0), (0, 1.5, 0))
            p.sphere(g, (1.5, 0.5, 0.0), 1.0)
        out[name] = p
    p = Probe(ambient=(0, 0, 0))
    p.lights.append(lamp)
    m = p.material(Material(diffuse=(0, 0.8, 0)))
    tilt = (1.5 * np.cos(np.radians(60)), 0, 1.5 * np.sin(np.radians(60)))
    far = [p.vertex(FOOT + np.array(s) * tilt + np.array((0, t, 0))) for s, t in
           ((-1, -1.5), (1, -1.5), (1, 1.5), (-1, 1.5))]
    near = [p.vertex((x, y, 0.0)) for x, y in ((0.3, -0.5), (2.3, -0.5), (2.3, 1.5), (0.3, 1.5))]
    p.shapes.append(("mesh", m, [(far[0], far[1], far[2]), (far[0], far[2], far[3]),
                                 (near[0], near[1], near[2]), (near[0], near[2], near[3])]))
    out["nearest-mesh-faces"] = p
    p = Probe(ambient=(100, 100, 100))
    r, g = p.material(red), p.material(green)
    a, b, c = (p.vertex(v) for v in ((-2, -1.5, Z), (4, -1.5, Z), (1, 3, Z)))
    p.shapes.append(("mesh", r, [(a, b, c)]))
    p.shapes.append(("triangle", g, (a, b, c)))
    out["nearest-tie-file-order"] = p
    p = Probe(ambient=(100, 100, 100))
    r, g = p.material(red), p.material(green)
    p.sphere(r, (1, 0.5, 9), 2.0)  # behind the camera
    _floor(p, g)
    out["nearest-behind-camera"] = p
    return out


def backfaces():
    """A quad wound clockwise as seen (its normal points away), ambient red, lit in green from
    the camera's side and in blue from behind; grey background."""
    p = Probe(background=(40, 40, 40), ambient=(100, 0, 0))
    m = p.material(Material(ambient=(0.5, 0, 0), diffuse=(0, 0.5, 0.5)))
    p.quad(m, FOOT, (0, 2.5, 0), (2.5, 0, 0))  # du x dv = -z: facing away
    p.lights = [((1, 0.5, 0.0), (0, 300, 0)), ((1, 0.5, Z - 2), (0, 0, 300))]
    return {"backface": p}


RAMPS = {
    "output-fractions": (10.25, 50.5, 100.75, 150.25, 200.5, 250.75, 253.5, 254.75),
    "output-over-255": (255.25, 256.5, 300.25, 383.75, 511.75, 600.5, 767.25, 1000.5),
}
RAMP_CAMERA = Camera(plane=(-0.5, 0.5, -0.125, 0.125), size=(64, 16))


RAMP_LIGHT = 1024.0  # the diffuse ramps' light, this far above the strips: d^2 varies < 2e-5


def output():
    """Eight strips per probe with ka * Ia = the listed values (binary fractions: exact), and one
    light that adds nothing. Column 8i+2..8i+5 reads strip i. The same values once more from
    kd * I / d^2 with a far light straight above (for a tracer whose ambient term is wrong)."""
    out = {}
    for name, values in RAMPS.items():
        p = Probe(camera=RAMP_CAMERA, ambient=(256, 256, 256))
        p.lights.append(((1, 0.5, 3), (0, 0, 0)))
        q = Probe(camera=RAMP_CAMERA)
        q.lights.append(((1, 0.5, Z + RAMP_LIGHT), (RAMP_LIGHT ** 2,) * 3))
        for i, v in enumerate(values):
            p.quad(p.material(Material(ambient=(v / 256,) * 3)), (-2.5 + i, 0.5, Z),
                   (0.5, 0, 0), (0, 1.5, 0))
            q.quad(q.material(Material(diffuse=(v,) * 3)), (-2.5 + i, 0.5, Z), (0.5, 0, 0),
                   (0, 1.5, 0))
        out[name] = p
        out[name + "-diffuse"] = q
    return out


def inputs():
    """A probe with every kind of tag, for the input-side rewrites (inputs.check_inputs)."""
    p = shadows()["shadows-two-lights"]
    kind, m, faces = "mesh", 1, [s[2] for s in p.shapes if s[0] == "triangle"]
    p.shapes = [(kind, m, faces)] + [s for s in p.shapes if s[0] == "sphere"]
    return {"inputs-every-tag": p}


FAR = np.array((1.1e5, -0.7e5, 0.9e5))  # float32 steps there: 8e-3, eight epsilons


FAR_PROBES = ("diffuse-sphere-r2", "nearest-sphere-first", "reflection-offset")
UNLIT_PROBES = ("camera-markers-origin", "reflection-offset")


def _moved(probe):
    return Probe(**{**probe.__dict__, "origin": tuple(np.asarray(probe.origin) - FAR)})


def precision():
    """Probes with spheres (float's sphere test suffers most) moved FAR from the origin (their
    images near it come from their own families), and two without lights, near and far: float
    moves silhouettes there, a missing shadow offset changes nothing without shadow rays."""
    near = {**camera(), **diffuse(), **nearest(), **offsets()}
    out = {f"{name}-far": _moved(near[name]) for name in FAR_PROBES}
    for name in UNLIT_PROBES:
        unlit = Probe(**{**near[name].__dict__, "lights": [], "ambient": (0, 0, 0),
                         "background": (0, 0, 160)})  # black silhouettes on blue
        out[f"{name}-unlit"] = unlit
        out[f"{name}-unlit-far"] = _moved(unlit)
    return out
