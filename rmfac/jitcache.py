"""Keep numba's on-disk cache of rmfac consistent.

numba invalidates a cached function only when *its own* source file changes,
not when a compiled function it calls (in another module) does. At import,
this module hashes the sources of the modules with compiled code and, when the hash differs from the
one recorded beside the cache, removes rmfac's cached machine code so that it
is compiled afresh (and cached again) on first use.
"""
import glob
import hashlib
import os

__all__ = ["JIT_MODULES", "refresh", "cold"]

HERE = os.path.dirname(os.path.abspath(__file__))
# the modules that define compiled functions (add a module here when it gets one)
JIT_MODULES = ("jitcache.py", "kernel.py", "model/plants.py", "model/attacks.py", "sim/batch.py")
# numba caches a module's machine code in the __pycache__ folder beside it
CACHES = sorted({os.path.join(HERE, os.path.dirname(name), "__pycache__") for name in JIT_MODULES})
CACHE = os.path.join(HERE, "__pycache__")
STAMP_FILE = os.path.join(CACHE, "rmfac-jit-sources.sha256")
BATCH_CACHE = os.path.join(HERE, "sim", "__pycache__")


def _stamp():
    digest = hashlib.sha256()
    for name in JIT_MODULES:
        with open(os.path.join(HERE, name), "rb") as fh:
            digest.update(fh.read())
    return digest.hexdigest()


def _recorded():
    try:
        with open(STAMP_FILE) as fh:
            return fh.read().strip()
    except OSError:
        return None


def cold():
    """Whether the compiled code will be compiled afresh on first use (no cached machine code for these
    sources), so that a command can say why its first run takes a minute or two. When numba caches
    elsewhere (NUMBA_CACHE_DIR), only an empty cache is known to be cold (stale entries are not)."""
    elsewhere = os.environ.get("NUMBA_CACHE_DIR")
    if elsewhere:
        return not glob.glob(os.path.join(glob.escape(elsewhere), "**", "batch.*.nbi"), recursive=True)
    return _recorded() != _stamp() or not glob.glob(os.path.join(BATCH_CACHE, "batch.*.nbi"))


def refresh():
    stamp = _stamp()
    if _recorded() == stamp:
        return
    try:
        for cache in CACHES:
            for path in glob.glob(os.path.join(cache, "*.nb[ic]")):
                os.unlink(path)
        os.makedirs(CACHE, exist_ok=True)
        with open(STAMP_FILE, "w") as fh:
            fh.write(stamp)
    except OSError:  # read-only install: numba then caches elsewhere or not at all
        pass
