"""``ceng2mi_material``: a homework material as a parameter-only Mitsuba BSDF.

The integrator reads the parameters (``ambient``, ``diffuse``, ``specular``, ``phong``,
``mirror``, colours in 0..1) and shades with RULES.md itself; as a BSDF it is black, so no other
integrator mistakes it for a physical material. ``material_id`` (the file's material index) keeps
materials apart: Mitsuba merges identical BSDF dicts, the id makes each one distinct and lets the
integrator find its row in the material table.
"""

import drjit as dr
import mitsuba as mi

VARIANT = mi.variant()


def _rgb(props, name):
    value = props.get(name, [0.0, 0.0, 0.0])
    value = tuple(float(c) for c in value)
    if len(value) != 3:
        raise ValueError(f"ceng2mi_material: '{name}' needs 3 values")
    return value


class HomeworkMaterial(mi.BSDF):
    def __init__(self, props):
        super().__init__(props)
        if "material_id" not in props:
            raise ValueError("ceng2mi_material: 'material_id' is required")
        self.material_id = int(props.get("material_id"))
        self.ambient = _rgb(props, "ambient")
        self.diffuse = _rgb(props, "diffuse")
        self.specular = _rgb(props, "specular")
        self.phong = float(props.get("phong", 1.0))
        self.mirror = _rgb(props, "mirror")
        self.m_components = [mi.BSDFFlags.Empty]
        self.m_flags = mi.BSDFFlags.Empty

    def sample(self, ctx, si, sample1, sample2, active=True):
        # Initialised values: a vcall over every BSDF alive (a path tracer's, with a ceng2mi
        # scene still held) calls this one too, and an empty struct there is an error.
        return dr.zeros(mi.BSDFSample3f), mi.Color3f(0.0)

    def eval(self, ctx, si, wo, active=True):
        return mi.Color3f(0.0)

    def pdf(self, ctx, si, wo, active=True):
        return mi.Float(0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        return mi.Color3f(0.0), mi.Float(0.0)

    def traverse(self, callback):
        pass

    def to_string(self):
        return (f"HomeworkMaterial[id={self.material_id}, ambient={self.ambient}, "
                f"diffuse={self.diffuse}, specular={self.specular}, phong={self.phong}, "
                f"mirror={self.mirror}]")


mi.register_bsdf("ceng2mi_material", lambda props: HomeworkMaterial(props))
