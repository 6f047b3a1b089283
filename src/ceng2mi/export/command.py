"""``ceng2mi export``: the scene as a Mitsuba 3 XML file, meshes as PLY files beside it.

Two flavours (docs/export.md):
- exact (default): our plugins (``ceng2mi_plugins``); renders byte for byte like the ``.txt``;
- ``--physical``: stock Mitsuba plugins only (``physical.py``), an approximation any Mitsuba
  installation renders.

The XML comes from Mitsuba's own ``mi.parser`` (``xml_writer.py``). The output is written into a
temporary folder beside its destination and moved into place only once complete: a broken scene
or a failed export leaves no file and does not touch what the user had.
"""

import os
import shutil
import sys
import tempfile
from pathlib import Path

from ..scene.errors import UserError

MESH_FOLDER = "meshes"


def add_arguments(parser):
    parser.add_argument("input", help="scene file (.txt, the homework format)")
    parser.add_argument("-o", "--output", required=True, metavar="DIR/scene.xml",
                        help="XML file to write; meshes go to DIR/meshes/")
    parser.add_argument("--physical", action="store_true",
                        help="stock Mitsuba plugins only (an approximation, see docs/export.md)")
    parser.add_argument("--spp", type=int, default=None,
                        help="samples per pixel of the physical flavour (default 64)")
    parser.add_argument("--light-factor", type=float, default=None, metavar="K",
                        help="physical flavour: point lights x K, diffuse and glossy reflectance"
                             " / K (default 1000: indirect light nearly off, as the homework; "
                             "1: a plausible physical scene)")


def _set_variant(variant=None):
    """The variant ceng2mi renders with (libLLVM checked, plugins registered). The written XML
    does not depend on it, and export renders nothing, so without a usable libLLVM it runs on
    scalar_rgb instead of failing."""
    from ..render.engine import DEFAULT_VARIANT, set_variant

    if variant is not None:
        set_variant(variant)
        return variant
    try:
        set_variant(DEFAULT_VARIANT)
        return DEFAULT_VARIANT
    except UserError:
        set_variant("scalar_rgb")
        return "scalar_rgb"


def exact_dict(scene):
    """(scene dict with our plugins, mesh_children, object_node): the render translator's dict
    (recentred on the camera like every render), with its shared BSDF objects written back as
    ``ceng2mi_material`` dicts."""
    from ..render import translate

    d = translate.scene_dict(scene)
    # Robust (watertight) Embree, as every render has it (render.engine.ROBUST_FROM_FACES)
    from ..render.engine import ROBUST_FROM_FACES

    if scene.face_count >= ROBUST_FROM_FACES:
        d["embree_use_robust_intersections"] = True

    def material_key(material_id):
        return f"material_{material_id}"

    def object_node(obj, key):
        material_id = getattr(obj, "material_id", None)
        if material_id is None:
            raise ValueError(f"cannot write the object at '{key}' ({type(obj).__name__})")
        if key == material_key(material_id):  # the definition, at the top level
            return translate.material_dict(scene.materials[material_id])
        return {"type": "ref", "id": material_key(material_id)}

    def mesh_children(mesh, key):
        return {"bsdf": {"type": "ref", "id": material_key(mesh.bsdf().material_id)}}

    return d, mesh_children, object_node


def build(scene, physical=False, spp=None, light_factor=None):
    """(scene dict, mesh_children, object_node, warnings) for the chosen flavour."""
    if physical:
        from . import physical as phys
        d, warnings, mesh_children = phys.physical_dict(
            scene, spp=spp if spp is not None else phys.DEFAULT_SPP, light_factor=light_factor)
        return d, mesh_children, None, warnings
    d, mesh_children, object_node = exact_dict(scene)
    from ..render.engine import wants_precise

    # precise mode (double-precision hit points) as the .txt renders: from the geometry file
    d["integrator"]["precise"] = wants_precise(scene)
    return d, mesh_children, object_node, []


def _new_folder(parent, prefix):
    tmp = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700; the result should look like mkdir's
    return tmp


def write_output(output, write_into):
    """Run ``write_into(xml_path)`` in a temporary folder, then move its files into place.

    If the output folder does not exist yet, the whole temporary folder is renamed to it (one
    atomic step). Otherwise each written file replaces its destination by ``os.replace``, the XML
    last, so a reader never sees an XML file naming meshes that are not there yet.
    """
    output = Path(output)
    folder = output.parent if str(output.parent) else Path(".")
    if folder.exists() and not folder.is_dir():
        raise UserError(f"cannot write {output}: {folder} is not a folder")
    if output.is_dir():
        raise UserError(f"cannot write {output}: it is a folder (give DIR/scene.xml)")
    fresh = not folder.exists()
    try:
        if fresh:
            folder.parent.mkdir(parents=True, exist_ok=True)
            tmp = _new_folder(folder.parent, f".{folder.name}.")
        else:
            tmp = _new_folder(folder, f".{output.name}.")
    except OSError as e:
        raise UserError(f"cannot write {output}: {e.strerror or e}") from None
    try:
        written = write_into(tmp / output.name)
        if fresh:
            os.rename(tmp, folder)
        else:
            for path in written:
                rel = Path(path).relative_to(tmp)
                (folder / rel).parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, folder / rel)
            shutil.rmtree(tmp)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise UserError(f"cannot write {output}: {e.strerror or e}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [folder / Path(p).relative_to(tmp) for p in written]


def export_file(input_path, output, physical=False, spp=None, light_factor=None, warn=None,
                variant=None):
    """Parse ``input_path`` and write its export to ``output``; returns the files written.

    ``warn(line)`` receives each warning (parser warnings first), already prefixed with the file.
    ``variant``: the Mitsuba variant to build the dict in (default: ceng2mi's, else scalar_rgb).
    Raises SceneError for a broken scene before anything is created.
    """
    from ..scene.parser import parse_file

    warn = warn or (lambda line: print(line, file=sys.stderr))
    scene = parse_file(input_path)
    for w in scene.warnings:
        warn(f"{input_path}: {w}")
    variant = _set_variant(variant)
    d, mesh_children, object_node, warnings = build(scene, physical, spp, light_factor)
    for w in warnings:
        warn(f"{input_path}: warning: {w}")

    from . import xml_writer
    stem = Path(output).stem
    geometry_file = f"{MESH_FOLDER}/{stem}_geometry.ply"
    if not physical:
        d["integrator"]["geometry"] = geometry_file

    def write_into(xml_path):
        first = []
        if not physical:  # the edge decisions' and precise mode's double geometry
            from ceng2mi_plugins.geometry import write_file
            from ..render.translate import watertight_geometry

            (xml_path.parent / MESH_FOLDER).mkdir(parents=True, exist_ok=True)
            write_file(xml_path.parent / geometry_file, watertight_geometry(scene))
            first.append(xml_path.parent / geometry_file)
        return first + xml_writer.write_scene(d, xml_path, mesh_folder=MESH_FOLDER,
                                              mesh_prefix=f"{stem}_",
                                              mesh_children=mesh_children,
                                              object_node=object_node, variant=variant)

    return write_output(output, write_into)


def run(args):
    if args.spp is not None and args.spp < 1:
        raise UserError("--spp must be at least 1")
    if args.spp is not None and not args.physical:
        raise UserError("--spp applies to --physical only (the exact flavour uses 1 ray per pixel)")
    if args.light_factor is not None and not args.physical:
        raise UserError("--light-factor applies to --physical only")
    if args.light_factor is not None and not args.light_factor > 0:
        raise UserError("--light-factor must be positive")
    files = export_file(args.input, args.output, physical=args.physical, spp=args.spp,
                        light_factor=args.light_factor)
    meshes = len(files) - 1
    print(f"wrote {files[-1]}" + (f" and {meshes} PLY mesh(es) in {files[-1].parent / MESH_FOLDER}"
                                  if meshes else ""))
    return 0
