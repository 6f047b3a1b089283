"""Gradescope: the grading of ``ceng2mi grade`` as a Gradescope autograder.

``ceng2mi autograder`` (``command``): scenes and grading settings in, an autograder zip out, in
Gradescope's layout (``setup.sh`` and ``run_autograder`` at its root, the scenes, ceng2mi's images
of them and ceng2mi itself in ``/autograder/source``). In Gradescope's container, for every
submission (``grader``): ``/autograder/submission`` in, built and run on each scene as grade
does, isolated as the container allows (``isolation``), and ``/autograder/results/results.json``
out (``results``: what each test says, decided apart from running anything).
"""
