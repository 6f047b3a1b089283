"""xml_writer: the three gaps of mi.parser.parse_dict + write_file, and how they are closed."""

import random
import re

import numpy as np
import pytest


@pytest.fixture(scope="module")
def mi():
    from ceng2mi.render import set_variant

    return set_variant()


def _python_bsdf_dict():
    # ceng2mi_material is a Python plugin (registered by set_variant through ceng2mi_plugins)
    return {"type": "ceng2mi_material", "material_id": 3, "ambient": [0.1, 0.2, 0.3],
            "diffuse": [0.8, 0.5, 0.25], "specular": [0, 0, 0], "phong": 1.0,
            "mirror": [0, 0, 0]}


def _triangle_mesh(mi, bsdf=None):
    import drjit as dr

    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = bsdf
    mesh = mi.Mesh("tri", 3, 1, props)
    params = mi.traverse(mesh)
    params["vertex_positions"] = dr.ravel(mi.Point3f([0, 1, 0], [0, 0, 1], [0.1, 0.1, 0.1]))
    params["faces"] = mi.UInt32([0, 1, 2])
    params.update()
    return mesh


def test_mitsuba_parser_still_has_the_gaps_the_writer_closes(mi):
    """If a Mitsuba upgrade fixes these, xml_writer's workarounds can go."""
    config = mi.parser.ParserConfig(mi.variant())
    state = mi.parser.parse_dict(config, {"type": "scene", "m": _python_bsdf_dict()})
    assert state.nodes[1].type == mi.ObjectType.Unknown  # Python plugin: no object type
    with pytest.raises(RuntimeError, match="Cannot determine XML tag name"):
        mi.parser.write_string(state)
    state = mi.parser.parse_dict(config, {"type": "scene", "mesh": _triangle_mesh(mi)})
    with pytest.raises(RuntimeError):
        mi.parser.write_string(state)  # an in-memory object property
    state = mi.parser.parse_dict(config, {"type": "scene", "s": {"type": "sphere",
                                                                  "radius": 0.8}})
    assert '<float name="radius" value="0.80000000000000004"/>' in mi.parser.write_string(state)
    # and a float given as a string is a <string>, which the plugins refuse
    with pytest.raises(RuntimeError, match="wrong type"):
        mi.load_dict({"type": "sphere", "radius": "0.8"})


@pytest.mark.parametrize("written, shortest", [
    ("0.80000000000000004", "0.8"), ("0.80000001192092896", "0.800000011920929"),
    ("1", "1"), ("-3", "-3"), ("-0", "-0"), ("1.0000000000000001e-05", "1e-05"),
    ("255", "255"), ("2.0500000000000003", "2.0500000000000003"), ("1e+300", "1e+300")])
def test_shortest_float(written, shortest):
    from ceng2mi.export.xml_writer import shortest_float

    assert shortest_float(written) == shortest
    assert float(shortest) == float(written)


def test_shortest_float_is_lossless_for_any_double():
    from ceng2mi.export.xml_writer import shortest_float

    rng = random.Random(4)
    for _ in range(20000):
        x = rng.choice([rng.uniform(-1e3, 1e3), rng.gauss(0, 1) * 10 ** rng.randint(-30, 30),
                        float(np.float32(rng.uniform(-10, 10)))])
        assert float(shortest_float("%.17g" % x)) == x


def test_shorten_floats_rewrites_numeric_elements_only():
    from ceng2mi.export.xml_writer import shorten_floats

    xml = ('<float name="a" value="0.10000000000000001"/>\n'
           '<rgb name="b" value="0.80000000000000004 0.5 1"/>\n'
           '<vector name="c" x="-2.0500000000000003" y="1.0000000000000001e-05" z="0"/>\n'
           '<lookat origin="0, 0.10000000000000001, 5" target="0, 0, 4" up="0, 1, 0"/>\n'
           '<string name="filename" value="meshes/0.10000000000000001.ply"/>\n'
           '<integer name="width" value="$resx"/>\n')
    assert shorten_floats(xml) == (
        '<float name="a" value="0.1"/>\n'
        '<rgb name="b" value="0.8 0.5 1"/>\n'
        '<vector name="c" x="-2.0500000000000003" y="1e-05" z="0"/>\n'
        '<lookat origin="0, 0.1, 5" target="0, 0, 4" up="0, 1, 0"/>\n'
        '<string name="filename" value="meshes/0.10000000000000001.ply"/>\n'
        '<integer name="width" value="$resx"/>\n')


def test_write_scene_with_a_python_plugin_a_shared_object_and_a_mesh(mi, tmp_path):
    from ceng2mi.export.xml_writer import write_scene

    bsdf = mi.load_dict(_python_bsdf_dict())
    scene = {"type": "scene",
             "material_3": bsdf,  # instantiated once, shared below
             "ball": {"type": "sphere", "radius": 0.25, "bsdf": bsdf},
             "tri": _triangle_mesh(mi, bsdf)}

    def object_node(obj, key):
        return _python_bsdf_dict() if key == "material_3" else {"type": "ref", "id": "material_3"}

    files = write_scene(scene, tmp_path / "s.xml", mesh_prefix="s_", object_node=object_node,
                        mesh_children=lambda mesh, key: {"bsdf": {"type": "ref",
                                                                  "id": "material_3"}})
    assert [p.name for p in files] == ["s_tri.ply", "s.xml"]
    text = files[-1].read_text()
    assert re.search(r'<bsdf type="ceng2mi_material" id="material_3"', text)
    assert '<vector name="diffuse" x="0.8" y="0.5" z="0.25"/>' in text
    assert text.count('<ref name="bsdf" id="material_3"/>') == 2
    loaded = mi.load_file(str(files[-1]))
    assert len(loaded.shapes()) == 2
    assert {s.bsdf().material_id for s in loaded.shapes()} == {3}
    ply = next(s for s in loaded.shapes() if s.is_mesh())
    assert np.array_equal(np.array(mi.traverse(ply)["vertex_positions"]),
                          np.array(mi.traverse(scene["tri"])["vertex_positions"]))
