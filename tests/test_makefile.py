"""The Makefile's torch source: the PyTorch CPU index when the probe reaches it, else the default index
(`make -n`: recipes printed, not run; only the probe runs)."""

import http.server
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make not installed")


def _dry_install(tmp_path, *args) -> str:
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True, exist_ok=True)
    if not (venv / "bin" / "python").exists():
        os.symlink(sys.executable, venv / "bin" / "python")
    out = subprocess.run(["make", "-n", "-B", "-C", str(ROOT), "install", f"VENV={venv}", *args],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    m = re.search(r"idx='([^']*)'", out)
    assert m and "torch==2.13.0" in out, out
    return m.group(1)


@pytest.fixture()
def local_index(tmp_path):
    root = tmp_path / "index"
    (root / "torch").mkdir(parents=True)
    (root / "torch" / "index.html").write_text("<html></html>")

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):
            super().__init__(*a, directory=str(root), **kw)

        def log_message(self, *a):
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_torch_comes_from_the_cpu_index_when_it_answers(tmp_path, local_index):
    assert _dry_install(tmp_path, f"TORCH_CPU_INDEX={local_index}") == local_index


def test_torch_falls_back_to_the_default_index_when_the_cpu_index_is_unreachable(tmp_path):
    assert _dry_install(tmp_path, f"TORCH_CPU_INDEX=http://127.0.0.1:{_closed_port()}") == ""


def test_torch_index_can_be_set_or_forced_to_the_default(tmp_path, local_index):
    assert _dry_install(tmp_path, "TORCH_INDEX=https://example.invalid/simple") == "https://example.invalid/simple"
    assert _dry_install(tmp_path, f"TORCH_CPU_INDEX={local_index}", "TORCH_INDEX=") == ""
