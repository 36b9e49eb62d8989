"""Where the toolkit keeps what it makes once: the cache root ($CCGP_CACHE, else
~/.cache/ccgp_torch: the MotionBenchMaker problems, numba's compiled functions), and numba's
folder in it, keyed by the package's sources.

numba's own cache (`cache=True`, in __pycache__ beside each file) is checked against the
defining file alone, while a compiled function carries the code of every function it calls. So
after an edit or a `git pull` that changes, say, arm_collision.py but not compiled_walk.py, the
cached walk would keep the old clearance, silently. Keyed by every source file's size and
modification time, a changed package compiles afresh (seconds, once) and an unchanged one loads
its cache. Set NUMBA_CACHE_DIR to choose the folder yourself; folders of other versions are
removed after a week unused.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

STALE_AFTER_S = 7 * 24 * 3600


def cache_root() -> Path:
    return Path(os.environ.get("CCGP_CACHE", Path.home() / ".cache" / "ccgp_torch"))


def use_keyed_numba_cache(package: Path = Path(__file__).parent) -> None:
    """Point numba's cache at <cache root>/numba/<key of the package's sources> (module
    docstring), unless NUMBA_CACHE_DIR is set; before any compiled function is defined."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    key = hashlib.blake2b(digest_size=8)
    for path in sorted(package.rglob("*.py")):
        stat = path.stat()
        key.update(f"{path.relative_to(package)}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    root = cache_root() / "numba"
    folder = root / key.hexdigest()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # in use: not stale
        for other in root.iterdir():
            if other != folder and time.time() - other.stat().st_mtime > STALE_AFTER_S:
                shutil.rmtree(other, ignore_errors=True)
    except OSError:  # a read-only home: numba's default (__pycache__) then
        return
    os.environ["NUMBA_CACHE_DIR"] = str(folder)  # numba reads it when imported
    if "numba" in sys.modules:  # imported already: its config holds the folder
        sys.modules["numba"].config.CACHE_DIR = str(folder)
