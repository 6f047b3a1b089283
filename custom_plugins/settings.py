"""The integrator's parameters as Mitsuba passes them (ceng2mi_whitted's properties): 3-vectors,
the light table (``x y z r g b; ...``, every double kept by repr) and the mistake switches."""

import mitsuba as mi

from .formulas import LIGHTS_PER_WORD


def _vec(props, name, default=(0.0, 0.0, 0.0)):
    value = tuple(float(c) for c in props.get(name, list(default)))
    if len(value) != 3:
        raise ValueError(f"ceng2mi_whitted: '{name}' needs 3 values")
    return value


def parse_light_table(text):
    """'x y z r g b; ...' -> [((x, y, z), (r, g, b)), ...]"""
    lights = []
    for row in text.split(";"):
        if not row.strip():
            continue
        values = [float(t) for t in row.split()]
        if len(values) != 6:
            raise ValueError(f"ceng2mi_whitted: a light needs 6 numbers, got '{row.strip()}'")
        lights.append((tuple(values[:3]), tuple(values[3:])))
    return lights


def format_light_table(lights):
    """The inverse of parse_light_table; repr() keeps every double exactly."""
    return "; ".join(" ".join(repr(float(c)) for c in (*pos, *intensity))
                     for pos, intensity in lights)


def check_mistakes(ids):
    """A comma-separated string (or iterable) of mistake ids -> frozenset; an id that is not
    an integrator switch of the catalogue is a ValueError."""
    if isinstance(ids, str) and not ids.strip():
        return frozenset()  # (the default path needs no catalogue)
    from ceng2mi.diagnose.catalogue import CATALOGUE, parse_ids

    found = parse_ids(ids)
    native = sorted(m for m in found if CATALOGUE[m].engine != "integrator")
    if native:
        raise ValueError(f"ceng2mi_whitted: {', '.join(native)}: not an integrator switch "
                         "(only the native variants render it)")
    return found


def shadow_words(shadows):
    """_shade's per-light (blocked, matters) pairs as refine's UInt32 words."""
    import drjit as dr

    words = []
    for k in range(len(shadows) // 2):
        if k % LIGHTS_PER_WORD == 0:
            words.append(mi.UInt32(0))
        bit = k % LIGHTS_PER_WORD
        words[-1] |= dr.select(shadows[2 * k], mi.UInt32(1 << bit), 0) \
            | dr.select(shadows[2 * k + 1], mi.UInt32(1 << (LIGHTS_PER_WORD + bit)), 0)
    return words
