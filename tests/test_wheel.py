"""The package as a user installs it: build the wheel, install it into a fresh venv outside the
source tree, run ``handtrack serve`` from that venv, and load the status page and its files.

The fresh venv gets the wheel only (``--no-deps``); its dependencies come from this test venv's
site-packages through a ``.pth`` path entry (a plain path: the editable install's finder in
there is not activated), so nothing is downloaded and nothing from the source tree is on the path.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import venv
import zipfile
from pathlib import Path

import httpx

from tests.conftest import free_port

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_installs_and_serves_outside_the_tree(tmp_path: Path) -> None:
    # Built from a copy: setuptools writes build/ and *.egg-info beside the sources it builds.
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", ".cache", "build", "*.egg-info",
                                                             "artifacts", "docs", "__pycache__", "*_cache"))
    dist = tmp_path / "dist"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(dist), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    wheels = list(dist.glob("handtrack_rgbd-*.whl"))
    assert len(wheels) == 1, list(dist.iterdir())
    names = set(zipfile.ZipFile(wheels[0]).namelist())
    for f in ("web/index.html", "web/app.js", "web/style.css", "pipeline/skin/models/skin_lut.npz",
              "server/cli.py"):
        assert f in names, f
    assert not any(n.startswith("tests/") for n in names)

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)
    py = str(env_dir / "bin" / "python")
    site = Path(subprocess.check_output([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                        text=True).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(env_dir / "bin" / "python"), "install",
                        "--no-deps", "--quiet", str(wheels[0])], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr

    work = tmp_path / "elsewhere"  # no config.yaml, no source tree: the packaged defaults
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    where = subprocess.check_output([str(env_dir / "bin" / "python"), "-c", "import server, web; "
                                     "print(server.__file__); print(web.__file__)"], cwd=work, env=env, text=True)
    assert str(ROOT) not in where and str(env_dir) in where, where
    port = free_port()
    proc = subprocess.Popen([str(env_dir / "bin" / "handtrack"), "serve", "--port", str(port), "--log-level",
                             "warning"], cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        state = None
        while time.monotonic() < deadline and state != "tracking":
            assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
            with contextlib.suppress(httpx.HTTPError):
                state = httpx.get(base + "/api/health", timeout=1).json()["state"]
            time.sleep(0.3)
        assert state == "tracking"
        page = httpx.get(base + "/")
        assert page.status_code == 200 and "/static/app.js" in page.text
        assert httpx.get(base + "/static/app.js").status_code == 200
        assert httpx.get(base + "/static/style.css").status_code == 200
        assert httpx.get(base + "/docs").status_code == 200
    finally:
        proc.terminate()
        proc.wait(15)
