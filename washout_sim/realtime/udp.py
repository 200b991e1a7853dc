"""UDP endpoints: ``udp://HOST:PORT`` addresses, a command sender, a cue receiver."""

from __future__ import annotations

import re
import socket
import time

from washout_sim.infra.config_error import ConfigError

__all__ = ["parse_udp_url", "Sender", "Receiver"]

#: Largest datagram read, bytes (bigger ones are truncated by the kernel and then malformed).
MAX_DATAGRAM = 65535


#: ``udp://HOST:PORT``, nothing else: a host name or IPv4 address, a decimal port, an
#: optional trailing ``/``; no user or password, query, fragment, path or whitespace.
_UDP_URL = re.compile(r"udp://([A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?):([0-9]{1,5})/?")


def parse_udp_url(url: str, key: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> ``(host, port)``; a :class:`ConfigError` naming ``key``.

    Strict (:data:`_UDP_URL`): ``udp://user:pw@host:P``, ``?x=1``, ``#frag`` and the
    like are refused, not silently dropped as :func:`urllib.parse.urlsplit` would.
    """
    m = _UDP_URL.fullmatch(url)
    if m is None:
        raise ConfigError(f"{url!r}: expected udp://HOST:PORT (a host name or IPv4 address "
                          "and a port; no user, path, query or fragment)", key=key)  # fmt: skip
    port = int(m.group(2))
    if port > 65535:
        raise ConfigError(f"{url!r}: port {port} is beyond 65535", key=key)
    return m.group(1), port


class Sender:
    """Datagrams to one address; a send that fails (nobody listening yet) is counted.

    Parameters
    ----------
    url : str
        ``udp://HOST:PORT``.
    """

    def __init__(self, url: str, key: str = "--send") -> None:
        host, port = parse_udp_url(url, key)
        try:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.setblocking(False)
            self.sock.connect((host, port))
        except OSError as exc:
            self.close()
            raise ConfigError(f"{url}: {exc.strerror or exc}", key=key) from None
        self.sent = 0
        self.failed = 0

    def send(self, data: bytes) -> bool:
        """Send one datagram now; False (and counted) if the OS refused it."""
        try:
            self.sock.send(data)
        except OSError:  # ECONNREFUSED from an earlier datagram, a full buffer: never block
            self.failed += 1
            return False
        self.sent += 1
        return True

    def drain(self, limit: int = 64) -> list[bytes]:
        """Datagrams the destination sent back (a rig's feedback), at most ``limit``: the
        socket is connected, so the kernel takes them from that address only."""
        out: list[bytes] = []
        while len(out) < limit:
            try:
                out.append(self.sock.recv(MAX_DATAGRAM))
            except OSError:  # nothing waiting, or an ICMP error queued: nothing to read
                break
        return out

    def close(self) -> None:
        """Close the socket."""
        sock = getattr(self, "sock", None)
        if sock is not None:
            sock.close()


class Receiver:
    """A bound, non-blocking UDP socket; :meth:`drain` takes what has arrived.

    Parameters
    ----------
    url : str
        ``udp://HOST:PORT`` to bind (port 0: any free port, see :attr:`port`).

    Attributes
    ----------
    host, port : str, int
        The address bound (``0.0.0.0``: every interface).
    """

    def __init__(self, url: str, key: str = "--listen") -> None:
        host, port = parse_udp_url(url, key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ConfigError(f"{url}: cannot bind: {exc.strerror or exc}", key=key) from None
        self.sock.setblocking(False)
        self.host, self.port = self.sock.getsockname()[:2]

    def drain(self) -> list[tuple[bytes, int]]:
        """Every datagram waiting, with its arrival time (``time.monotonic_ns``, as read)."""
        return [(data, t_ns) for data, t_ns, _ in self.drain_from()]

    def drain_from(self) -> list[tuple[bytes, int, tuple]]:
        """Every datagram waiting: ``(data, arrival_ns, (host, port) of its sender)``."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # e.g. ICMP errors queued on the socket: nothing to read
                return out
            out.append((data, time.monotonic_ns(), addr))

    def wait(self, timeout_s: float) -> bool:
        """Block until a datagram is waiting or ``timeout_s`` passed; True if one is."""
        import select

        r, _, _ = select.select([self.sock], [], [], max(0.0, timeout_s))
        return bool(r)

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
