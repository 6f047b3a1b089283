"""``ceng2mi diagnose``: which rule of RULES.md a wrong tracer breaks (issue 12).

The stage takes a scene (or the probe suite, ``scenes/probes/``) and a student's image of it,
and gives the mistakes that explain the pixels that differ:

- ``catalogue``: the mistakes students make, each with its id, a sentence, the rule it breaks,
  the fix, and which engine renders it (``CATALOGUE``);
- ``variants``: the scene rendered with any set of those mistakes (``VariantRenderer``), by the
  ``ceng2mi_whitted`` integrator's ``mistakes`` switch, or by a native variant
  ``build/mistakes/Raytracer-<ids>`` for what the integrator cannot express;
- ``search``: the smallest set of mistakes that explains the student's image.
"""
