"""The remote backend's connection: one Zenoh session to crona servers, this client's lease
(its liveliness token: when it goes, the servers reclaim its sessions), server discovery, and
request/reply with timeouts. Endpoints are checked here, before Zenoh sees them, so a mistake is
a :class:`ConfigError` that shows the form (Zenoh's own error names only its source files)."""

from __future__ import annotations

import json
import os
import random
import re
import time
from typing import Any

from crona.backend import missing_extra
from crona.errors import ConfigError, RemoteError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: Zenoh's link protocols: an endpoint is ``PROTOCOL/ADDRESS`` (``tcp/HOST:PORT``, ...).
PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial", "vsock")
#: The protocols whose address is ``HOST:PORT``.
_HOST_PORT = ("tcp", "udp", "tls", "quic", "ws")

#: Memory a receiver of a server's shared-memory pool locks, at most: a pool of up to 64 MB
#: (``crona serve --shm-mb`` allows no more) and Zenoh's own bookkeeping segments.
SHARED_MEMORY_NEED = 128 << 20


def may_lock(nbytes: int) -> bool:
    """Whether this process may lock ``nbytes`` of memory: it holds ``CAP_IPC_LOCK`` (Linux), or
    its ``RLIMIT_MEMLOCK`` allows that much."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("CapEff:") and int(line.split()[1], 16) & (1 << 14):
                    return True
    except (OSError, ValueError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    except (ImportError, OSError, ValueError):
        return False
    return soft == resource.RLIM_INFINITY or soft >= nbytes


def check_endpoints(value: Any, source: str = "connect") -> list[str]:
    """The endpoints of ``connect`` (``source`` names where they came from), each checked to be a
    Zenoh endpoint ``PROTOCOL/ADDRESS`` (``tcp/HOST:PORT``); a :class:`ConfigError` says what is
    allowed otherwise (Zenoh's own error names only its source files)."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items or not all(isinstance(x, str) for x in items):
        raise ConfigError(
            f"{source}: is {value!r}; expected an endpoint such as {DEFAULT_ENDPOINT!r}, or a list of them"
        )
    for ep in items:
        protocol, slash, rest = ep.partition("/")
        address = rest.split("?", 1)[0].split("#", 1)[0]
        if not slash or protocol not in PROTOCOLS or not address:
            hint = f" (did you mean 'tcp/{ep}'?)" if not slash and ":" in ep else ""
            raise ConfigError(
                f"{source}: {ep!r} is not a Zenoh endpoint{hint}; write PROTOCOL/ADDRESS, e.g. {DEFAULT_ENDPOINT!r} "
                f"(the address `crona serve` logs); protocols: {', '.join(PROTOCOLS)}"
            )
        if protocol in _HOST_PORT:
            host, colon, port = address.rpartition(":")
            if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ConfigError(
                    f"{source}: {ep!r} needs a host and a port: write {protocol}/HOST:PORT, e.g. {DEFAULT_ENDPOINT!r}"
                )
    return list(items)


def zenoh_text(e: BaseException) -> str:
    """A Zenoh error's message without the source locations it carries (`` at /…/file.rs:123.``)."""
    return re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(e)).strip()


class Connection:
    """A Zenoh session to the servers at ``connect`` (endpoint or list; default ``$CRONA_CONNECT``,
    else :data:`DEFAULT_ENDPOINT`), opened with ``zenoh_config`` (a Zenoh JSON5 file) and
    ``shared_memory`` as :class:`crona.remote.RemoteBackend` documents them, and this client's
    lease. Requests are Zenoh queries; a pending one is ``(time sent, replies)``."""

    def __init__(self, connect: Any = None, zenoh_config: Any = None, shared_memory: bool | None = None) -> None:
        if connect:
            endpoints = check_endpoints(connect)
        elif os.environ.get("CRONA_CONNECT"):
            endpoints = check_endpoints(os.environ["CRONA_CONNECT"], "connect (from $CRONA_CONNECT)")
        else:
            endpoints = [DEFAULT_ENDPOINT]
        self.endpoints = endpoints
        try:
            import zenoh
        except ImportError as e:  # eclipse-zenoh, the `remote` extra, is not installed
            raise missing_extra("remote", e) from e
        try:
            if zenoh_config:
                config = zenoh.Config.from_file(str(zenoh_config))
            else:
                config = zenoh.Config()
            # A Zenoh client keeps one connection; with several endpoints, join as a peer (connects to all).
            config.insert_json5("mode", json.dumps("client" if len(endpoints) == 1 else "peer"))
            config.insert_json5("connect/endpoints", json.dumps(endpoints))
            config.insert_json5("scouting/multicast/enabled", "false")
            shm = shared_memory
            if shm is None and not zenoh_config:
                shm = may_lock(SHARED_MEMORY_NEED)
            if shm is not None:
                config.insert_json5("transport/shared_memory/enabled", json.dumps(shm))
        except zenoh.ZError as e:
            what = f"zenoh_config {str(zenoh_config)!r}" if zenoh_config else "connect"
            raise ConfigError(f"{what}: {zenoh_text(e)}") from None
        try:
            self.session: Any = zenoh.open(config)
        except Exception as e:  # zenoh raises its own ZError
            raise RemoteError(
                f"cannot reach a crona server at {', '.join(endpoints)}: {zenoh_text(e)} (is `crona serve` running?)"
            ) from None
        self.client_id = f"c{random.getrandbits(128):032x}"
        self._lease: Any = self.session.liveliness().declare_token(f"crona/v1/alive/client/{self.client_id}")
        #: Payload bytes of the latest reply :meth:`finish` read.
        self.reply_bytes = 0

    def live_servers(self) -> list[str]:
        """The ids of the servers whose liveliness token this session sees."""
        replies = self.session.liveliness().get("crona/v1/alive/server/*", timeout=2.0)
        ids = {str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None}
        return sorted(ids)

    def wait_for_servers(self, n: int) -> list[str]:
        """The ids of ``n`` live servers (every one for ``n == 0``), waiting up to 10 s for them."""
        deadline = time.monotonic() + 10.0
        while True:
            ids = self.live_servers()
            if len(ids) >= n:
                return ids[:n] if n > 0 else ids
            if time.monotonic() > deadline:
                raise RemoteError(
                    f"found {len(ids)} live crona server(s) via {list(self.endpoints)}, need {n}; start one with `crona serve`"
                )
            time.sleep(0.05)

    def querier(self, key: str, timeout: float) -> Any:
        """A Zenoh querier on ``key``: it resolves its route once, so each query sends at once."""
        return self.session.declare_querier(key, timeout=timeout)

    def request(self, server: str, key: str, message: Any, reply_type: Any, timeout: float, what: str) -> Any:
        """Sends ``message`` to ``key`` and waits for the reply, a ``reply_type``."""
        return self.finish(self.send(key, message, timeout), server, reply_type, timeout, what)

    def send(self, key: str, message: Any, timeout: float) -> Any:
        """Sends ``message`` to ``key``; :meth:`finish` waits for the reply."""
        return (time.monotonic(), self.session.get(key, payload=message.SerializeToString(), timeout=timeout))

    def finish(self, pending: Any, server: str, reply_type: Any, timeout: float, what: str) -> Any:
        """The reply to a request sent (by :meth:`send` or a querier), parsed as ``reply_type``;
        none, an error reply or unreadable bytes are a :class:`RemoteError` naming ``server``."""
        start, replies = pending
        for r in replies:
            if r.ok is None:
                raise RemoteError(f"server {server}: error reply to {what}: {r.err.payload.to_bytes()!r}")
            reply = reply_type()
            data = r.ok.payload.to_bytes()
            self.reply_bytes = len(data)
            try:
                reply.ParseFromString(data)
            except Exception as e:  # protobuf's DecodeError
                raise RemoteError(f"server {server}: unreadable reply to {what}: {e}") from None
            for _ in replies:  # drain
                pass
            return reply
        if time.monotonic() - start + 0.05 >= timeout:
            raise RemoteError(f"{what} on server {server}: no reply within {timeout} s")
        raise RemoteError(f"{what} on server {server}: the server is gone (no queryable answered); make a new env")

    def close(self) -> None:
        """Drops the lease (the servers reclaim this client's sessions) and the session."""
        try:
            self._lease.undeclare()
            self.session.close()
        except Exception:
            pass
