"""Who may talk to a local server: the gate of the studio (viser) and of ``view --open`` (meshcat).

Both servers listen on 127.0.0.1 only, but any web page open in the user's browser can still
reach 127.0.0.1: by a websocket from its own origin (cross-site websocket hijacking) or by a
name of its own that resolves to 127.0.0.1 (DNS rebinding). :class:`Gate` answers, for one
request's headers, whether it is the user's:

* ``Host`` must be ``127.0.0.1``, ``localhost`` or ``[::1]``, with the server's port or none
  (DNS rebinding sends the attacker's name);
* a websocket's ``Origin`` must be the server's own origin, ``http://127.0.0.1:PORT``,
  ``http://localhost:PORT`` or ``http://[::1]:PORT`` (browsers always send it on a websocket
  handshake); any other request's ``Origin``, when it has one, too;
* the request carries the session's secret, as Jupyter does: ``?token=SECRET`` in the URL printed
  at start, or the cookie that the first page answered with that token sets (``HttpOnly``,
  ``SameSite=Strict``, named after the port), so that the page's own websocket, scripts and frames,
  whose URLs carry no token, get in.

The secret is :func:`new_token` (``secrets``, 192 bits), made per server start; tokens are
compared in constant time.
"""

from __future__ import annotations

import hmac
import secrets
from dataclasses import dataclass
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qs, urlsplit

from ..errors import InvalidInput

__all__ = ["Gate", "Verdict", "new_token", "LOOPBACK_NAMES", "host_allowed", "origin_allowed"]

#: The host names that mean this machine (a browser writes IPv6 in brackets).
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


def new_token() -> str:
    """A fresh session secret: 48 hex digits (192 bits from :mod:`secrets`)."""
    return secrets.token_hex(24)


def host_allowed(host: str | None, port: int) -> bool:
    """True for ``Host: 127.0.0.1``, ``localhost`` or ``[::1]``, bare or with ``:port``."""
    if not host:
        return False
    host = host.strip().lower()
    return any(host in (name, f"{name}:{port}") for name in LOOPBACK_NAMES)


def origin_allowed(origin: str | None, port: int) -> bool:
    """True for the server's own origin: ``http://`` + a loopback name + ``:port``."""
    if not origin:
        return False
    return origin.strip().lower() in {f"http://{name}:{port}" for name in LOOPBACK_NAMES}


@dataclass(frozen=True)
class Verdict:
    """The gate's answer for one request.

    Attributes:
        refusal: Why it is refused (one line, for the log and the 403 page), or None: let it in.
        set_cookie: The ``Set-Cookie`` value to send back (the URL carried the right token), or None.
    """

    refusal: str | None
    set_cookie: str | None = None


class Gate:
    """The Host, Origin and token check of one server.

    Args:
        token: The session's secret (:func:`new_token`).
        name: Short name of the server for the cookie (``studio``, ``meshcat``).
    """

    def __init__(self, token: str, name: str) -> None:
        if not isinstance(token, str) or not token.isalnum() or len(token) < 32:
            raise InvalidInput("not a session token", field="token", expected="32 or more letters and digits (new_token())")
        self.token, self.name = token, name

    def cookie_name(self, port: int) -> str:
        """The cookie's name: cookies are shared by every port of a host, so the port is in it."""
        return f"robosculpt-{self.name}-{port}"

    def url_query(self) -> str:
        """``?token=...`` for the printed URL."""
        return f"?token={self.token}"

    def _matches(self, value: str | None) -> bool:
        return value is not None and hmac.compare_digest(value.encode(), self.token.encode())

    def check(self, port: int, host: str | None, origin: str | None, target: str, cookie: str | None, websocket: bool) -> Verdict:
        """Judge one request.

        Args:
            port: The port the server listens on.
            host, origin, cookie: The request's ``Host``, ``Origin`` and ``Cookie`` headers (None: absent).
            target: The request target (path and query, ``/robosculpt/?token=...``).
            websocket: The request asks to upgrade to a websocket.
        """
        if not host_allowed(host, port):
            return Verdict(f"Host {host!r} is not this machine's (127.0.0.1, localhost or [::1], port {port})")
        if (websocket or origin is not None) and not origin_allowed(origin, port):
            return Verdict(f"Origin {origin!r} is not this server's (http://127.0.0.1:{port})")
        query = parse_qs(urlsplit(target).query).get("token", [])
        if query:
            if len(query) == 1 and self._matches(query[0]):
                flags = "Path=/; HttpOnly; SameSite=Strict"
                return Verdict(None, f"{self.cookie_name(port)}={self.token}; {flags}")
            return Verdict("wrong token in the URL")
        jar: SimpleCookie = SimpleCookie()
        try:
            jar.load(cookie or "")
        except CookieError:
            return Verdict("unreadable Cookie header")
        morsel = jar.get(self.cookie_name(port))
        if morsel is None:
            return Verdict("no token (open the URL printed at start, with its ?token=...)")
        if not self._matches(morsel.value):
            return Verdict("wrong token in the cookie")
        return Verdict(None)
