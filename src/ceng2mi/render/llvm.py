"""Which libLLVM Dr.Jit's LLVM backend would load, checked BEFORE Dr.Jit first uses it.

Dr.Jit loads ``DRJIT_LIBLLVM_PATH`` if set, else the newest ``libLLVM*.so*`` in the system
library folders. LLVM 14/15 (Debian 12's default) make Dr.Jit abort the whole process on the
first kernel (``LLVM ERROR: Cannot select ... fminimum``), so an llvm variant needs LLVM >= 17;
we refuse with one line saying what to do instead of letting the process abort.
"""

import os
import re

from ..scene.errors import UserError

MIN_VERSION = 17
SEARCH_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib/wsl/lib",
               "/usr/lib", "/usr/lib64", "/usr/local/lib")
FIX = ("install LLVM 17 or newer (Debian/Ubuntu: apt-get install libllvm19) or set "
       "DRJIT_LIBLLVM_PATH=/path/to/libLLVM.so; --variant scalar_rgb works without it")


def version_of(path):
    """LLVM major version from a library file name (following symlinks), or None."""
    for name in (os.path.basename(path), os.path.basename(os.path.realpath(path))):
        m = re.match(r"libLLVM-(\d+)", name) or re.match(r"libLLVM\.so\.(\d+)", name)
        if m:
            return int(m.group(1))
    return None


def find_libllvm():
    """(path, version) of the libLLVM Dr.Jit would load; (None, None) if there is none."""
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        return (env, version_of(env)) if os.path.exists(env) else (None, None)
    best = (None, None)
    for folder in SEARCH_DIRS:
        # a prefix test, not glob: glob's pattern match over /usr/lib's 1,300 names took 6 ms
        try:
            names = [n for n in os.listdir(folder) if n.startswith("libLLVM") and ".so" in n]
        except OSError:
            continue
        for path in (os.path.join(folder, n) for n in names):
            v = version_of(path)
            if v is not None and (best[1] is None or v > best[1]):
                best = (path, v)
    return best


def check_libllvm():
    """Raise UserError unless a usable libLLVM (>= 17) is there; returns (path, version)."""
    path, version = find_libllvm()
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if path is None:
        where = f"DRJIT_LIBLLVM_PATH={env} does not exist" if env else "no libLLVM found"
        raise UserError(f"the llvm variants need libLLVM >= {MIN_VERSION} ({where}): {FIX}")
    if version is not None and version < MIN_VERSION:
        raise UserError(f"the llvm variants need libLLVM >= {MIN_VERSION}, but Dr.Jit would "
                        f"load LLVM {version} ({path}): {FIX}")
    return path, version
