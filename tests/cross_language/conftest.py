"""The fixtures of the Python package's tests (clients/python/tests/conftest.py): ``backend``, each
backend under test (``CRONA_TEST_BACKENDS``), and with the remote one a ``crona serve`` for the
session. Loaded from that file, so both suites start their servers the same way."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_path = Path(__file__).resolve().parents[2] / "clients" / "python" / "tests" / "conftest.py"
_spec = importlib.util.spec_from_file_location("crona_package_test_fixtures", _path)
assert _spec is not None and _spec.loader is not None
_fixtures = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_fixtures)

backend = _fixtures.backend
remote_server = _fixtures.remote_server
