"""The flame-graph script's table (py-spy itself needs ptrace, which CI machines may not grant: its
raw output is made up here in py-spy's collapsed-stack format)."""

import importlib.util
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


def _module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("profile_live", ROOT / "scripts" / "profile_live.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


RAW = """\
thread (0x7f01): MainThread;_run (server/cli.py:45);run (uvicorn/main.py:666);select (selectors.py:468) 70
thread (0x7f01): MainThread;_run (server/cli.py:45);step (pipeline/engine.py:367);process (pipeline/select.py:163) 6
thread (0x7f01): MainThread;_run (server/cli.py:45);send (starlette/websockets.py:90) 4
thread (0x7f02): asyncio_0;_worker (concurrent/futures/thread.py:83) 50
thread (0x7f02): asyncio_0;_worker (concurrent/futures/thread.py:83);process (pipeline/skin/node.py:547);\
euclidean_clusters (pipeline/skin/clusters.py:68);unique (numpy/lib/_arraysetops_impl.py:145) 30
thread (0x7f03): asyncio_1;_worker (concurrent/futures/thread.py:83);process (pipeline/skin/node.py:547) 10
"""


def test_the_table_counts_busy_samples_per_thread_by_this_projects_innermost_function(tmp_path: Path) -> None:
    raw = tmp_path / "live.txt"
    raw.write_text(RAW)
    text = _module().table(raw)
    lines = text.splitlines()
    # Idle waits (the loop in epoll, a worker waiting for work) are not busy; the worker threads are one.
    assert "asyncio_: 40 busy samples" in lines[0]
    assert "75.0 %  euclidean_clusters (pipeline/skin/clusters.py)" in text  # numpy counted to its caller
    assert "25.0 %  process (pipeline/skin/node.py)" in text
    main = lines.index(next(line for line in lines if "MainThread" in line))
    assert "10 busy samples" in lines[main]
    assert "60.0 %  process (pipeline/select.py)" in text
    assert "40.0 %  the web server (uvicorn, starlette, asyncio's own work)" in text
