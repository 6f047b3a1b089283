"""Input-side mistakes: run the student's tracer on the same scene written differently.

Each rewrite is a valid spelling of the same scene that RULES.md allows ("Tags may come in any
order; blank lines are optional; CRLF line endings, tabs, repeated spaces and a missing final
newline are all valid"; ids are names, not indices; a defaulted singleton may be left out). A
rewrite is kept only when our parser reads it as the same scene. When the tracer's image of a
rewrite differs from its own image of the original, or it crashes or writes nothing, its reader
has the matching mistake.
"""

import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..scene.blocks import DEFAULTS
from ..scene.parser import parse_file, parse_text

PRIMITIVES = ("#Sphere", "#Triangle", "#Mesh")
# Blocks whose first line is an id; the primitives' second line names a material.
WITH_ID = ("#Material", "#PointLight") + PRIMITIVES
# The tags in the order of the assignment's sample files.
SAMPLE_ORDER = ("#BackgroundColor", "#MaxRecursionDepth", "#ShadowRayEpsilon", "#Camera",
                "#Material", "#AmbientLight", "#PointLight", "#VertexList") + PRIMITIVES
# Ids rewritten as 2*id + 5: neither starting at 1 nor dense.
RENUMBER = (2, 5)


@dataclass
class InputFinding:
    id: str
    rewrite: str  # what was changed in the scene ("CRLF line endings", ...)
    outcome: str  # what the tracer did ("crashed: ...", "1234 pixels differ", ...)


@dataclass
class Block:
    tag: str
    lines: list  # each a list of tokens


def read_blocks(path):
    """The scene as its tags, each with the token lines under it (blank lines dropped)."""
    return _blocks_of(Path(path).read_bytes().decode("utf-8", "replace"))


def _blocks_of(text):
    blocks = []
    for raw in text.split("\n"):
        tokens = raw.replace("\t", " ").replace("\r", " ").split()
        if not tokens:
            continue
        if tokens[0].startswith("#"):
            blocks.append(Block(tokens[0], [tokens[1:]] if tokens[1:] else []))
        elif blocks:
            blocks[-1].lines.append(tokens)
    return blocks


def write_blocks(blocks, *, newline="\n", sep=" ", blank_lines=1, final_newline=True):
    parts = [newline.join([b.tag] + [sep.join(line) for line in b.lines]) for b in blocks]
    text = (newline * (blank_lines + 1)).join(parts)
    return text + newline if final_newline else text


def _reordered(blocks):
    """The tag kinds in reverse order of first appearance, each kind's blocks in file order.
    The primitives keep their relative order (equally near hits go to the one first in the
    file), placed where the last kind was."""
    kinds = []
    for b in blocks:
        kind = "objects" if b.tag in PRIMITIVES else b.tag
        if kind not in kinds:
            kinds.append(kind)
    out = []
    for kind in reversed(kinds):
        out.extend(b for b in blocks if (b.tag in PRIMITIVES if kind == "objects" else b.tag == kind))
    return out


def _renumbered(blocks):
    a, c = RENUMBER

    def new(token):
        return str(a * int(token) + c)

    out = []
    for b in blocks:
        lines = [list(line) for line in b.lines]
        if b.tag in WITH_ID and lines:
            lines[0][0] = new(lines[0][0])
            if b.tag in PRIMITIVES and len(lines) > 1:
                lines[1][0] = new(lines[1][0])
        out.append(Block(b.tag, lines))
    return out


def _singleton_left_out(blocks, model):
    """Without the first singleton tag whose value is its default, or None if there is none."""
    for tag, (attribute, default, _) in DEFAULTS.items():
        value = getattr(model, attribute)
        same = (tuple(value) == tuple(default)) if isinstance(default, tuple) else value == default
        if same and any(b.tag == tag for b in blocks):
            return [b for b in blocks if b.tag != tag], tag
    return None, None


def sample_order(blocks):
    """The blocks in the order of the assignment's sample files (stable within a tag)."""
    return sorted(blocks, key=lambda b: SAMPLE_ORDER.index(b.tag)
                  if b.tag in SAMPLE_ORDER else len(SAMPLE_ORDER))


def canonical_text(path):
    """The scene as the sample files write it: their tag order, one blank line between tags,
    LF, spaces, a final newline. The same scene, except that equally near hits on a sphere
    and a triangle may go the other way (the primitives' file order across kinds changes)."""
    return write_blocks(sample_order(read_blocks(path)))


def student_image(tracer, scene_path):
    """(NativeRun, base): the tracer's run on the scene, or where that gives no image, on its
    canonical_text (a tracer that needs the sample files' layout still gets its images
    diagnosed); base is the text the input-side rewrites start from (None: the file)."""
    run = tracer(scene_path)
    if run.ok:
        return run, None
    text = canonical_text(scene_path)
    with tempfile.TemporaryDirectory(prefix="ceng2mi-inputs-") as folder:
        path = Path(folder) / "input.txt"
        path.write_bytes(text.encode())
        again = tracer(path)
    return (again, text) if again.ok else (run, None)


def rewrites(path, text=None):
    """[(mistake id, what was changed, text)] of the rewrites that mean the scene unchanged
    (of ``text`` when given, a spelling of the scene at ``path``)."""
    if text is None:
        blocks, model = read_blocks(path), parse_file(path)
    else:
        blocks, model = _blocks_of(text), parse_text(text, path=str(path))
    candidates = [
        ("crlf-unsupported", "CRLF line endings", write_blocks(blocks, newline="\r\n")),
        ("needs-final-newline", "no newline at the end of the file",
         write_blocks(blocks, final_newline=False)),
        ("needs-blank-lines", "no blank lines between the tags", write_blocks(blocks, blank_lines=0)),
        ("needs-blank-lines", "two blank lines between the tags",
         write_blocks(blocks, blank_lines=2)),
        ("tags-in-order", "the tags in another order", write_blocks(_reordered(blocks))),
        ("tabs-unsupported", "tabs between the numbers", write_blocks(blocks, sep="\t")),
        ("ids-from-one", f"ids renumbered as {RENUMBER[0]}*id+{RENUMBER[1]}",
         write_blocks(_renumbered(blocks))),
    ]
    left_out, tag = _singleton_left_out(blocks, model)
    if left_out is not None:
        candidates.append(("singleton-required", f"{tag} left out (its value is the default)",
                           write_blocks(left_out)))
    meaning = scene_meaning(model)
    return [(mid, what, text) for mid, what, text in candidates
            if scene_meaning(parse_text(text, path=str(path))) == meaning]


def scene_meaning(model):
    """What the scene renders: every value, in file order, with ids replaced by what they name
    (materials by their values). Two files with the same meaning render the same image."""
    materials = {mid: (m.ambient, m.diffuse, m.specular, m.phong, m.mirror)
                 for mid, m in model.materials.items()}
    c = model.camera
    return repr((
        (c.position, c.gaze, c.up, c.near_plane, c.near_distance, c.width, c.height),
        model.background, model.max_depth, model.shadow_epsilon, model.ambient,
        [(light.position, light.intensity) for light in model.lights],
        model.vertices.tolist(),
        [(materials[s.material], s.center, s.radius) for s in model.spheres],
        [(materials[t.material], t.vertices) for t in model.triangles],
        [(materials[m.material], m.faces.tolist()) for m in model.meshes],
        # The file order of the primitives across kinds decides equally near hits.
        [kind for _, kind in sorted([(s.line, "s") for s in model.spheres] +
                                    [(t.line, "t") for t in model.triangles] +
                                    [(m.line, "m") for m in model.meshes])],
    ))


def check_inputs(scene_path, tracer, baseline, base=None):
    """[InputFinding] for the rewrites of ``scene_path`` (or of its spelling ``base``) on
    which ``tracer`` (a callable: scene file -> native_runner.NativeRun) does not give
    ``baseline``, its image of the original (of ``base``)."""
    findings, named = [], set()
    with tempfile.TemporaryDirectory(prefix="ceng2mi-inputs-") as folder:
        for mistake, what, text in rewrites(scene_path, base):
            if mistake in named:
                continue
            path = Path(folder) / "input.txt"
            path.write_bytes(text.encode())
            run = tracer(path)
            outcome = _outcome(run, baseline)
            if outcome:
                findings.append(InputFinding(mistake, what, outcome))
                named.add(mistake)
    return findings


def _outcome(run, baseline):
    """None when the run gave the baseline image, else what went wrong."""
    if not run.ok:
        return run.failure
    image = run.image
    if baseline is None:
        return None
    if image.shape != baseline.shape:
        return (f"the image is {image.shape[1]} x {image.shape[0]}, "
                f"{baseline.shape[1]} x {baseline.shape[0]} for the original")
    differ = int((image != baseline).any(axis=2).sum())
    return f"{differ} pixels differ from its image of the original" if differ else None
