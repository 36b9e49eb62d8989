"""numba's cache folder follows the package's sources (ccgp_torch/caches.py)."""

import os
import time

import numba

from ccgp_torch.caches import STALE_AFTER_S, use_keyed_numba_cache


def test_an_edited_source_gets_a_new_numba_folder_and_old_ones_go(tmp_path, monkeypatch):
    package, cache = tmp_path / "package", tmp_path / "cache"
    package.mkdir()
    (package / "walk.py").write_text("x = 1\n")
    monkeypatch.setenv("CCGP_CACHE", str(cache))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)

    def folder() -> str:
        monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
        use_keyed_numba_cache(package)
        assert os.environ["NUMBA_CACHE_DIR"] == numba.config.CACHE_DIR
        return os.environ["NUMBA_CACHE_DIR"]

    first = folder()
    assert folder() == first  # unchanged sources: the same folder
    (package / "walk.py").write_text("x = 22\n")  # another size and time
    second = folder()
    assert second != first and os.path.isdir(first)  # the old one stays a while
    old = time.time() - STALE_AFTER_S - 1
    os.utime(first, (old, old))
    folder()
    assert not os.path.exists(first)


def test_a_chosen_numba_folder_is_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    use_keyed_numba_cache(tmp_path)
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")
