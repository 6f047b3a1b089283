"""The term-by-term fit: which term of the colour is off, for mistakes nobody catalogued.

RULES.md's colour is a sum of terms: ka*Ia (ambient); per light, its diffuse and its specular
term; the mirror term (km times the reflected colour); the background where a primary ray misses.
Each term is rendered on its own by the normal pipeline with the scene changed (the ambient
term: kd = ks = km = 0; light i's diffuse: only light i, ka = ks = km = 0; ...), all unclamped.
Per object, the student's pixels that no clamp touched are then fitted by least squares as a
weighted sum of those terms: a correct tracer gives every weight 1, a missing ambient gives the
ambient weight 0, a light whose diffuse is halved gives it 0.5.
"""

import copy
from dataclasses import dataclass

import numpy as np

WEIGHT_TOLERANCE = 0.1  # |weight - 1| above this is reported
MIN_TERM_SHARE = 0.05  # a term must carry this share of the object's colour to be fitted
MIN_OBJECT_PIXELS = 20
SIGMAS = 4  # a weight is off when it is this many standard errors from 1
# ... and when that moves the object's pixels by this many 8-bit steps on average: nearly
# proportional terms trade small weights (the correct tracer on the shading probe: a constant
# ambient of 6 fitted 1.20 on the floor beside its diffuse terms, 1.2 steps).
MIN_EFFECT = 3.0


@dataclass
class TermNote:
    object: str  # "sphere 1", "mesh 2", "the triangles of material 3", "every object"
    term: str  # "ambient", "light 1 diffuse", "light 1 specular", "mirror"
    weight: float

    @property
    def text(self):
        # a sentence a student can act on, not a weight listing (issue 16)
        if self.weight < 0.05:  # (small negative weights are the fit's noise around 0)
            return f"on {self.object} your image has no {self.term} term"
        return (f"on {self.object} your {self.term} term is {self.weight:.2f} times what "
                "RULES.md gives")

    def to_json(self):
        return {"object": self.object, "term": self.term, "weight": self.weight,
                "text": self.text}


def render_terms(scene_path, model=None, threads=None):
    """({term name: (H, W, 3) float64}, (H, W) int object map, [object names]).

    Object k (1-based in the map, 0 = nothing hit) is a sphere, a mesh, or the triangles of
    one material."""
    from ..render import render_file
    from ..scene.parser import parse_file

    model = model or parse_file(scene_path)

    def render(changed):
        return render_file(scene_path, model=changed, threads=threads).image.astype(np.float64)

    def materials(keep):
        out = copy.deepcopy(model)
        zero = (0.0, 0.0, 0.0)
        for m in out.materials.values():
            for name in ("ambient", "diffuse", "specular", "mirror"):
                if name not in keep:
                    setattr(m, name, zero)
        out.background = zero
        return out

    terms = {}
    terms["ambient"] = render(materials({"ambient"}))
    for i, light in enumerate(model.lights):
        for kind in ("diffuse", "specular"):
            changed = materials({kind})
            changed.lights = [light]
            terms[f"light {light.id} {kind}"] = render(changed)
    no_background = copy.deepcopy(model)
    no_background.background = (0.0, 0.0, 0.0)
    full0 = render(no_background)
    terms["mirror"] = full0 - sum(terms.values())
    terms["background"] = render(model) - full0
    object_map, names = _object_map(model, render)
    return terms, object_map, names


def _object_map(model, render):
    """Each object drawn in its own ambient 'colour' k (with Ia = 1): the pixel is its number."""
    from ..scene.model import Material

    changed = copy.deepcopy(model)
    changed.materials, names = {}, []
    changed.ambient, changed.background, changed.lights = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), []
    changed.max_depth = 0

    def new_material(name):
        names.append(name)
        k = len(names)
        changed.materials[k] = Material(k, (float(k), 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, 1.0,
                                        (0.0,) * 3)
        return k

    for s in changed.spheres:
        s.material = new_material(f"sphere {s.id}")
    for m in changed.meshes:
        m.material = new_material(f"mesh {m.id}")
    by_material = {}
    for t in changed.triangles:
        if t.material not in by_material:
            by_material[t.material] = new_material(f"the triangles of material {t.material}")
        t.material = by_material[t.material]
    object_map = np.rint(render(changed)[:, :, 0]).astype(np.int64)
    return object_map, names


def fit_terms(scene_path, student, *, explained=None, threads=None):
    """[TermNote] for the terms whose fitted weight is off, over the student's unclamped pixels
    (``explained``: an HxW mask of pixels a catalogued mistake already explains, left out)."""
    terms, object_map, names = render_terms(scene_path, threads=threads)
    student = np.asarray(student, dtype=np.float64)
    if student.shape != object_map.shape + (3,):
        return []
    # A truncated value v stands for a colour in [v, v + 1); 0 and 255 may be clamps.
    usable = ((student > 0) & (student < 255)).all(axis=2)
    if explained is not None:
        usable &= ~explained
    notes = []
    for k, name in enumerate(names, 1):
        where = usable & (object_map == k)
        if where.sum() < MIN_OBJECT_PIXELS:
            continue
        notes.extend(_fit_object(name, terms, student, where))
    return _merge(notes, len(names))


def _fit_object(name, terms, student, where):
    columns, labels = [], []
    total = sum(np.abs(t[where]).sum() for t in terms.values())
    for label, image in terms.items():
        values = image[where].ravel()
        if total and np.abs(values).sum() >= MIN_TERM_SHARE * total:
            columns.append(values)
            labels.append(label)
    if not columns:
        return []
    a = np.stack(columns, axis=1)
    b = student[where].ravel() + 0.5
    weights, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
    if rank < len(labels):
        return []  # terms proportional to each other here: their weights are not separable
    # Standard errors: terms that are nearly proportional over the object (a constant ambient
    # and a slowly varying diffuse on a floor) trade weight freely; only a deviation well
    # beyond its error is reported. The residual is at least the truncation's (variance 1/12).
    residual = b - a @ weights
    variance = max(float(residual @ residual) / max(1, len(b) - len(labels)), 1 / 12)
    errors = np.sqrt(variance * np.diag(np.linalg.inv(a.T @ a)))
    size = {label: float(np.abs(column).mean()) for label, column in zip(labels, columns)}
    return [TermNote(name, label, float(w)) for label, w, e in zip(labels, weights, errors)
            if abs(w - 1) > max(WEIGHT_TOLERANCE, SIGMAS * e)
            and abs(w - 1) * size[label] >= MIN_EFFECT]


def _merge(notes, objects):
    """One note per term when every object shows it alike."""
    by_term = {}
    for n in notes:
        by_term.setdefault(n.term, []).append(n)
    out = []
    for term, group in by_term.items():
        weights = [n.weight for n in group]
        if objects > 1 and len(group) == objects and max(weights) - min(weights) < 0.1:
            out.append(TermNote("every object", term, float(np.mean(weights))))
        else:
            out.extend(group)
    return out
