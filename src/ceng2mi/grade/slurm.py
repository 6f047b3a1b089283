"""``grade --slurm``: the grader's Dask workers as Slurm batch jobs (dask-jobqueue's SLURMCluster).

The scheduler runs in the grader; each worker is one ``sbatch`` job of one core holding one
single-threaded worker process, as the embedded cluster's. The jobs carry the gradebook's name
(``ceng2mi-grade-HASH``), so a grader started again on a gradebook first cancels the jobs a
killed one left (their workers would otherwise finish a job the new grader also submits).
Everything a job needs travels as a path: the gradebook, the submissions and the scenes must be
on a filesystem the compute nodes see, at the same path.
"""

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ..scene.errors import UserError

DEFAULT_WALLTIME = "02:00:00"
WORKER_MEMORY_EXTRA = 1 << 30  # the worker process itself, over a run's sandbox limit
# A worker whose grader is gone leaves (and ends its Slurm job) after this: long enough for a
# grader started again to cancel it first (at 30 s, one on a loaded machine left before that).
DEATH_TIMEOUT_S = 120


def add_arguments(parser):
    parser.add_argument("--slurm", action="store_true",
                        help="run the workers as Slurm jobs (sbatch; --workers of them, one "
                             "core each); GRADEBOOK and SUBMISSIONS must be on a filesystem "
                             "the compute nodes see")
    parser.add_argument("--slurm-partition", metavar="NAME", dest="slurm_partition",
                        help="the Slurm partition of the worker jobs (default: Slurm's)")
    parser.add_argument("--slurm-account", metavar="NAME", dest="slurm_account",
                        help="the Slurm account charged (default: yours)")
    parser.add_argument("--slurm-walltime", metavar="HH:MM:SS", dest="slurm_walltime",
                        default=DEFAULT_WALLTIME,
                        help="time limit of each worker job (default %(default)s); a lost "
                             "worker's jobs run again on another")


def check_usage(args):
    if not getattr(args, "slurm", False):
        return
    if args.scheduler:
        raise UserError("--slurm starts its own scheduler; --scheduler names an existing one")
    missing = [tool for tool in ("sbatch", "scancel") if not shutil.which(tool)]
    if missing:
        raise UserError(f"--slurm: {' and '.join(missing)} not found (install Slurm's client "
                        f"commands, Debian: slurm-client)")


def job_name(gradebook):
    """The worker jobs' name: the same for every grader of one gradebook folder."""
    digest = hashlib.sha1(str(Path(gradebook).resolve()).encode()).hexdigest()[:10]
    return f"ceng2mi-grade-{digest}"


def cancel_leftover_jobs(name):
    """Cancel this user's jobs of that name: the workers of a grader that was killed."""
    subprocess.run(["scancel", "--name", name, "--user", str(os.getuid())],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)


def start_cluster(args, memory_bytes):
    """A SLURMCluster of ``--workers`` jobs (default 2), its workers started by sbatch."""
    from dask_jobqueue import SLURMCluster

    name = job_name(args.output)
    cancel_leftover_jobs(name)
    logs = Path(args.output, "work", "slurm")
    logs.mkdir(parents=True, exist_ok=True)
    cluster = SLURMCluster(
        job_name=name, queue=args.slurm_partition, account=args.slurm_account,
        cores=1, processes=1, memory=f"{(memory_bytes + WORKER_MEMORY_EXTRA) >> 20}MiB",
        walltime=args.slurm_walltime, python=sys.executable,
        local_directory=tempfile.gettempdir(), log_directory=str(logs.resolve()),
        death_timeout=DEATH_TIMEOUT_S, scheduler_options={"dashboard_address": None},
        # Dask's memory monitor off: the sandbox limits the student's processes.
        worker_extra_args=["--memory-limit", "0", "--no-dashboard"])
    cluster.scale(args.workers or 2)
    return cluster
