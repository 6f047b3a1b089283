"""The probe suite (``scenes/probes/``): its scenes and each mistake's signature on them.

    python -m ceng2mi.diagnose.probes [--native-root DIR] [--threads N]

prints how many pixels each mistake changes on each probe, the rank of the signature matrix and
the time the suite took (the integrator's mistakes only, unless ``--native-root`` names the
source tree the native variants are built in).
"""

import argparse
import time
from pathlib import Path

import numpy as np

from .. import REPO
from .catalogue import CATALOGUE
from .variants import VariantRenderer

PROBES_DIR = REPO / "scenes" / "probes"


def probe_scenes(folder=PROBES_DIR):
    """The probe scenes, in name order."""
    return sorted(Path(folder).glob("*.txt"))


def rendering_ids(native=True):
    """The catalogue's ids that change pixels (the input-side ones are found by rewriting a
    scene); without ``native`` only the integrator's."""
    engines = ("integrator", "native") if native else ("integrator",)
    return [m.id for m in CATALOGUE.values() if m.engine in engines]


def signatures(renderers, mistakes):
    """{id: [signed difference (H, W, 3) int16 per probe]} against each probe's correct image."""
    result = {}
    for m in mistakes:
        result[m] = [r.render(frozenset({m})).astype(np.int16) - r.render().astype(np.int16)
                     for r in renderers]
    return result


def signature_matrix(sigs):
    """Rows: mistakes (in ``sigs``' order); columns: every channel of every probe's pixels."""
    return np.array([np.concatenate([d.ravel() for d in diffs]) for diffs in sigs.values()],
                    dtype=np.float64)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m ceng2mi.diagnose.probes",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--native-root", help="the source tree to build native variants in")
    parser.add_argument("--threads", type=int)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    renderers = [VariantRenderer(p, native_root=args.native_root, threads=args.threads)
                 for p in probe_scenes()]
    mistakes = rendering_ids(native=args.native_root is not None)
    sigs = signatures(renderers, mistakes)
    seconds = time.perf_counter() - t0
    names = [r.scene_path.stem for r in renderers]
    print(f"{'changed pixels':32s}" + "".join(f"{n[:10]:>11s}" for n in names))
    for m, diffs in sigs.items():
        print(f"{m:32s}" + "".join(f"{int((d != 0).any(axis=2).sum()):11d}" for d in diffs))
    rank = np.linalg.matrix_rank(signature_matrix(sigs))
    print(f"signature matrix rank {rank} of {len(mistakes)} mistakes; "
          f"{len(mistakes) + 1} images of {len(renderers)} probes in {seconds:.2f} s")


if __name__ == "__main__":
    main()
