"""`ccgp mbm fetch` against a stand-in for the package index on loopback (no network): the
sdist's sha256 is checked, the Panda files and the problems are unpacked, problems listed."""

from __future__ import annotations

import functools
import hashlib
import io
import json
import tarfile
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

from ccgp_torch import mbm
from ccgp_torch.errors import ConfigError


def _tar(members: dict[str, bytes], mode: str) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode=mode) as archive:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
    return buffer.getvalue()


@pytest.fixture
def server(tmp_path):
    """An HTTP server on loopback serving tmp_path (a directory's index.html for its URL)."""
    handler = functools.partial(SimpleHTTPRequestHandler, directory=str(tmp_path))
    handler.log_message = lambda *args: None
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


def fake_index(tmp_path, url: str, corrupt: bool = False) -> str:
    """A PEP 691 JSON index under tmp_path/index holding a tiny vamp-planner sdist."""
    problems = _tar(
        {
            "problems/box_panda/scene0001.yaml": b"world: {collision_objects: []}\n",
            "problems/box_panda/request0001.yaml": b"start_state: {}\n",
            "problems/box_panda/request0002.yaml": b"start_state: {}\n",  # no scene: skipped
        },
        "w:bz2",
    )
    root = f"vamp_planner-{mbm.VERSION}/"
    sdist = _tar(
        {
            root + "resources/panda/panda_spherized.urdf": b"<robot/>",
            root + "resources/panda/panda.srdf": b"<robot/>",
            root + "resources/panda/problems.tar.bz2": problems,
            root + "LICENSE.txt": b"Apache-2.0",
        },
        "w:gz",
    )
    (tmp_path / mbm.SDIST).write_bytes(sdist)
    digest = hashlib.sha256(sdist + (b"x" if corrupt else b"")).hexdigest()
    package = tmp_path / "index" / mbm.PACKAGE
    package.mkdir(parents=True)
    entry = {"filename": mbm.SDIST, "url": f"{url}/{mbm.SDIST}", "hashes": {"sha256": digest}}
    (package / "index.html").write_text(json.dumps({"files": [entry]}))
    return f"{url}/index"


def test_fetch_unpacks_the_panda_and_the_problems(tmp_path, server):
    index = fake_index(tmp_path, server)
    cache = mbm.fetch(tmp_path / "cache" / "mbm", index=index)
    assert (cache / "panda_spherized.urdf").read_bytes() == b"<robot/>"
    assert (cache / "LICENSE.txt").is_file()
    found = mbm.problems("box", 10, cache)
    assert [p.index for p in found] == [1] and found[0].scene.name == "scene0001.yaml"
    assert mbm.fetch(cache, index="http://127.0.0.1:9") == cache  # there: nothing fetched


def test_fetch_refuses_a_file_whose_hash_differs(tmp_path, server):
    index = fake_index(tmp_path, server, corrupt=True)
    with pytest.raises(ConfigError, match="sha256"):
        mbm.fetch(tmp_path / "cache", index=index)
    assert not (tmp_path / "cache").exists()  # nothing half-written


def test_problems_name_unknown_families_and_missing_caches(tmp_path):
    with pytest.raises(ConfigError, match="unknown MBM family 'kitchen'"):
        mbm.problems("kitchen", 5, tmp_path)
    with pytest.raises(ConfigError, match="ccgp mbm fetch"):
        mbm.problems("box", 5, tmp_path)
