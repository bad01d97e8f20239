"""Who may talk to the service: roles, loopback binding, and the Host and Origin rules.

Pure functions, shared by the API (every HTTP request) and the 3D view (its websocket), so
both apply the same rules. The keys themselves live in the store (app/store/keys.py).
"""

from __future__ import annotations

import functools
import ipaddress
import socket
from urllib.parse import urlsplit

from app.config import Settings

# What each role may do: reading needs any key; "operator" submits and steers jobs and
# answers prompts; "admin" also adds robots, products and knowledge (knowledge can forbid steps).
RANK = {"read": 0, "operator": 1, "admin": 2}
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
KEY_COOKIE = "actflex_key"  # the monitor's session cookie (HttpOnly, SameSite=Strict)


def may(role: str, needed: str) -> bool:
    """Whether a key of `role` may do what needs `needed` (read, operator or admin)."""
    return RANK.get(role, -1) >= RANK[needed]


def is_loopback(host: str) -> bool:
    """Whether a bind address or host name stays on this machine."""
    host = host.strip("[]")
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _hostname(host_header: str) -> str:
    """The host name of a Host header value or netloc, without the port ("[::1]:80" -> "::1")."""
    return (urlsplit(f"//{host_header}").hostname or "").lower()


def allowed_hosts(settings: Settings) -> set[str]:
    """The names a Host header may carry: loopback, this machine, the bound address, the
    configured ones. A DNS-rebinding page arrives with its own domain and is refused."""
    names = {*LOOPBACK_NAMES, *(h.lower() for h in settings.allowed_hosts)}
    if settings.host not in ("0.0.0.0", "::", ""):
        names.add(settings.host.strip("[]").lower())
    names.update(_machine_names())
    return names


@functools.cache
def _machine_names() -> frozenset[str]:
    """This machine's name and fully qualified name, looked up once (getfqdn may ask DNS)."""
    return frozenset({socket.gethostname().lower(), socket.getfqdn().lower()})


def host_allowed(host_header: str | None, settings: Settings, local_addr: str | None) -> bool:
    """Whether the Host header names this service; the address the connection arrived on
    always counts (an IP is not a rebinding risk: rebinding needs a name)."""
    if "*" in settings.allowed_hosts:
        return True
    name = _hostname(host_header or "")
    if not name:
        return False
    return name in allowed_hosts(settings) or (local_addr is not None
                                               and name == local_addr.strip("[]").lower())


def origin_allowed(origin: str | None, host_header: str | None, settings: Settings) -> bool:
    """Whether a browser's Origin may send a state-changing request: absent (not a browser
    page), the service itself (same host and port), or a configured origin."""
    if origin is None:
        return True
    if origin == "null":  # sandboxed frames, file:// pages: never trusted
        return False
    if origin.rstrip("/") in {o.rstrip("/") for o in settings.allowed_origins}:
        return True
    parts = urlsplit(origin)
    return bool(parts.netloc) and parts.netloc.lower() == (host_header or "").lower()


def viewer_origin_allowed(origin: str | None, settings: Settings) -> bool:
    """Whether a websocket to the 3D view comes from a page of this service: the view's own
    page (any port of an allowed host, since it is embedded from the monitor) or a
    configured origin."""
    if origin is None:
        return True  # not a browser
    if origin.rstrip("/") in {o.rstrip("/") for o in settings.allowed_origins}:
        return True
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and (
        "*" in settings.allowed_hosts or (parts.hostname or "") in allowed_hosts(settings))


def check_bind(settings: Settings, has_keys: bool) -> None:
    """Refuse to serve an open API beyond this machine: a non-loopback bind needs keys."""
    if not has_keys and not is_loopback(settings.host):
        raise SystemExit(
            f"refusing to listen on {settings.host} without API keys: anyone on the network "
            "could command the robot. Create one first (actflex keys create NAME --role "
            "admin), or bind to 127.0.0.1.")
