"""The catalogue of mistakes: what students of the course get wrong, one rule of RULES.md each.

Every id is shared by the two implementations of the mistake: the native tracer's switch
(native/mistakes.h; ``build/mistakes/Raytracer-<ids>``, every id) and, where Mitsuba can express it, the ``ceng2mi_whitted`` integrator's ``mistakes`` parameter. ``engine`` says which
one ``ceng2mi diagnose`` renders it with:

- ``integrator``: a switch of our integrator (milliseconds per variant, one kernel family);
- ``native``: only the native variant renders it (Mitsuba casts float32 rays with its own
  nearest-hit rule, so it cannot reproduce them);
- ``input``: the tracer misreads valid input; found by running the student's tracer on the
  scene rewritten (CRLF, no blank lines, ...), not by rendering.
"""

from dataclasses import dataclass

ENGINES = ("integrator", "native", "input")


@dataclass(frozen=True)
class Mistake:
    id: str
    summary: str  # one sentence a student understands: what their tracer does
    rule: str  # the RULES.md rule it breaks: "Section: quoted rule"
    fix: str
    kind: str  # output, shading, intersection, shadows, mirrors, camera, precision, input
    engine: str  # one of ENGINES


_MISTAKES = (
    Mistake("round-not-truncate",
            "Your tracer rounds each channel to the nearest integer; the references truncate.",
            "Output: \"Final value per channel: floor(min(max(c, 0), 255)) (truncation, not "
            "rounding: the references truncate).\"",
            "Convert with (unsigned char)std::min(c, 255.0) after clamping at 0, not round() "
            "or + 0.5.", "output", "integrator"),
    Mistake("no-clamp",
            "Values above 255 are not clamped, so they wrap around (300 becomes 44): bright "
            "highlights turn dark.",
            "Output: \"Final value per channel: floor(min(max(c, 0), 255))\".",
            "Clamp each channel to 0..255 before the cast to unsigned char.", "output",
            "integrator"),
    Mistake("clamp-per-light",
            "Each light's diffuse plus specular contribution is clamped to 255 before the "
            "lights are summed.",
            "Output: \"No clamping between bounces. Final value per channel: "
            "floor(min(max(c, 0), 255))\" (the colour is the unclamped sum over the lights).",
            "Sum the ambient and every light's term unclamped; clamp only the final pixel.",
            "shading", "integrator"),
    Mistake("clamp-per-bounce",
            "The colour a ray returns is clamped to 255 at every bounce, so a mirror reflects "
            "an over-bright surface as plain 255.",
            "Output: \"No clamping between bounces.\"",
            "Return unclamped colours from the recursive trace; clamp only the final pixel.",
            "shading", "integrator"),
    Mistake("specular-gated",
            "The specular term is added only where n.l > 0.",
            "Shading: \"The specular term is not gated by n.l > 0 (the references show it is "
            "not).\"",
            "Add ks * max(0, n.h)^phong whatever the sign of n.l.", "shading", "integrator"),
    Mistake("phong-reflection-vector",
            "The highlight is Phong's (r.v)^p with r = reflect(-l, n) instead of Blinn-Phong's "
            "half vector.",
            "Shading: \"ks * max(0, n.h)^phong ... h = normalize(l + wo)\".",
            "Use the half vector h = normalize(l + wo) and max(0, n.h)^phong.", "shading",
            "integrator"),
    Mistake("light-dir-unnormalized",
            "The light direction l = L - p is not normalised before n.l and the half vector.",
            "Shading: \"l = normalize(L.pos - p)\".",
            "Divide L - p by its length before using it in n.l and h.", "shading",
            "integrator"),
    Mistake("half-vector-unnormalized",
            "The half vector h = l + wo is not normalised.",
            "Shading: \"h = normalize(l + wo)\".",
            "Normalise l + wo before taking n.h.", "shading", "integrator"),
    Mistake("sphere-normal-unnormalized",
            "The sphere normal is p - c, not divided by the radius (only radius-1 spheres come "
            "out right).",
            "Normals: \"Sphere: n = (p - c) / radius.\"",
            "Divide p - c by the sphere's radius.", "shading", "integrator"),
    Mistake("inverse-distance",
            "Light falls off as I/d instead of I/d^2.",
            "Shading: \"(I_L / dist^2) * (...)\".",
            "Divide the intensity by the squared distance to the light.", "shading",
            "integrator"),
    Mistake("ambient-per-light",
            "The ambient term is added once per light (lit or in shadow), and not at all in a "
            "scene without lights.",
            "Shading: \"colour = ka * Ia + sum over point lights ...\" (ambient once, outside "
            "the sum).",
            "Add ka * Ia once per hit, before the loop over the lights.", "shading",
            "integrator"),
    Mistake("ambient-missing",
            "There is no ambient term: shadows are pure black.",
            "Shading: \"colour = ka * Ia + ...\".",
            "Start every hit's colour at ka * Ia (the #AmbientLight times the material's "
            "ambient reflectance).", "shading", "integrator"),
    Mistake("ambient-missing-in-reflections",
            "Reflected hits get no ambient term (primary hits do).",
            "Mirrors: \"The reflected hit is shaded with the same rules (ambient included) and "
            "may reflect again.\"",
            "Shade a reflected hit with the same function as a primary hit, ambient included.",
            "shading", "integrator"),
    Mistake("backface-culling",
            "Triangles are hit only from their front (counter-clockwise) side, by every ray "
            "(primary, shadow and reflected); a ray passes through their back.",
            "Normals: \"No flipping toward the viewer, no back-face culling.\"",
            "Accept a triangle hit whatever the sign of the determinant (reject only det == 0).",
            "intersection", "integrator"),
    Mistake("two-sided-lighting",
            "A triangle's normal is flipped toward the incoming ray, so back faces are lit as "
            "front faces.",
            "Normals: \"Triangle: n = normalize(cross(v2 - v1, v3 - v1)) with the vertices in "
            "file order (counter-clockwise = front). No flipping toward the viewer\".",
            "Keep the file-order normal; a light behind the face adds only the clamped "
            "max(0, ...) terms.", "shading", "integrator"),
    Mistake("nearest-not-taken",
            "The first object hit in file order wins, not the nearest one.",
            "Intersection: \"The nearest hit with t > 0 wins.\"",
            "Keep the smallest positive t over all objects.", "intersection", "native"),
    Mistake("hits-behind-origin",
            "Hits with t < 0 (behind the ray's origin) are accepted.",
            "Intersection: \"The nearest hit with t > 0 wins.\" and \"Sphere: the smallest "
            "positive root.\"",
            "Reject t <= 0; for a sphere take the larger root when the smaller is negative.",
            "intersection", "native"),
    Mistake("not-watertight",
            "The triangle test is plain Moller-Trumbore with a small-determinant rejection: "
            "background shows through cracks along shared edges.",
            "Intersection: \"Triangle: a watertight test with inclusive bounds ... no 'small "
            "determinant' rejection beyond an exactly parallel ray\".",
            "Use a watertight test (Woop, Benthin, Wald 2013) with inclusive bounds; reject "
            "only det == 0.", "intersection", "native"),
    Mistake("shadow-offset-normal",
            "The shadow ray starts at p + n*eps (along the normal) instead of p + l*eps.",
            "Shadows: \"The shadow ray starts at p + l*eps (offset along the direction to the "
            "light, not along the normal)\".",
            "Offset the shadow ray's origin along the direction to the light.", "shadows",
            "integrator"),
    Mistake("no-shadow-offset",
            "The shadow ray starts at p itself, so surfaces shadow themselves (acne).",
            "Shadows: \"The shadow ray starts at p + l*eps\".",
            "Start the shadow ray at p + l * #ShadowRayEpsilon.", "shadows", "native"),
    Mistake("shadow-beyond-light",
            "Objects behind the light also cast shadows (the shadow ray is not cut at the "
            "light).",
            "Shadows: \"The point is in shadow when any surface is hit at 0 < t < dist\".",
            "Count only hits closer than the light: t < |L - p|.", "shadows", "integrator"),
    Mistake("one-shadow-all-lights",
            "When the shadow ray to any one light is blocked, the point gets only the ambient "
            "term, even from the lights it sees.",
            "Shading: \"sum over point lights L that are not in shadow\" (each light is tested "
            "on its own).",
            "Skip just the blocked light (continue), do not return the ambient colour.",
            "shadows", "integrator"),
    Mistake("reflection-offset-normal",
            "The reflected ray starts at p + n*eps (along the normal) instead of p + r*eps.",
            "Mirrors: \"Reflected direction r = dir - 2*(dir.n)*n, origin p + r*eps\".",
            "Offset the reflected ray's origin along the reflected direction.", "mirrors",
            "integrator"),
    Mistake("no-pixel-half",
            "Rays go through the pixels' top-left corners, not their centres (no + 0.5).",
            "Camera: \"s = q + (i+0.5)*(r-l)/nx * u - (j+0.5)*(t-b)/ny * v ... through its "
            "centre.\"",
            "Add 0.5 to the column and the row index.", "camera", "integrator"),
    Mistake("image-flipped",
            "The image is upside down: row 0 is written as the bottom row.",
            "Camera: \"Row 0 of the output image is the top row.\" (j = 0 is the top, s = ... "
            "- (j+0.5)*(t-b)/ny * v)",
            "Write the row of j = 0 (the top of the near plane) first.", "camera",
            "integrator"),
    Mistake("image-mirrored",
            "The image is mirrored left to right: column 0 is the right column.",
            "Camera: \"Pixel column i (0 = left)\" and \"u = normalize(cross(up, w))\".",
            "Use u = cross(up, w) (not cross(w, up)) and i = 0 on the left.", "camera",
            "integrator"),
    Mistake("basis-unnormalized",
            "The camera's u = cross(up, w) is not normalised, so the image is zoomed when up "
            "is not a unit vector perpendicular to the gaze.",
            "Camera: \"u = normalize(cross(up, w)), v = cross(w, u). up need not be "
            "perpendicular to gaze\".",
            "Normalise cross(up, w) before using it.", "camera", "integrator"),
    Mistake("square-pixels",
            "The pixel height is taken as (r-l)/nx, as if pixels were square.",
            "Camera: \"pixels may be non-square ((r-l)/nx != (t-b)/ny)\".",
            "Step rows by (t-b)/ny and columns by (r-l)/nx.", "camera", "integrator"),
    Mistake("mirror-depth-off-by-one",
            "Mirrors reflect while k <= MaxRecursionDepth: one bounce too many.",
            "Mirrors: \"when the material's mirror reflectance km is not all zero and k < "
            "MaxRecursionDepth, add km * colour(reflected ray)\" (primary rays have k = 0).",
            "Reflect only while the bounce count is below #MaxRecursionDepth.", "mirrors",
            "integrator"),
    Mistake("reflection-miss-black",
            "A reflected ray that hits nothing adds black instead of the background colour.",
            "Mirrors: \"A reflected ray that hits nothing contributes the background colour.\"",
            "Return the #BackgroundColor for reflected misses too.", "mirrors", "integrator"),
    Mistake("float-precision",
            "The tracer computes in float instead of double (speckles, shadow acne, cracks).",
            "Shadows: \"The point is in shadow when any surface is hit at 0 < t < dist\" and "
            "Intersection: \"The nearest hit with t > 0 wins\" (the references evaluate both in "
            "double: float's rounding puts hit points inside their own surface).",
            "Use double for every vector and scalar of the tracer.", "precision", "native"),
    Mistake("crlf-unsupported",
            "Scene files with Windows (CRLF) line endings are misread.",
            "Input that is not a valid scene: \"CRLF line endings ... are all valid.\"",
            "Treat '\\r' as whitespace when reading.", "input", "input"),
    Mistake("needs-final-newline",
            "The last line is dropped when the file does not end with a newline.",
            "Input that is not a valid scene: \"a missing final newline [is] valid.\"",
            "Read the last line even when no newline follows it.", "input", "input"),
    Mistake("needs-blank-lines",
            "The reader needs the blank line between blocks.",
            "Input that is not a valid scene: \"blank lines are optional\".",
            "Start a new block at every line that begins with '#', blank line or not.",
            "input", "input"),
    Mistake("tags-in-order",
            "The reader expects the tags in the order of the sample files.",
            "Input that is not a valid scene: \"Tags may come in any order\".",
            "Dispatch on each tag as it comes; resolve references after the whole file.",
            "input", "input"),
    Mistake("tabs-unsupported",
            "Tabs between numbers are not read as separators.",
            "Input that is not a valid scene: \"tabs, repeated spaces ... are all valid.\"",
            "Split on any whitespace (operator>> does), not on ' ' alone.", "input", "input"),
    Mistake("ids-from-one",
            "An id is used as an array index, so the scene breaks when ids do not start at 1 or "
            "have gaps.",
            "Input that is not a valid scene: only \"a vertex or material index that does not "
            "exist, a duplicated id\" are errors (ids are names, not positions).",
            "Map each id to its object (e.g. std::map<int, Material>), never index by it.",
            "input", "input"),
    Mistake("singleton-required",
            "The reader fails or misreads the scene when an optional singleton tag is missing.",
            "Input that is not a valid scene: \"Singleton tags other than #Camera that are "
            "missing take these values ... background 0 0 0, recursion depth 0, shadow "
            "epsilon 1e-3, ambient light 0 0 0.\"",
            "Initialise those four values to the defaults before reading.", "input", "input"),
)

CATALOGUE = {m.id: m for m in _MISTAKES}  # in the team's table order


def ids(engine=None):
    """The catalogue's ids in order, all of them or those of one engine."""
    if engine is not None and engine not in ENGINES:
        raise ValueError(f"unknown engine '{engine}' (choose from {', '.join(ENGINES)})")
    return [m.id for m in _MISTAKES if engine is None or m.engine == engine]


def parse_ids(text):
    """'a,b' (or an iterable of ids) -> frozenset of catalogue ids; an unknown id is a
    ValueError naming it."""
    items = text.split(",") if isinstance(text, str) else list(text)
    found = frozenset(i.strip() for i in items if i.strip())
    unknown = sorted(found - CATALOGUE.keys())
    if unknown:
        raise ValueError(f"unknown mistake id(s): {', '.join(unknown)}")
    return found


def variant_name(mistakes):
    """The native build target's name for a set of ids: 'Raytracer-<id>[+<id>...]' sorted."""
    if not mistakes:
        raise ValueError("a variant needs at least one mistake")
    return "Raytracer-" + "+".join(sorted(mistakes))
