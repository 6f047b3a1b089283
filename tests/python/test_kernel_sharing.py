"""Compiled kernels are shared where the work is the same (issue 20: a cold cache compiles each
distinct kernel, 5-650 ms of LLVM apiece). Counted from Dr.Jit's kernel history: a launch that
is neither a cache hit in memory nor one on disk was compiled for it."""

import drjit as dr
import numpy as np
import pytest

from ceng2mi.diagnose.variants import VariantRenderer
from ceng2mi.render.engine import render_file
from render_helpers import REPO


@pytest.fixture
def kernel_history():
    """Dr.Jit's kernel history, recorded while the test runs: call it for the launches since
    the last call."""
    dr.kernel_history()  # (drops what came before)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    yield dr.kernel_history
    dr.set_flag(dr.JitFlag.KernelHistory, False)


def compiled(launches):
    """The generated kernels among ``launches`` that were compiled for them."""
    return [k for k in launches if k["type"] == dr.KernelType.JIT
            and not (k["cache_hit"] or k["cache_disk"])]


def test_every_set_of_mistakes_runs_one_kernel(kernel_history):
    renderer = VariantRenderer(REPO / "scenes" / "probes" / "shading.txt")
    first = renderer.render("ambient-missing")
    kernel_history()
    second = renderer.render("inverse-distance,specular-gated,image-mirrored")
    assert compiled(kernel_history()) == []
    assert (first != second).any()  # (the other switches did act)


def test_refine_traces_again_with_the_render_kernel(kernel_history):
    """The demo has mirrors and pixels whose decision moves, so refine traces some again: with
    the render's own trace kernel (the largest launch), not a second compile of it."""
    result = render_file(REPO / "scenes" / "demo.txt")
    pixels = result.image.shape[0] * result.image.shape[1]
    launches = [k for k in kernel_history() if k.get("operation_count")]
    render = max((k for k in launches if k["size"] == pixels), key=lambda k: k["operation_count"])
    again = [k for k in launches if k["hash"] == render["hash"] and k["size"] < pixels]
    assert again, "no re-trace ran: the demo no longer tests this"
    assert all(k["operation_count"] < render["operation_count"] for k in launches
               if k["size"] < pixels and k not in again)


def test_native_test_kernel_compiles_once_per_render(kernel_history):
    """Native's edge test (tables.Tables.test) is one kernel for primary, shadow and mirror
    rays: launched several times, compiled at most once."""
    render_file(REPO / "scenes" / "demo.txt")
    launches = [k for k in kernel_history() if k.get("operation_count")]
    by_ops = {}
    for k in launches:
        by_ops.setdefault(k["operation_count"], set()).add(k["hash"])
    # the decision kernels launched most often with one size of work each
    counts = np.bincount([k["operation_count"] for k in launches])
    busiest = int(np.argmax(counts[100:])) + 100  # (kernels of 100 ops or more)
    assert counts[busiest] >= 3 and len(by_ops[busiest]) == 1, (busiest, counts[busiest])


def test_a_scene_of_the_same_structure_runs_the_same_kernels(kernel_history, tmp_path):
    """Sizes enter kernels as inputs, not literals (the primitive count and the shape table,
    the image's size, how many rays each pass tests, the bounce limit, the hit's material by
    shape): the demo at another resolution and depth and with one more shape launches only
    kernels the demo launched. (Seven scenes rendered cold in one process once compiled 1,175
    of 3,441 ms of kernels that differed in such literals alone.)"""
    demo = REPO / "scenes" / "demo.txt"
    render_file(demo)
    first = {k["hash"] for k in kernel_history() if k["type"] == dr.KernelType.JIT}
    other = tmp_path / "demo-other.txt"
    text = demo.read_text().replace("640 480", "320 240")
    other.write_text(text.replace("#MaxRecursionDepth\n4", "#MaxRecursionDepth\n3")
                     + "\n#Triangle\n9\n1\n1 2 3\n")
    render_file(other)
    second = [k for k in kernel_history() if k["type"] == dr.KernelType.JIT]
    assert second and all(k["hash"] in first for k in second), \
        [(k["operation_count"], k["size"]) for k in second if k["hash"] not in first]


def test_each_kind_of_ray_is_tested_in_one_pass_whatever_the_depth(kernel_history, tmp_path):
    """Every bounce's boundary rays are gathered and tested together (edge_passes): native's
    edge test (tables.Tables.test) runs four times a render, for the nearest hits' own and
    other candidates, for the triangles across the edges of those passed in front (the demo
    has some), and for the shadow rays, at depth 1 as at the demo's depth 4 (where one pass
    per bounce and kind ran it 15 times)."""
    from ceng2mi.render.engine import load_scene, render_loaded

    demo = REPO / "scenes" / "demo.txt"
    shallow = tmp_path / "demo-depth1.txt"
    shallow.write_text(demo.read_text().replace("#MaxRecursionDepth\n4", "#MaxRecursionDepth\n1"))
    launches = {}
    for scene in (demo, shallow):
        mi_scene = load_scene(scene)[0]
        kernel_history()
        render_loaded(mi_scene)
        launches[scene] = [k["hash"] for k in kernel_history() if k["type"] == dr.KernelType.JIT]
    # the test kernel's hash, from the scene's own tables
    tables = mi_scene.integrator().watertight.tables
    o, d = tables.primary_rays(dr.arange(type(tables.corner), 2))
    tables.test(o, d, dr.zeros(type(tables.corner), 2), dr.full(dr.mask_t(tables.corner), True, 2))
    test = max((k for k in kernel_history() if k["type"] == dr.KernelType.JIT),
               key=lambda k: k["operation_count"])["hash"]
    assert launches[demo].count(test) == launches[shallow].count(test) == 4
