"""Rerun viewers as processes: probe, spawn, or serve the web viewer, on 127.0.0.1 only.

The native viewer that ``--spawn`` starts and the web viewer that ``--serve`` hosts are
bound to the loopback interface (``rr.spawn`` would bind every interface); the ``rerun``
launcher starts the viewer binary as a child, so both are stopped as a process group.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path

from ddmr_mj.core.options import UsageError

#: Seconds a live viewer has to accept a connection before the run goes on without it.
VIEWER_PROBE_TIMEOUT_S = 0.5


def check_viewer_url(url: str) -> tuple[str, int]:
    """(host, port) of a ``rerun+http://HOST:PORT/proxy`` URL; UsageError if malformed."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme not in ("rerun+http", "rerun+https") or not parts.hostname:
        raise UsageError(f"--connect {url!r} is not a Rerun viewer URL; expected "
                         f"rerun+http://HOST:PORT/proxy")
    try:
        port = parts.port or (443 if parts.scheme == "rerun+https" else 9876)
    except ValueError:
        raise UsageError(f"--connect {url!r} has a bad port") from None
    return parts.hostname, port


def viewer_reachable(url: str, timeout: float = VIEWER_PROBE_TIMEOUT_S) -> bool:
    """Whether something accepts TCP connections at the viewer URL's host and port."""
    host, port = check_viewer_url(url)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def rerun_executable() -> str:
    """The ``rerun`` viewer executable that ``rerun-sdk`` installed beside this Python."""
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def web_viewer_url(web_port: int, grpc_port: int, webgl: bool = False) -> str:
    """The browser URL of a viewer served by :func:`serve`; ``webgl`` forces the WebGL
    renderer (needed where WebGPU has only a software rasteriser, as in headless Chromium)."""
    data = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
    return f"http://127.0.0.1:{web_port}/?url={data}" + ("&renderer=webgl" if webgl else "")


def serve(rrd: Path, web_port: int | None = None, grpc_port: int | None = None,
          timeout: float = 20.0) -> tuple[subprocess.Popen, int, int]:
    """Host the web viewer for the recording ``rrd`` on 127.0.0.1 only.

    Returns the server process (stop it with :func:`stop`) and its web and gRPC ports;
    :func:`web_viewer_url` gives the address to open. Raises RuntimeError if the ports do
    not open within ``timeout`` seconds.
    """
    web_port = web_port or free_port()
    grpc_port = grpc_port or free_port()
    proc = subprocess.Popen([rerun_executable(), "--serve-web", "--bind", "127.0.0.1",
                             "--web-viewer-port", str(web_port), "--port", str(grpc_port),
                             str(rrd)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the rerun web viewer exited with status {proc.returncode}")
        if all(viewer_reachable(f"rerun+http://127.0.0.1:{port}/proxy", timeout=0.2)
               for port in (web_port, grpc_port)):
            return proc, web_port, grpc_port
        time.sleep(0.1)
    stop(proc)
    raise RuntimeError(f"the rerun web viewer did not open ports {web_port} and {grpc_port} "
                       f"within {timeout:g} s")


def stop(proc: subprocess.Popen) -> None:
    """Stop a viewer started by :func:`serve`, with the binary its launcher started (the
    whole process group: terminating the ``rerun`` launcher alone leaves it running)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def spawn_viewer(port: int = 9876, timeout: float = 10.0) -> str:
    """Start the native viewer listening on 127.0.0.1 only; returns its gRPC URL.

    (``rr.spawn`` would bind the viewer to every interface.) Raises RuntimeError if the
    ``rerun`` executable is missing or its port does not open in time.
    """
    exe = rerun_executable()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    if viewer_reachable(url):
        return url  # one is running already
    if not Path(exe).exists():
        raise RuntimeError("the rerun executable is not installed")
    subprocess.Popen([exe, "--bind", "127.0.0.1", "--port", str(port)],
                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if viewer_reachable(url, timeout=0.2):
            return url
        time.sleep(0.1)
    raise RuntimeError(f"the viewer did not open port {port} within {timeout:g} s (is there "
                       "a display?)")
