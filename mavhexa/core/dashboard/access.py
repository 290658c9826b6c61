"""Who may use the dashboard: bind policy, Host and Origin checks, the token (pure).

- Bound to loopback, anyone on this machine may connect; the Host header must still name a
  loopback address and the dashboard's port, which defeats DNS rebinding.
- Bound to any other address, a token is required (:func:`check_bind`), and the page and
  the websocket both need ``?token=...``. The static assets (the package's own JavaScript
  and CSS) are public.
- A request that carries an ``Origin`` header (every browser websocket does) must come from
  the page itself: ``http://`` plus the Host it asked for. A request without one (a script
  using a websocket library) passes that check.
"""

from __future__ import annotations

import hmac
import ipaddress
from collections.abc import Mapping
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

TOKEN_PATHS = ("/", "/ws")  # what needs the token; everything else is a public static asset


@dataclass(frozen=True, slots=True)
class Refusal:
    """An HTTP refusal: status code and a one-line reason."""

    status: int
    reason: str


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback IP literals (127.0.0.0/8, ::1)."""
    host = host.strip("[]").lower()
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: str | None) -> None:
    """Refuse (``ValueError``) to bind a non-loopback ``host`` without a token."""
    if not is_loopback(host) and not token:
        raise ValueError(f"the dashboard binds {host!r}, which is not a loopback address: a "
                         "token is required (--ws-token, Dashboard(token=...)); or bind 127.0.0.1")


def split_authority(authority: str) -> tuple[str, int | None]:
    """``host:port`` (IPv6 in brackets) as (lower-case host, port or None)."""
    try:
        parts = urlsplit("//" + authority)
        return (parts.hostname or "", parts.port)
    except ValueError:
        return ("", None)


def url_host(host: str) -> str:
    """A host as it is written in a URL (IPv6 literals in brackets)."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def check_request(path: str, headers: Mapping[str, str], port: int, loopback_only: bool,
                  token: str | None) -> Refusal | None:
    """Whether a request for ``path`` (with its query) may be served; None if it may.

    ``headers`` is the request's (case-insensitive mapping); ``port`` the port bound;
    ``loopback_only`` whether the server listens on loopback only.
    """
    host_header = headers.get("Host", "")
    host, host_port = split_authority(host_header)
    if host_port is None:
        host_port = 80
    if not host or host_port != port or (loopback_only and not is_loopback(host)):
        return Refusal(421, f"Host {host_header!r} is not this dashboard")
    origin = headers.get("Origin")
    if origin is not None and origin.lower().rstrip("/") != f"http://{host_header.lower()}":
        return Refusal(403, f"Origin {origin!r} may not use this dashboard")
    route, _, query = path.partition("?")
    if token and route in TOKEN_PATHS:
        given = parse_qs(query).get("token", [""])[0]
        if not hmac.compare_digest(given.encode(), token.encode()):
            return Refusal(401, "a valid ?token= is required")
    return None
