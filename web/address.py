"""Checks of a server's listening address (host, port), before anything binds it.

:func:`check_host` and :func:`check_port` look at the values only (no lookup, no socket);
:func:`check_bindable` then resolves the host and tries a bind. Every error is a
:class:`ValueError` whose message starts with the argument's name.
"""

from __future__ import annotations

import errno
import ipaddress
import re
import socket

_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")


def check_host(host: object, name: str = "host") -> str:
    """``host`` if it is an IP address or a syntactically valid host name (RFC 1123 labels,
    international names in their IDNA form), else a :class:`ValueError` naming ``name``.
    Never looks the name up."""
    if not isinstance(host, str) or not host.strip():
        raise ValueError(f"{name}: must be a non-empty host name or IP address, got {host!r}")
    try:
        ipaddress.ip_address(host)
        return host
    except ValueError:
        pass
    try:
        ascii_name = host.encode("idna").decode("ascii")
    except UnicodeError:
        ascii_name = ""
    labels = ascii_name[:-1].split(".") if ascii_name.endswith(".") else ascii_name.split(".")
    if not ascii_name or len(ascii_name) > 253 or not all(_LABEL.match(lb) for lb in labels):
        raise ValueError(f"{name}: {host!r} is not a valid host name or IP address")
    return host


def check_port(port: object, name: str = "port") -> int:
    """``port`` if it is an integer in [0, 65535] (0: any free port), else a
    :class:`ValueError` naming ``name``."""
    if isinstance(port, bool) or not isinstance(port, int):
        raise ValueError(f"{name}: must be an integer in [0, 65535], got {port!r}")
    if not 0 <= port <= 65535:
        raise ValueError(f"{name}: must be in [0, 65535], got {port}")
    return port


def check_bindable(host: str, port: int, names: tuple[str, str] = ("host", "port")) -> None:
    """Raise :class:`ValueError` naming ``host`` or ``port`` if a server cannot listen on
    ``host:port`` (Viser would wait forever on an address of another machine, and would
    silently move to the next port when this one is taken).

    The values are checked first (:func:`check_host`, :func:`check_port`), so a malformed
    host never reaches the resolver; then the host is resolved and a socket is bound to the
    address and closed at once."""
    check_host(host, names[0])
    check_port(port, names[1])
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ValueError(f"{names[0]}: cannot resolve {host!r}: {exc}") from None
    family, kind, proto, _, addr = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(addr)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ValueError(f"{names[1]}: {host}:{port} is already in use") from None
            raise ValueError(
                f"{names[0]}: cannot listen on {host}:{port}: {exc.strerror}"
            ) from None
