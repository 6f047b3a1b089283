"""The conformance check-up (issue 16): a tracer in, the rules it breaks out, each measured.

In: a callable that runs the student's tracer on a scene file (native_runner.NativeRun back).
Out: [Finding]: a ``rules.Rule``, a catalogue mistake id only where the measurement matches
one, the numbers measured, a sentence a student can act on, and the probe's pictures.

- ``scenes``: the scene model written as text, and the pixel geometry of a flat probe;
- ``families``: small probe scenes that isolate one rule each (generated here, not files);
- ``fits``: the measurements, one function per family;
- ``run``: runs every family in order (camera first), caches the result per tracer;
- ``explain``: one scene's differing pixels explained with what the check-up found.
"""
