"""The per-user cache directory of the kernels (compiled Warp modules, the ``auto`` backend's
measured choice). It depends on nothing else in the package, so that a kernel dialect and the
backends can both use it without importing each other."""
from __future__ import annotations

import os
import tempfile


class CacheDirError(RuntimeError):
    """No writable directory for the cache; the message is one line for the user."""


def cache_dir() -> str:
    """A writable per-user directory for kernel caches and the ``auto`` choice: $SWG_CACHE_DIR, else
    $XDG_CACHE_HOME/swg or ~/.cache/swg when writable, else the system temporary directory."""
    candidates = [os.environ.get("SWG_CACHE_DIR"),
                  os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "swg"),
                  os.path.join(tempfile.gettempdir(), f"swg-{os.getuid()}")]
    for c in candidates:
        if not c:
            continue
        try:
            os.makedirs(c, exist_ok=True)
            probe = os.path.join(c, ".write-probe")
            with open(probe, "w"):
                pass
            os.remove(probe)
            return c
        except OSError:
            continue
    raise CacheDirError("no writable cache directory (set SWG_CACHE_DIR)")
