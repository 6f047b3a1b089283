"""Mitsuba 3 plugins for the CENG ray-tracing homework scenes (package ``ceng2mi_plugins``).

Importing the package registers the plugins for the Mitsuba variant that is set at that moment::

    import mitsuba as mi
    mi.set_variant('llvm_ad_rgb')      # or scalar_rgb, cuda_ad_rgb
    import ceng2mi_plugins             # registers the plugins below
    scene = mi.load_file('scene.xml', parallel=False)  # or mi.load_dict(...)

(``parallel=False``: shapes loaded in parallel join the scene in the order their loads finish,
and Embree's pick between two triangles at exactly one t follows that order.)

Python plugin classes are bound to the variant they were defined under, so after switching
variants call ``ceng2mi_plugins.register()`` again (it re-creates and re-registers them).

Plugins (each registered at the end of its module):
- ``ceng2mi_camera`` (sensor): the homework camera, exact pixel-centre rays, non-square pixels.
- ``ceng2mi_material`` (BSDF): parameters only (ambient, diffuse, specular, phong, mirror) and a
  stable ``material_id``; the integrator shades, the BSDF itself is black.
- ``ceng2mi_whitted`` (integrator): RULES.md's Blinn-Phong + shadows + mirrors.
"""

import importlib

_MODULES = ("bsdf", "sensor", "integrator")
_registered_variant = None


def register():
    """Register the plugins for the current Mitsuba variant (again after a variant change)."""
    global _registered_variant
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("ceng2mi_plugins: set a Mitsuba variant (mi.set_variant) first")
    if variant == _registered_variant:
        return
    for name in _MODULES:
        module = importlib.import_module(f"{__name__}.{name}")
        if getattr(module, "VARIANT", None) != variant:
            importlib.reload(module)  # re-defines the classes for this variant and registers
    _registered_variant = variant


register()
