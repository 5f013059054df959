"""What a user's first mistakes give: typed crona errors that say what is allowed (as the README
documents them), the install hint for a missing extra, and the metrics' definitions where users look."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import free_endpoint

import crona
import crona.backend
import crona.errors
import crona.gym

ROOT = Path(os.environ.get("CRONA_ROOT", Path(__file__).resolve().parents[3]))


def test_every_documented_error_is_exported() -> None:
    readme = (ROOT / "clients" / "python" / "README.md").read_text()
    listed = re.search(r"Every error is a `crona.CronaError` \((.*?)\)", readme, re.S)
    assert listed is not None
    names = re.findall(r"`(\w+)`", listed.group(1))
    assert {"ForbiddenError", "StoreError", "ConfigError"} <= set(names)
    for name in names:
        error = getattr(crona, name)
        assert issubclass(error, crona.CronaError) and name in crona.__all__
    assert set(crona.errors.__all__) <= set(crona.__all__)
    assert crona.ForbiddenError is crona._native.ForbiddenError and crona.StoreError is crona._native.StoreError


def test_a_misspelt_native_option_is_a_config_error_listing_the_allowed_ones() -> None:
    with pytest.raises(crona.ConfigError, match=r"unknown option\(s\) horizn; allowed: .*\bhorizon\b") as e:
        crona.make_backend("studio", 1, "vla", horizn=10)
    assert "NativeVecEnv" not in str(e.value) and "__new__" not in str(e.value)
    with pytest.raises(crona.ConfigError, match="horizn"):  # the same through the adapters
        crona.make_vec("studio", 1, "vla", horizn=10)
    with pytest.raises(crona.ConfigError, match=r"connect: options of the remote backend, backend='remote'"):
        crona.make_backend("studio", 1, "vla", connect="tcp/127.0.0.1:7447")
    with pytest.raises(crona.ConfigError, match="horizon"):  # a wrong type, not a raw TypeError
        crona.make_backend("studio", 1, "vla", horizon="long")
    with pytest.raises(crona.ConfigError, match="team"):
        crona.make_backend("studio", 1, 7)  # type: ignore[arg-type]


def test_the_native_backend_allows_exactly_the_native_envs_options() -> None:
    import inspect

    from crona.native import OPTIONS

    params = inspect.signature(crona._native.NativeVecEnv).parameters
    assert set(params) - {"scene", "num_envs", "team", "seed"} == set(OPTIONS)


@pytest.mark.parametrize(
    "endpoint, match",
    [
        ("127.0.0.1:7447", r"'127.0.0.1:7447' is not a Zenoh endpoint \(did you mean 'tcp/127.0.0.1:7447'\?\)"),
        ("localhost:7447", r"did you mean 'tcp/localhost:7447'"),
        ("tpc/127.0.0.1:7447", r"not a Zenoh endpoint; write PROTOCOL/ADDRESS.*protocols: tcp, udp"),
        ("tcp/localhost", r"needs a host and a port: write tcp/HOST:PORT"),
        ("tcp/127.0.0.1:port", r"tcp/HOST:PORT"),
        (7447, r"expected an endpoint such as 'tcp/127.0.0.1:7447'"),
        (["tcp/127.0.0.1:7447", "7448"], r"'7448' is not a Zenoh endpoint"),
    ],
)
def test_a_malformed_endpoint_is_a_config_error_that_shows_the_form(endpoint: object, match: str) -> None:
    with pytest.raises(crona.ConfigError, match=match) as e:
        crona.make_backend("studio", 1, "vla", backend="remote", connect=endpoint)
    assert ".rs" not in str(e.value)


def test_a_malformed_crona_connect_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CRONA_CONNECT", "127.0.0.1:7447")
    with pytest.raises(crona.ConfigError, match=r"connect \(from \$CRONA_CONNECT\): '127.0.0.1:7447'"):
        crona.make_backend("studio", 1, "vla", backend="remote")


def test_an_unreachable_server_is_a_remote_error_without_source_paths() -> None:
    with pytest.raises(crona.RemoteError, match="crona serve") as e:
        crona.make_backend("studio", 1, "vla", backend="remote", connect=free_endpoint())
    assert ".rs:" not in str(e.value) and "/.cargo/" not in str(e.value)


def test_remote_without_zenoh_says_which_extra_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "zenoh", None)  # as if eclipse-zenoh were not installed
    with pytest.raises(
        crona.BackendUnavailableError, match=r"'eclipse-zenoh'.*pip install './clients/python\[remote\]'"
    ):
        crona.make_backend("studio", 1, "vla", backend="remote")


def test_remote_without_protobuf_says_which_extra_to_install() -> None:
    # A fresh interpreter in which protobuf cannot be imported: importing the remote backend (directly
    # or through make_backend) is the package's own error with the pip command.
    code = """
import sys
sys.modules["google"] = None
import crona
for attempt in (lambda: crona.make_backend("studio", 1, "vla", backend="remote"), lambda: __import__("crona.remote")):
    try:
        attempt()
    except crona.BackendUnavailableError as e:
        assert "'protobuf'" in str(e) and "pip install './clients/python[remote]'" in str(e), e
    else:
        raise SystemExit("no error")
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_metrics_are_defined_where_users_look() -> None:
    assert list(crona.METRICS) == list(crona.METRIC_NAMES)
    doc = crona.backend.__doc__ or ""
    flat = " ".join(doc.split())
    for name, d in crona.METRICS.items():
        assert set(d) == {"paper", "unit", "definition"}
        assert " ".join(d["definition"].split()) in flat, f"crona.backend's docs lack {name}'s definition"
        assert re.search(rf"^{name} +{re.escape(d['unit'])} ", doc, re.M), f"crona.backend's table lacks {name}"
    assert "crona.METRICS" in doc


def test_a_render_mode_is_refused_not_dropped() -> None:
    import gymnasium

    crona.gym.register_envs()
    with pytest.raises(crona.ConfigError, match="render_mode='human'.*allowed: None"):
        gymnasium.make("crona/Studio-v0", render_mode="human")
    gymnasium.make("crona/Studio-v0", team="vla").close()


def test_a_training_budget_is_checked_and_only_native_evaluations_take_one() -> None:
    from crona.eval import evaluate, random_policy

    policy = random_policy(0)
    with pytest.raises(crona.ConfigError, match="budget: .*env_steps, updates, optimizer_steps"):
        evaluate(policy, "studio", "vla", method="m", budget={"steps": 1}, progress=False)
    with pytest.raises(crona.ConfigError, match="budget, model_params: recorded by native"):
        evaluate(policy, "studio", "vla", method="m", backend="remote", model_params=10, progress=False)
    with pytest.raises(crona.ConfigError, match="model_params"):
        evaluate(policy, "studio", "vla", method="m", model_params=-1, progress=False)
