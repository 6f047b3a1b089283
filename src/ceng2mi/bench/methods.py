"""The methods ``ceng2mi bench`` times, each run in its own child process.

A child process per run gives every method the same footing: the wall time is what a user
waits for (start-up, parsing and kernel compilation included), the peak memory is the child's
own (VmHWM, which the worker and the native tracer report; ``ru_maxrss`` from ``os.wait4`` only
as a fallback, as Linux counts the parent's size into it), and a cold kernel cache is just a
fresh ``DRJIT_CACHE_DIR``.
The Python methods run ``python -m ceng2mi.bench.worker``, which reports the render's own
timings (kernel, compile) as JSON lines.
"""

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import REPO
from ..imageio import read_ppm, to_8bit
from ..scene.errors import UserError



@dataclass
class ChildRun:
    returncode: int
    wall_s: float
    peak_mem_mb: float
    stdout: str
    stderr: str
    timed_out: bool = False


def run_child(cmd, env=None, cwd=None, timeout_s=None):
    """Run ``cmd`` to completion; its wall time and its own peak resident memory."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen([str(c) for c in cmd], stdin=subprocess.DEVNULL, stdout=out,
                                stderr=err, env=env, cwd=cwd)
        killed = threading.Event()

        def kill():
            killed.set()
            proc.kill()

        timer = threading.Timer(timeout_s, kill) if timeout_s else None
        if timer:
            timer.start()
        try:
            # wait4, not wait: its rusage is this child's alone (RUSAGE_CHILDREN would add up
            # every child this process ever had).
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            if timer:
                timer.cancel()
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return ChildRun(proc.returncode, wall, usage.ru_maxrss / 1024.0,  # KiB on Linux
                        out.read().decode(errors="replace"), err.read().decode(errors="replace"),
                        killed.is_set())


@dataclass
class Sample:
    """One timed run of one method on one scene."""

    wall_s: float
    image: np.ndarray  # HxWx3 uint8, RULES.md's truncation applied
    kernel_s: float = None  # rendering proper (no start-up, parsing, compilation)
    compile_s: float = None  # kernel compilation (0 with a warm cache)
    peak_mem_mb: float = None


class MethodFailed(RuntimeError):
    pass


def _tail(text, lines=6):
    return "\n".join(text.strip().splitlines()[-lines:])


def _check(run, what):
    if run.timed_out:
        raise MethodFailed(f"{what}: timed out after {run.wall_s:.0f} s")
    if run.returncode != 0:
        # The last line says why (an exception's message, the tracer's error line).
        raise MethodFailed(f"{what}: exit status {run.returncode}: {_tail(run.stderr, 1)}")


def _module_missing(name):
    # find_spec, not import: the parent stays free of Mitsuba (only the children load it).
    import importlib.util

    return None if importlib.util.find_spec(name) else f"{name} not built yet"


def python_env(cache_dir=None, like_cli=False):
    """The child's environment. ``like_cli``: what ``ceng2mi``'s own entry point sets up before
    it imports numpy (OpenBLAS on one thread, cli.main), so the worker starts like the command."""
    env = dict(os.environ)
    if like_cli:
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
    # The repo's sources first, so a checkout that is not installed still works.
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(REPO / "src"), env.get("PYTHONPATH", "")) if p)
    if cache_dir is not None:
        env["DRJIT_CACHE_DIR"] = str(cache_dir)
    return env


# ---- the methods ------------------------------------------------------------------------------

class Method:
    """``name`` and ``setting`` identify a row of results.csv. ``prepare`` runs once per scene,
    untimed (exports, a warm-up render); ``run`` is one timed run; ``run_batch`` renders many
    scenes in as few processes as the method allows (for the stability sweeps)."""

    name = "?"
    setting = ""

    @property
    def label(self):
        return f"{self.name} ({self.setting})" if self.setting else self.name

    def missing(self):
        """Why this method cannot run here (None when it can)."""
        return None

    def prepare(self, scene, work):
        pass

    def run(self, scene, work):
        raise NotImplementedError

    def run_batch(self, scenes, work):
        """[(Sample or None, error text or None)] per scene."""
        out = []
        for i, scene in enumerate(scenes):
            sub = Path(work) / f"s{i}"
            sub.mkdir(parents=True, exist_ok=True)
            try:
                self.prepare(scene, sub)
                out.append((self.run(scene, sub), None))
            except MethodFailed as e:
                out.append((None, str(e)))
        return out

    def finish(self, work):
        """Drop what ``prepare`` kept (caches)."""


_NATIVE_TIME = re.compile(r"\brender ([0-9.]+) s\b")
# Its own VmHWM (see bench_worker.peak_memory_mib for why not ru_maxrss).
_NATIVE_PEAK = re.compile(r"\bpeak ([0-9.]+) MiB\b")


class Native(Method):
    """The project's C++ tracer, double precision: the reference, and a method timed too."""

    name = "native"

    def __init__(self, exe=None, threads=None):
        self.exe = Path(exe or REPO / "Raytracer")
        self.threads = threads or os.cpu_count()
        self.setting = f"{self.threads} thread{'s' if self.threads != 1 else ''}"

    def missing(self):
        return None if self.exe.exists() else f"{self.exe} not built (run make)"

    def run(self, scene, work):
        out = (Path(work) / "native.ppm").resolve()  # (the tracer runs in ``work``)
        run = run_child([self.exe.resolve(), "-j", self.threads, "-o", out,
                         Path(scene).resolve()], cwd=work)
        _check(run, f"native tracer on {scene}")
        peak = _NATIVE_PEAK.search(run.stderr)
        return Sample(wall_s=run.wall_s, image=read_ppm(out),
                      peak_mem_mb=float(peak.group(1)) if peak else run.peak_mem_mb,
                      kernel_s=_native_render_time(run.stderr))


def _native_render_time(stderr):
    """The render time the tracer's summary line gives, where it gives one."""
    m = _NATIVE_TIME.search(stderr)
    if not m:
        return None
    return float(m.group(1))


class _Worker(Method):
    """A method that runs ``python -m ceng2mi.bench.worker``."""

    def _worker(self, args, scenes, work, env, timeout_s=None):
        out_dir = Path(work) / "worker"
        out_dir.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", "ceng2mi.bench.worker", *args, "--out", out_dir,
               *[str(Path(s).resolve()) for s in scenes]]
        run = run_child(cmd, env=env, cwd=work, timeout_s=timeout_s)
        _check(run, f"{self.label}")
        results = [json.loads(line) for line in run.stdout.splitlines()
                   if line.startswith("{")]
        if len(results) != len(scenes):
            raise MethodFailed(f"{self.label}: worker reported {len(results)} of "
                               f"{len(scenes)} scenes: {_tail(run.stderr)}")
        return run, results

    @staticmethod
    def _sample(result, wall_s, peak_mem_mb):
        image = to_8bit(np.load(result["image"]))
        os.unlink(result["image"])
        return Sample(wall_s=wall_s, image=image, kernel_s=result.get("kernel_s"),
                      compile_s=result.get("compile_s"),
                      peak_mem_mb=result.get("peak_mem_mb") or peak_mem_mb)

    def run(self, scene, work):
        run, (result,) = self._worker(self.args(), [scene], work, self.env(work))
        if result.get("error"):
            raise MethodFailed(f"{self.label}: {result['error']}")
        return self._sample(result, run.wall_s, run.peak_mem_mb)

    def run_batch(self, scenes, work):
        """All scenes in one process: the per-scene wall time is the worker's own."""
        self.prepare(scenes[0], work)
        try:
            run, results = self._worker(self.args(), scenes, work, self.env(work))
        except MethodFailed as e:
            return [(None, str(e))] * len(scenes)
        return [(None, r["error"]) if r.get("error")
                else (self._sample(r, r["wall_s"], run.peak_mem_mb), None) for r in results]


class Ceng2mi(_Worker):
    """ceng2mi's exact integrator. ``cache``: 'cold' renders with an empty kernel cache each
    time, 'warm' with the user's own cache (DRJIT_CACHE_DIR or ~/.drjit) after an untimed
    render of the same scene (so kernels compiled once serve every later bench and test)."""

    name = "ceng2mi"

    # render_file's precise mode: 'auto' (the default: double-precision hit points only where
    # exactness.check_float32_range says float32 is not enough), 'off' (float32 only, what the
    # stability sweeps measure the threshold on), 'on' (always).
    PRECISE_NAMES = {"auto": "", "off": "float32 only", "on": "precise"}

    def __init__(self, variant="llvm_ad_rgb", cache="warm", threads=None, precise="auto"):
        self.variant, self.cache, self.threads, self.precise = variant, cache, threads, precise
        jit = variant != "scalar_rgb"
        mode = self.PRECISE_NAMES[precise] if jit else ""
        self.short = ", ".join(p for p in (variant, mode) if p)
        self.setting = ", ".join(p for p in (variant, mode, f"{cache} cache" if jit else "")
                                 if p)

    def missing(self):
        return _module_missing("ceng2mi.render")

    def args(self):
        a = ["ceng2mi", "--variant", self.variant, "--precise", self.precise]
        if self.threads:
            a += ["--threads", str(self.threads)]
        return a

    def env(self, work):
        if self.cache == "warm":
            return python_env(like_cli=True)
        cold = Path(tempfile.mkdtemp(prefix="cold-cache-", dir=work))
        return python_env(cold, like_cli=True)

    def prepare(self, scene, work):
        if self.cache == "warm" and self.variant != "scalar_rgb":
            self._worker(self.args(), [scene], work, self.env(work))  # fills the cache

    def run(self, scene, work):
        try:
            return super().run(scene, work)
        finally:
            if self.cache == "cold":
                for d in Path(work).glob("cold-cache-*"):
                    shutil.rmtree(d, ignore_errors=True)


class StockMitsuba(_Worker):
    """The physical export (stock Mitsuba plugins only), rendered by ``mi.render`` at ``spp``
    samples per pixel: what a Mitsuba user gets from the scene without our integrator."""

    name = "mitsuba"

    def __init__(self, spp=1, variant="llvm_ad_rgb"):
        self.spp, self.variant = int(spp), variant
        self.setting = f"physical, {self.spp} spp"
        self._xml = {}
        self._cache = None

    def missing(self):
        return _module_missing("ceng2mi.export")

    def args(self):
        return ["mitsuba", "--variant", self.variant, "--spp", str(self.spp)]

    def env(self, work):
        return python_env(self._cache)

    def prepare(self, scene, work):
        """Export once per scene (untimed) and warm the kernel cache."""
        if self._cache is None:
            self._cache = Path(tempfile.mkdtemp(prefix="ceng2mi-bench-cache-"))
        key = str(scene)
        if key in self._xml and Path(self._xml[key]).exists():
            return
        xml = Path(tempfile.mkdtemp(prefix="physical-", dir=work)) / "scene.xml"
        run = run_child([sys.executable, "-m", "ceng2mi", "export", Path(scene).resolve(),
                         "-o", xml, "--physical"], env=python_env(), cwd=work)
        _check(run, f"ceng2mi export --physical {scene}")
        self._xml[key] = xml
        # Warm the kernel cache. Mitsuba's first two processes on a scene compile different
        # kernels (measured: the third is the first to hit the cache), so warm until a run
        # compiles next to nothing.
        for _ in range(3):
            _, (result,) = self._worker(self.args(), [xml], work, self.env(work))
            if result.get("error") or (result.get("compile_s") or 0.0) < 0.05:
                break

    def run(self, scene, work):
        run, (result,) = self._worker(self.args(), [self._xml[str(scene)]], work,
                                      self.env(work))
        if result.get("error"):
            raise MethodFailed(f"{self.label}: {result['error']}")
        return self._sample(result, run.wall_s, run.peak_mem_mb)

    # Each scene needs its own export first, so one process per scene.
    run_batch = Method.run_batch

    def finish(self, work):
        if self._cache is not None:
            shutil.rmtree(self._cache, ignore_errors=True)
            self._cache = None
        self._xml.clear()


# ---- error against the reference -------------------------------------------------------------

def error_stats(ref, image):
    """{'pixels_off_gt1', 'pct_off_gt1', 'max_diff', 'psnr_db', 'mae', 'rmse'} of ``image``
    against ``ref`` (HxWx3 uint8); an image of another size counts as every pixel wrong."""
    from ..compare.image_diff import diff_stats

    if ref.shape != image.shape:
        h, w = ref.shape[:2]
        return {"pixels_off_gt1": h * w, "pct_off_gt1": 100.0, "max_diff": 255,
                "psnr_db": 0.0, "mae": 255.0, "rmse": 255.0}
    d = diff_stats(ref, image)
    rmse = 0.0 if math.isinf(d.psnr_db) else 255.0 * 10.0 ** (-d.psnr_db / 20.0)
    return {"pixels_off_gt1": d.off_by_more, "pct_off_gt1": d.pct(d.off_by_more),
            "max_diff": d.max_diff, "psnr_db": d.psnr_db, "mae": d.mae, "rmse": rmse}


def parse_spp(text):
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"--spp: expected comma-separated integers, found '{text}'") from None


def select_methods(args):
    spp = parse_spp(args.spp)
    table = {
        "native": [Native(args.raytracer, args.threads)],
        "native-1": [Native(args.raytracer, 1)],
        "llvm-cold": [Ceng2mi("llvm_ad_rgb", "cold", args.threads)],
        "llvm-warm": [Ceng2mi("llvm_ad_rgb", "warm", args.threads)],
        "llvm-precise": [Ceng2mi("llvm_ad_rgb", "warm", args.threads, precise="on")],
        "llvm-float32": [Ceng2mi("llvm_ad_rgb", "warm", args.threads, precise="off")],
        "scalar": [Ceng2mi("scalar_rgb", "warm", args.threads)],
        "mitsuba": [StockMitsuba(n) for n in spp],
    }
    default = [n for n in table if n != "llvm-float32"]
    names = default if args.methods is None else [
        n.strip() for n in args.methods.split(",") if n.strip()]
    unknown = [n for n in names if n not in table]
    if unknown:
        raise UserError(f"--methods: unknown method '{unknown[0]}' (choose from "
                        f"{', '.join(table)})")
    return [m for n in names for m in table[n]]
