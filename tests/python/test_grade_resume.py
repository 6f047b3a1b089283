"""Nothing lost, nothing done twice: the grader killed mid-run and started again, and a Dask
worker killed mid-job, still give the gradebook of an uninterrupted run, each job run once."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

import grade_class
from grade_class import attempts, grade, grade_argv, gradebook_files


def _count(out, table):
    db_path = out / "results.sqlite"
    if not db_path.exists():
        return 0
    try:
        with sqlite3.connect(db_path, timeout=5) as db:
            return db.execute(f"SELECT count(*) FROM {table}").fetchone()[0]
    except sqlite3.OperationalError:
        return 0  # the schema is not there yet


def _wait_for(condition, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return
        time.sleep(0.1)
    pytest.fail(f"timed out waiting for {what}")


@pytest.mark.slow  # a class graded, killed and graded again (20-46 s)
def test_grader_killed_mid_run_resumes_to_the_same_gradebook(graded_class, ceng2mi_cmd,
                                                              tmp_path):
    _, _, reference, _ = graded_class
    submissions = grade_class.write_class(tmp_path / "submissions")
    scenes = grade_class.write_scenes(tmp_path / "scenes")
    out = tmp_path / "gradebook"
    argv = grade_argv(ceng2mi_cmd, submissions, scenes, out, "--workers", "2")
    # (TMPDIR: the killed workers' temporary folders stay in this test's folder, not in /tmp)
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ, TMPDIR=str(tmp_path)))
    try:
        _wait_for(lambda: _count(out, "runs") >= 3, 600, "three results in the database")
        family = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        # Its embedded cluster's workers go with it (each nanny watches its parent).
        psutil.wait_procs([p for p in family if "multiprocessing" in " ".join(_cmdline(p))],
                          timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed_at = _count(out, "runs") + _count(out, "builds")
    assert killed_at < 9 + 9 * 2, "the grader finished before it was killed"
    assert not (out / "index.html").exists()

    again = grade(ceng2mi_cmd, submissions, scenes, out, "--workers", "2")
    assert again.returncode == 0, again.stderr
    assert _count(out, "runs") == 18 and _count(out, "builds") == 9
    counts = attempts(out)
    assert len(counts) == 27 and set(counts.values()) == {1}, counts
    assert gradebook_files(out) == gradebook_files(reference)


def _cmdline(p):
    try:
        return p.cmdline()
    except psutil.Error:
        return []


def _slow_submission(folder):
    """A correct tracer that first sleeps 6 s: long enough to kill its worker mid-job."""
    src = folder / "slow"
    grade_class.copy_native_sources(src)
    (src / "Makefile").write_text(grade_class.wrapped_makefile(src, grade_class.SLOW_MAIN))


@pytest.fixture
def dask_cluster(tmp_path):
    """A real Dask cluster started as a course would: a scheduler and a worker command with
    two single-threaded worker processes under nannies (a killed worker is started again)."""
    dask = Path(sys.executable).parent / "dask"
    env = dict(os.environ, TMPDIR=str(tmp_path))  # (what a killed worker leaves stays here)
    info = tmp_path / "scheduler.json"
    started = [subprocess.Popen([str(dask), "scheduler", "--scheduler-file", str(info),
                                 "--port", "0", "--no-dashboard"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        _wait_for(info.exists, 60, "the scheduler")
        time.sleep(0.5)  # the file is written before it is complete on some versions
        started.append(subprocess.Popen(
            [str(dask), "worker", "--scheduler-file", str(info), "--nworkers", "2",
             "--nthreads", "1", "--no-dashboard", "--memory-limit", "0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        address = json.loads(info.read_text())["address"]
        yield address, started[1]
    finally:
        for p in reversed(started):
            family = psutil.Process(p.pid).children(recursive=True) if p.poll() is None else []
            p.terminate()
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
            for child in family:
                if child.is_running():
                    child.kill()


@pytest.mark.slow  # a class graded, killed and graded again (20-46 s)
def test_worker_killed_mid_job_has_its_job_run_again(dask_cluster, ceng2mi_cmd, tmp_path):
    address, worker_cmd = dask_cluster
    submissions = tmp_path / "submissions"
    _slow_submission(submissions)
    grade_class.write_submission(submissions, "correct", "sources", "")
    scenes = grade_class.write_scenes(tmp_path / "scenes")[:1]
    out = tmp_path / "gradebook"
    argv = grade_argv(ceng2mi_cmd, submissions, scenes, out, "--timeout", "60",
                      "--scheduler", address)
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victim = []

    def slow_job_running():
        # The worker processes are the worker command's children; the one running the slow
        # job has the slow tracer (inside its sandbox) among its descendants.
        for worker in psutil.Process(worker_cmd.pid).children():
            for p in worker.children(recursive=True):
                if any("slow" in arg and arg.endswith("Raytracer") for arg in _cmdline(p)):
                    victim.append(worker)
                    return True
        return False

    try:
        _wait_for(slow_job_running, 300, "the slow job to start")
        victim[0].kill()
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert "2 submissions, 2 built" in stdout
    with open(out / "grades.csv") as f:
        assert f.read().splitlines()[1:] == ["correct,1,1,100.0,built", "slow,1,1,100.0,built"]
    counts = attempts(out)
    assert counts == {"correct/build": 1, "correct/run-sphere": 1, "slow/build": 1,
                      "slow/run-sphere": 1}
