"""Where numba keeps the compiled kernels: a folder named by the sources they are built from.

numba's cache checks only the file of the function it compiled. A kernel that calls a
function of another module (the compiled loop calls the separation monitor's kernel, the
law step calls controllers/kernels.py) keeps the callee it was compiled with when only
the callee's file changes: after an edit, a checkout or an upgrade it would run old code
without a word. So the cache lives in a folder named by a hash of every source file of
``controllers/`` and ``harness/sim/``: any change there starts a fresh cache (one compile,
some 30 s of CPU), and nothing stale is ever loaded.

The folder is ``NUMBA_CACHE_DIR`` if set, else this package's ``__pycache__`` (or, where
that is not writable, ``~/.cache/deconfliction-harness``), then ``numba-<hash>``. It is
chosen before numba compiles anything of ours: numba reads ``NUMBA_CACHE_DIR`` when it is
imported and picks a function's cache folder when the function is defined. Other numba
code in the same process caches there too.
"""

import hashlib
import os
import sys
from pathlib import Path

_SIM = Path(__file__).resolve().parent
_CONTROLLERS = _SIM.parent.parent / "controllers"
ENV_VAR = "NUMBA_CACHE_DIR"
_ORIGINAL = "DECONFLICTION_HARNESS_NUMBA_CACHE_PARENT"  # the user's own NUMBA_CACHE_DIR, kept for worker processes


def sources_digest() -> str:
    """A hash of every source the kernels are built from (names and contents)."""
    digest = hashlib.sha256()
    for folder in (_CONTROLLERS, _SIM):
        for path in sorted(folder.rglob("*.py")):
            digest.update(f"{folder.name}/{path.relative_to(folder).as_posix()}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_dir() -> Path:
    chosen = os.environ.get(_ORIGINAL, os.environ.get(ENV_VAR, ""))
    if chosen:
        parent = Path(chosen)
    elif os.access(_SIM / "__pycache__", os.W_OK) or (not (_SIM / "__pycache__").exists() and os.access(_SIM, os.W_OK)):
        parent = _SIM / "__pycache__"
    else:
        parent = Path.home() / ".cache" / "deconfliction-harness"
    return parent / f"numba-{sources_digest()}"


def configure():
    """Point numba's cache at :func:`cache_dir` (before our kernels are defined)."""
    if _ORIGINAL not in os.environ:
        os.environ[_ORIGINAL] = os.environ.get(ENV_VAR, "")
    folder = str(cache_dir())
    os.environ[ENV_VAR] = folder  # for numba imported from now on, and for worker processes
    numba = sys.modules.get("numba")
    if numba is not None:  # imported already: its config was read, set it there too
        numba.config.CACHE_DIR = folder
