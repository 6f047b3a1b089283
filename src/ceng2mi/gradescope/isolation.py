"""How the student's code is isolated in Gradescope's container, and the sandbox that does it.

Gradescope runs ``run_autograder`` as root in a Docker container made for the one submission:
the container is the isolation from Gradescope and from other submissions. Inside it, the
student's code must still not touch ``/autograder/source`` (the expected images) or
``/autograder/results`` (its own score). Three ways, best first:

- ``bubblewrap``: grade's own sandbox (``grade.sandbox``), where bwrap can make its namespaces
  (Docker's default seccomp profile and missing CAP_SYS_ADMIN usually stop it);
- ``other-user``: no bwrap, so the student's ``make`` and ``Raytracer`` run as ``nobody`` (setpriv,
  no capabilities, no new privileges) with grade's limits and the kill of the process tree; the
  grader makes ``source``, ``results`` and the submission metadata unreadable to others first, as
  Gradescope's best practices say (``chmod o=``);
- ``limits-only``: not root and no bwrap: the limits and the tree kill, nothing more.
"""

import enum
import os
import shutil
from pathlib import Path

from ..grade.sandbox import NOBODY, Sandbox
from ..scene.errors import UserError


class Isolation(enum.Enum):
    BUBBLEWRAP = "bubblewrap"
    OTHER_USER = "other-user"
    LIMITS_ONLY = "limits-only"


def choose(wanted="auto"):
    """The isolation to use: ``wanted`` (an Isolation value) where it can run, else the best
    that can ("auto"). A named one that cannot run is an error, not a silent downgrade."""
    can = {Isolation.BUBBLEWRAP: _bwrap_problem() is None,
           Isolation.OTHER_USER: os.geteuid() == 0 and shutil.which("setpriv") is not None,
           Isolation.LIMITS_ONLY: True}
    if wanted != "auto":
        chosen = Isolation(wanted)
        if not can[chosen]:
            raise UserError(f"isolation {wanted!r} cannot run here"
                            + (f": {_bwrap_problem()}" if chosen is Isolation.BUBBLEWRAP else
                               ": it needs root and setpriv (util-linux)"))
        return chosen
    return next(i for i in Isolation if can[i])


def _bwrap_problem():
    try:
        Sandbox(enabled=True)
    except UserError as e:
        return str(e)
    return None


def make_sandbox(isolation, limits):
    if isolation is Isolation.BUBBLEWRAP:
        return Sandbox(limits, enabled=True)
    if isolation is Isolation.OTHER_USER:
        return OtherUserSandbox(limits)
    return Sandbox(limits, enabled=False)


def protect(root):
    """What the student's code (as another user) must neither read nor write: the autograder's
    source (the expected images), the results and Gradescope's submission metadata."""
    for name in ("source", "results", "submission_metadata.json"):
        path = Path(root) / name
        if path.exists():
            path.chmod(path.stat().st_mode & 0o770)


class OtherUserSandbox(Sandbox):
    """grade's sandbox without bubblewrap, each command run as ``nobody``: its scratch folder
    given to it, every capability dropped, and no way back up (no_new_privs)."""

    def __init__(self, limits):
        super().__init__(limits, enabled=False)
        self._setpriv = shutil.which("setpriv")

    def run(self, argv, workdir, **kwargs):
        workdir = Path(workdir).resolve()
        _give_tree(workdir, NOBODY)
        for parent in workdir.parents:  # the way in: mkdtemp's folders are 0700
            if parent.stat().st_uid == 0 and not parent.stat().st_mode & 0o001:
                parent.chmod(parent.stat().st_mode | 0o711)
        drop = [self._setpriv, f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups",
                "--inh-caps=-all", "--bounding-set=-all", "--no-new-privs", "--"]
        return super().run([*drop, *map(str, argv)], workdir, **kwargs)


def _give_tree(root, uid):
    """Give the scratch folder to the user (links are changed, never followed)."""
    os.lchown(root, uid, uid)
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            os.lchown(os.path.join(folder, name), uid, uid)
