"""Stage 3c, diagnosis: a scene (or the probe suite) and a student's image in, the rules their
tracer breaks out (``ceng2mi diagnose``, issue 12).

The mistakes that explain the pixels that differ come from:

- ``catalogue``: the mistakes students make, each with its id, a sentence, the rule it breaks,
  the fix, and which engine renders it (``CATALOGUE``);
- ``probes``: the probe suite ``scenes/probes/`` and each mistake's signature on it;
- ``variants``: the scene rendered with any set of those mistakes (``VariantRenderer``), by the
  ``ceng2mi_whitted`` integrator's ``mistakes`` switch, or by a native variant
  ``build/mistakes/Raytracer-<ids>`` for what the integrator cannot express;
- ``search``: the smallest set of mistakes that explains the student's image.
"""
