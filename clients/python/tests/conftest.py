"""Shared fixtures. Every conformance test takes `backend`: the backends under test, `native` by
default; CRONA_TEST_BACKENDS=native,remote adds the remote one (a server must be running)."""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

#: The result store of the test server (evaluation sessions write there), in a fresh folder.
SERVER_STORE = Path(tempfile.mkdtemp(prefix="crona-test-store-")) / "server.sqlite"

BACKENDS = [b.strip() for b in os.environ.get("CRONA_TEST_BACKENDS", "native").split(",") if b.strip()]


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def free_endpoint() -> str:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def start_server(endpoint: str, server_id: str, *extra: str) -> subprocess.Popen[bytes]:
    """Starts `crona serve` ($CRONA_BIN, else the workspace's debug build) on `endpoint`, with
    `extra` flags."""
    root = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))
    binary = os.environ.get("CRONA_BIN", str(root / "target" / "debug" / "crona"))
    if not Path(binary).exists():
        pytest.skip(f"no crona binary at {binary}: build it (cargo build --bin crona) or set CRONA_BIN")
    return subprocess.Popen(
        [binary, "serve", "--listen", endpoint, "--id", server_id, "--store", str(SERVER_STORE), *extra],
        stderr=subprocess.DEVNULL,
    )


def wait_until_up(endpoint: str, timeout_s: float = 60.0) -> None:
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{endpoint}"]')
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            z = zenoh.open(config)
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
            continue
        try:
            while not [r for r in z.liveliness().get("crona/v1/alive/server/*", timeout=1.0) if r.ok is not None]:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no crona server came up on {endpoint}")
                time.sleep(0.1)
            return
        finally:
            z.close()


@pytest.fixture(scope="session", autouse=True)
def remote_server() -> Iterator[str | None]:
    """With the remote backend under test: a `crona serve` for the session, named by $CRONA_CONNECT."""
    if "remote" not in BACKENDS:
        yield None
        return
    endpoint = free_endpoint()
    proc = start_server(endpoint, "pytest")
    try:
        wait_until_up(endpoint)
        os.environ["CRONA_CONNECT"] = endpoint
        yield endpoint
    finally:
        proc.kill()
        proc.wait()
