"""Shared fixtures. Every conformance test takes `backend`: the backends under test, `native` by
default; CRONA_TEST_BACKENDS=native,remote adds the remote one (a server must be running)."""

from __future__ import annotations

import os

import pytest

BACKENDS = [b.strip() for b in os.environ.get("CRONA_TEST_BACKENDS", "native").split(",") if b.strip()]


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)
