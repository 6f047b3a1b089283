"""A real one-node Slurm on this machine for the tests: munged, slurmctld and slurmd (Debian's
slurm-wlm and munge, which `make test` installs), each started in the foreground with a
configuration, a generated munge key and its state in one scratch folder, and stopped again.

No cgroups: ProctrackType=proctrack/linuxproc tracks a job's processes by parentage and
TaskPlugin=task/none binds nothing, so it runs where the cgroup v2 controllers are not ours.
slurmd launches jobs as the submitting user and needs root for that.
"""

import os
import shutil
import signal
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

TOOLS = ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "scancel", "sinfo")

SLURM_CONF = """\
ClusterName=ceng2mitest
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={dir}/munge.socket
StateSaveLocation={dir}/state
SlurmdSpoolDir={dir}/spool
SlurmctldPidFile={dir}/slurmctld.pid
SlurmdPidFile={dir}/slurmd.pid
SlurmctldLogFile={dir}/slurmctld.log
SlurmdLogFile={dir}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
MpiDefault=none
ReturnToService=2
InactiveLimit=0
KillWait=5
MinJobAge=10
NodeName={host} CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN
PartitionName=grade Nodes=ALL Default=YES MaxTime=INFINITE State=UP
"""


def unavailable():
    """Why a Slurm cannot be started here (one line), or None."""
    missing = [t for t in TOOLS if not shutil.which(t)]
    if missing:
        return f"{', '.join(missing)} not installed (make slurm: scripts/ensure-slurm.sh)"
    if os.geteuid() != 0:
        return "slurmd launches jobs as their user and needs root"
    return None


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class SlurmNode:
    folder: Path
    procs: list

    @property
    def env(self):
        """The environment for sbatch, squeue, scancel and the grader."""
        return {**os.environ, "SLURM_CONF": str(self.folder / "slurm.conf")}

    def squeue(self, *args):
        out = subprocess.run(["squeue", "-h", *args], env=self.env, capture_output=True,
                             text=True, check=True)
        return out.stdout.splitlines()

    def jobs_named(self, name):
        """(job id, state) of the jobs of that name still known to slurmctld."""
        return [tuple(line.split()) for line in self.squeue("-n", name, "-o", "%i %T")]

    def wait_idle(self, timeout=60):
        deadline = time.monotonic() + timeout
        while self.squeue() and time.monotonic() < deadline:
            time.sleep(0.5)
        return not self.squeue()

    def log(self, name):
        return (self.folder / f"{name}.log").read_text(errors="replace")


def start(folder):
    """munged, slurmctld and slurmd, configured in ``folder``; returns the SlurmNode once
    sinfo says the node is idle."""
    folder = Path(folder)
    for sub in ("state", "spool"):
        (folder / sub).mkdir(parents=True)
    folder.chmod(0o711)  # munged: the socket's folder must be searchable by all
    subprocess.run(["mungekey", "--create", "--keyfile", str(folder / "munge.key")],
                   check=True, capture_output=True)
    host = socket.gethostname().split(".")[0]
    memory_mb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // (1 << 20) - 1024
    (folder / "slurm.conf").write_text(SLURM_CONF.format(
        host=host, dir=folder, ctld_port=_free_port(), slurmd_port=_free_port(),
        cpus=os.cpu_count() or 1, memory_mb=memory_mb))
    conf = str(folder / "slurm.conf")
    commands = [
        ["munged", "--foreground", "--force", f"--key-file={folder / 'munge.key'}",
         f"--socket={folder / 'munge.socket'}", f"--pid-file={folder / 'munged.pid'}",
         f"--log-file={folder / 'munged.log'}", f"--seed-file={folder / 'munged.seed'}"],
        ["slurmctld", "-D", "-i", "-f", conf],
        ["slurmd", "-D", "-f", conf],
    ]
    node = SlurmNode(folder, [])
    try:
        for argv in commands:
            with open(folder / f"{argv[0]}.stdout", "wb") as out:
                node.procs.append(subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                                   env=node.env, start_new_session=True))
            if argv[0] == "munged":
                _wait(lambda: (folder / "munge.socket").exists(), 30, "munged's socket")
        _wait(lambda: _node_state(node) == "idle", 60, "the Slurm node to be idle")
    except BaseException:
        stop(node)
        raise
    return node


def _node_state(node):
    for proc in node.procs:
        if proc.poll() is not None:
            raise RuntimeError(f"{proc.args[0]} exited ({proc.returncode}): "
                               + (node.folder / f"{proc.args[0]}.stdout").read_text()[-2000:])
    out = subprocess.run(["sinfo", "-h", "-o", "%T"], env=node.env, capture_output=True,
                         text=True)
    return out.stdout.strip()


def _wait(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.2)
    raise TimeoutError(f"timed out waiting for {what}")


def stop(node):
    """Cancel every job, wait for it to end, then stop slurmd, slurmctld and munged."""
    if node.procs and all(p.poll() is None for p in node.procs):
        subprocess.run(["scancel", "--full", "--user", str(os.getuid())], env=node.env,
                       capture_output=True)
        node.wait_idle(timeout=60)
    for proc in reversed(node.procs):
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def daemons_left(node):
    """Processes still running any of the node's daemons or job steps (should be none)."""
    conf = str(node.folder)
    left = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        text = b" ".join(argv).decode(errors="replace")
        if conf in text or (argv[0].endswith(b"slurmstepd")):
            left.append((int(entry), text))
    return left
