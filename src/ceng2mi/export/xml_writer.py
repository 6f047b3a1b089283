"""A Mitsuba scene dict written as an XML scene file by Mitsuba's own ``mi.parser``.

``mi.parser.parse_dict`` + ``mi.parser.write_file`` (Mitsuba 3.9.1) write any dict of stock
plugins, but not every dict that ``mi.load_dict`` accepts. The three gaps, all handled here and
nowhere else:

1. **Instantiated objects.** A ``mi.Mesh`` (or any ``mi.Object``, e.g. a BSDF made once and
   shared by several shapes) in the dict stays an opaque object property in the parser state and
   ``write_file`` refuses it ("unsupported type"); the caller's ``object_node`` turns the other
   objects back into dicts. Each mesh is written as a PLY file (``mi.Mesh.write_ply``: float32
   positions and uint32 faces, bit for bit) and replaced by a ``ply`` shape node that points to
   it with a path relative to the XML file. The BSDF (and any emitter) an instantiated mesh
   carries cannot be turned back into a dict, so the caller gives them as dict entries
   (``mesh_children``).
2. **Python plugins.** ``parse_dict`` asks the plugin manager for each node's object type, and the
   manager does not know the types of plugins registered from Python (``mi.register_bsdf`` & co.):
   such nodes stay ``ObjectType.Unknown`` and ``write_file`` cannot pick their tag ("Cannot
   determine XML tag name"). The node's type is set on the parser state before writing: the plugin
   is instantiated once from its own (non-object) properties and the Mitsuba base class of the
   result gives the type; the name of the property that holds the node is the fallback.
3. **Float noise.** The writer prints every float with ``%.17g`` of its double value, so ``0.8``
   becomes ``0.80000000000000004`` (and a float32 ``0.8`` becomes ``0.80000001192092896``); there
   is no option for it, and a float passed as a string becomes a ``<string>`` property that the
   plugins refuse. The written file is therefore post-processed: every number in a numeric element
   (``float``, ``rgb``, ``point``, ``vector``, transforms) is replaced by the shortest decimal that
   parses back to the *same double* (Python's ``repr``), which is lossless by construction. Values
   passed as Python floats (doubles) thus read exactly as the scene file wrote them; values already
   rounded to float32 keep their float32 digits (e.g. ``0.800000011920929``).
"""

import math
import re
from pathlib import Path

import mitsuba as mi

# The object type a Python plugin instance has, by its Mitsuba base class. Order matters only
# where classes derive from each other (none of these do).
_BASE_TYPES = [
    ("BSDF", "BSDF"), ("Sensor", "Sensor"), ("Emitter", "Emitter"), ("Shape", "Shape"),
    ("Integrator", "Integrator"), ("Film", "Film"), ("Sampler", "Sampler"),
    ("Texture", "Texture"), ("Medium", "Medium"), ("PhaseFunction", "PhaseFunction"),
    ("ReconstructionFilter", "ReconstructionFilter"), ("Volume", "Volume"),
]
# Fallback: the object type implied by the property name that holds a node.
_NAME_TYPES = {
    "bsdf": "BSDF", "film": "Film", "rfilter": "ReconstructionFilter", "sampler": "Sampler",
    "emitter": "Emitter", "integrator": "Integrator", "sensor": "Sensor", "shape": "Shape",
}
# Elements whose attribute values are numbers (or lists of numbers) that %.17g wrote.
_NUMERIC_TAGS = ("float", "rgb", "point", "vector", "lookat", "matrix", "scale", "translate",
                 "rotate", "spectrum")
_ELEMENT = re.compile(r"<(%s)\b[^>]*>" % "|".join(_NUMERIC_TAGS))
_ATTRIBUTE = re.compile(r'(\s(?!name=)[a-z_]+=")([^"]*)(")')
_FLOAT = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def shortest_float(token):
    """The shortest decimal that parses to the same double as ``token`` (``"1"`` for 1.0)."""
    x = float(token)
    if x.is_integer() and abs(x) < 1e16:
        return "-0" if math.copysign(1.0, x) < 0 and x == 0 else str(int(x))
    return repr(x)


def shorten_floats(xml):
    """Rewrite the numbers of numeric elements in XML text written by ``mi.parser``."""
    def element(m):
        return _ATTRIBUTE.sub(
            lambda a: a.group(1) + _FLOAT.sub(lambda f: shortest_float(f.group(0)), a.group(2))
            + a.group(3), m.group(0))
    return _ELEMENT.sub(element, xml)


# A shape written without an id loads with an empty one; the edge decisions find each shape by
# its id (the dict key, which the writer prints only as ``name``).
_SHAPE = re.compile(r'<shape type="([^"]+)" name="([^"]+)"')


def shape_ids(xml):
    """Give every ``<shape>`` written without an id its name as id."""
    return _SHAPE.sub(lambda m: f'<shape type="{m.group(1)}" id="{m.group(2)}" name="{m.group(2)}"',
                      xml)


def _object_type_of(props, property_name):
    """The ObjectType of a node whose plugin the plugin manager does not know (Python plugins)."""
    probe = mi.Properties(props)
    for key in list(probe.keys()):
        if probe.type(key) in (mi.Properties.Type.ResolvedReference,
                               mi.Properties.Type.Reference, mi.Properties.Type.Object):
            del probe[key]
    try:
        obj = mi.PluginManager.instance().create_object(probe)
    except Exception:
        obj = None
    if obj is not None:
        for cls_name, type_name in _BASE_TYPES:
            cls = getattr(mi, cls_name, None)
            if cls is not None and isinstance(obj, cls):
                return getattr(mi.ObjectType, type_name)
    if property_name in _NAME_TYPES:
        return getattr(mi.ObjectType, _NAME_TYPES[property_name])
    raise ValueError(f"cannot tell the object type of plugin '{props.plugin_name()}'")


def _set_python_plugin_types(state):
    """Give every ObjectType.Unknown node of a parsed dict the type its plugin really has."""
    holder_name = {}  # node index -> name of the property that holds it
    for node in state.nodes:
        for key in node.props.keys():
            if node.props.type(key) == mi.Properties.Type.ResolvedReference:
                holder_name[node.props[key].index()] = key
    for index, node in enumerate(state.nodes):
        if node.type == mi.ObjectType.Unknown and node.props.plugin_name() not in ("scene", "ref"):
            node.type = _object_type_of(node.props, holder_name.get(index, ""))


def _replace_objects(d, write_mesh, object_node, path=()):
    """A copy of dict ``d`` where every mi.Mesh value becomes ``write_mesh(mesh, key path)`` and
    every other instantiated Mitsuba object ``object_node(obj, key)``."""
    out = {}
    for key, value in d.items():
        if isinstance(value, mi.Mesh):
            out[key] = write_mesh(value, path + (key,))
        elif isinstance(value, mi.Object):
            if object_node is None:
                raise ValueError(f"instantiated object at '{'/'.join(path + (key,))}' "
                                 "and no object_node to write it")
            out[key] = object_node(value, key)
        elif isinstance(value, dict):
            out[key] = _replace_objects(value, write_mesh, object_node, path + (key,))
        else:
            out[key] = value
    return out


def _meshes_reversed(d):
    """``d`` with its in-memory meshes in the reverse order, each other entry where it was.
    Mitsuba's XML loader (serial: render.engine loads so) adds a scene's meshes in the reverse
    of their order in the file, load_dict in the dict's: so the XML loads them in the dict's
    order, and Embree builds the same tree, whose answer on an exact tie (two triangles at one
    t) is then the same."""
    meshes = [key for key, value in d.items() if isinstance(value, mi.Mesh)]
    swap = dict(zip(meshes, reversed(meshes)))
    return {swap.get(key, key): d[swap.get(key, key)] for key in d}


def write_scene(scene_dict, xml_path, mesh_folder="meshes", mesh_prefix="", mesh_children=None,
                object_node=None, variant=None):
    """Write ``scene_dict`` as ``xml_path`` and its in-memory meshes as PLY files beside it.

    Meshes go to ``<xml folder>/<mesh_folder>/<mesh_prefix><key>.ply`` and the XML names them by
    that relative path, so the folder can be moved as a whole. ``mesh_children(mesh, key)`` returns
    the entries to add to the ``ply`` node of an in-memory mesh, e.g. ``{"bsdf": {"type": "ref",
    "id": ...}}`` (required when there are meshes). ``object_node(obj, key)`` gives the dict for
    any other instantiated object in the dict (e.g. a shared BSDF: its definition where it is
    first met, a ``ref`` elsewhere). Returns the list of files written (XML last). Not atomic by itself: the caller
    writes into a fresh folder (see ``export``).
    """
    xml_path = Path(xml_path)
    folder = xml_path.parent
    written = []

    def write_mesh(mesh, key_path):
        name = mesh_prefix + "_".join(key_path)
        rel = f"{mesh_folder}/{name}.ply"
        (folder / mesh_folder).mkdir(parents=True, exist_ok=True)
        mesh.write_ply(str(folder / rel))
        written.append(folder / rel)
        node = {"type": "ply", "filename": rel,
                # as in memory: flat triangles unless the mesh carries vertex normals
                "face_normals": not mesh.has_vertex_normals()}
        if mesh_children is None:
            raise ValueError(f"in-memory mesh '{name}' but no mesh_children to name its BSDF")
        node.update(mesh_children(mesh, key_path[-1]))
        return node

    plain = _replace_objects(_meshes_reversed(scene_dict), write_mesh, object_node)
    config = mi.parser.ParserConfig(variant or mi.variant())
    state = mi.parser.parse_dict(config, plain)
    _set_python_plugin_types(state)
    tmp = xml_path.with_name(f".{xml_path.name}.raw")
    try:
        mi.parser.write_file(state, str(tmp))
        text = shape_ids(shorten_floats(tmp.read_text()))
    finally:
        if tmp.exists():
            tmp.unlink()
    xml_path.write_text(text)
    written.append(xml_path)
    return written
