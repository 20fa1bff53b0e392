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

HERE = os.path.dirname(os.path.abspath(__file__))
# the modules that define compiled functions (add a module here when it gets one)
JIT_MODULES = ("_jitcache.py", "kernel.py", "plants.py", "attacks.py", "batch.py")


def refresh():
    digest = hashlib.sha256()
    for name in JIT_MODULES:
        with open(os.path.join(HERE, name), "rb") as fh:
            digest.update(fh.read())
    stamp = digest.hexdigest()
    cache = os.path.join(HERE, "__pycache__")
    stamp_file = os.path.join(cache, "rmfac-jit-sources.sha256")
    try:
        with open(stamp_file) as fh:
            if fh.read().strip() == stamp:
                return
    except OSError:
        pass
    try:
        for path in glob.glob(os.path.join(cache, "*.nb[ic]")):
            os.unlink(path)
        os.makedirs(cache, exist_ok=True)
        with open(stamp_file, "w") as fh:
            fh.write(stamp)
    except OSError:  # read-only install: numba then caches elsewhere or not at all
        pass
