"""Stage 4, benchmarks: methods and scenes in, CSV tables and PNG charts out.

``methods`` runs each method (native, ceng2mi, stock Mitsuba) as a child process (``worker``);
``speed`` times every method on given scenes, ``stability`` sweeps generated scenes
(``scenes``) until a method breaks, ``scaling`` times triangle and pixel counts; ``charts``
draws, ``tables`` holds the shared progress and CSV helpers; ``kernel`` times the render
kernel alone; ``command`` is ``ceng2mi bench``.
"""
