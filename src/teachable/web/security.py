"""Who may talk to the page: the bound address, the ``Host`` and ``Origin`` guards and the token.

A page bound to a loopback address answers only to loopback ``Host`` names (a web site whose
domain resolves to 127.0.0.1, "DNS rebinding", is refused); what counts is the address the
socket really has, so ``127.1``, ``127.0.0.2``, ``localhost`` and ``::1`` are all loopback and
``0.0.0.0`` is every interface. Binding anything but loopback needs a token (:class:`TokenGuard`).
A request that changes something must come from the page's own origin, or, without ``Origin``,
carry :data:`CSRF_HEADER`, which a cross-site HTML form cannot send.
"""

from __future__ import annotations

import hmac
import ipaddress
import socket
from collections.abc import Iterable
from dataclasses import dataclass
from urllib.parse import parse_qsl, quote

from .errors import error_response

__all__ = ["Binding", "resolve_binding", "HostPolicy", "HostGuard", "SameOrigin", "CrossSiteGuard",
           "TokenGuard", "CSRF_HEADER", "TOKEN_COOKIE", "cookie_value", "login_link"]

#: The header a script (or the page's own JavaScript) sends with a request that changes
#: something when it sends no ``Origin``; an HTML form cannot set it.
CSRF_HEADER = "X-Teachable"
#: The cookie that carries the token after ``GET /?token=...``.
TOKEN_COOKIE = "teachable-token"

IPAddress = ipaddress.IPv4Address | ipaddress.IPv6Address


def _ip(text: str) -> IPAddress | None:
    try:
        address = ipaddress.ip_address(text.split("%", 1)[0])
    except ValueError:
        return None
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        return address.ipv4_mapped
    return address


@dataclass(frozen=True)
class Binding:
    """An address to listen on, as the operating system reads it.

    Attributes
    ----------
    host : str
        As the user wrote it (``--host``).
    family : int
        ``socket.AF_INET`` or ``socket.AF_INET6``.
    address : IPv4Address or IPv6Address
        What ``host`` resolves to (``127.1`` is 127.0.0.1).
    """

    host: str
    family: int
    address: IPAddress

    @property
    def loopback(self) -> bool:
        """Whether only this machine can reach the address."""
        return self.address.is_loopback

    @property
    def wildcard(self) -> bool:
        """Whether the address is every interface (0.0.0.0 or ::)."""
        return self.address.is_unspecified

    def url(self, port: int) -> str:
        """``http://address:port/`` (an IPv6 address in brackets)."""
        text = str(self.address)
        return f"http://[{text}]:{port}/" if self.family == socket.AF_INET6 else \
            f"http://{text}:{port}/"

    def listen(self, port: int) -> socket.socket:
        """A listening socket on the address (``OSError`` if it cannot be bound)."""
        sock = socket.socket(self.family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if self.family == socket.AF_INET6:
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            sock.bind((str(self.address), port))
            sock.listen(128)
        except BaseException:
            sock.close()
            raise
        return sock


def resolve_binding(host: str) -> Binding:
    """The :class:`Binding` of ``--host`` (the first address it resolves to).

    Raises
    ------
    ValueError
        If ``host`` names no address.
    """
    try:
        found = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as error:
        raise ValueError(f"--host: expected an address or a host name of this machine, got "
                         f"{host!r} ({error})") from None
    family, _, _, _, sockaddr = found[0]
    return Binding(host, family, _ip(sockaddr[0]))


def _host_of(header: str) -> str:
    """The host of a ``Host`` header or of an origin's authority, without the port."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[1:header.find("]")] if "]" in header else header
    if header.count(":") == 1:
        header = header.split(":", 1)[0]
    return header.rstrip(".")


class HostPolicy:
    """Which ``Host`` headers the page answers to.

    Parameters
    ----------
    names : iterable of str
        Host names (and addresses) allowed as written, without the port.
    addresses : {"loopback", "any", "none"}
        Which IP literals are allowed besides ``names``: the loopback ones (127.0.0.0/8, ::1),
        any (an IP literal is never a rebinding domain), or none.
    """

    def __init__(self, names: Iterable[str] = (), addresses: str = "none") -> None:
        if addresses not in ("loopback", "any", "none"):
            raise ValueError(f"Expected addresses 'loopback', 'any' or 'none', got {addresses!r}")
        self.names = frozenset(_host_of(name) for name in names)
        self.addresses = addresses

    @classmethod
    def for_binding(cls, binding: Binding) -> HostPolicy:
        """Loopback: ``localhost`` and loopback addresses. Otherwise: any address, the name
        given to ``--host``, and for every interface this machine's own names."""
        if binding.loopback:
            return cls({"localhost", binding.host}, "loopback")
        names = {"localhost", binding.host}
        if binding.wildcard:
            names |= {socket.gethostname(), socket.getfqdn()}
        return cls(names, "any")

    def allows(self, header: str) -> bool:
        host = _host_of(header)
        if host in self.names:
            return True
        address = _ip(host)
        if address is None or self.addresses == "none":
            return False
        return self.addresses == "any" or address.is_loopback


def _headers(scope) -> dict[bytes, bytes]:
    return {key.lower(): value for key, value in scope.get("headers") or []}


class HostGuard:
    """ASGI middleware: answer 400 to a request whose ``Host`` the :class:`HostPolicy` refuses
    (against DNS rebinding)."""

    def __init__(self, app, policy: HostPolicy) -> None:
        self.app = app
        self.policy = policy

    async def __call__(self, scope, receive, send):
        if scope["type"] in ("http", "websocket"):
            host = _headers(scope).get(b"host", b"").decode("latin-1")
            if not self.policy.allows(host):
                response = error_response(
                    400, "invalid host", f"Host: expected this server's own address or name "
                    f"(against DNS rebinding), got {host[:100]!r}")
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


class SameOrigin:
    """ASGI middleware against cross-site requests: a request that changes something (POST,
    PUT, PATCH, DELETE) must carry either an ``Origin`` equal to the page's own (browsers send
    it with such requests) or, without ``Origin``, the header :data:`CSRF_HEADER` (scripts; a
    cross-site form can send neither). Without this, any web site open in the same browser
    could post to the local server."""

    UNSAFE = {"POST", "PUT", "PATCH", "DELETE"}

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] in self.UNSAFE:
            message = self._refusal(_headers(scope))
            if message is not None:
                await error_response(403, "cross-origin request refused", message)(
                    scope, receive, send)
                return
        await self.app(scope, receive, send)

    @staticmethod
    def _refusal(headers: dict[bytes, bytes]) -> str | None:
        origin = headers.get(b"origin")
        host = headers.get(b"host", b"").decode("latin-1")
        if origin is None:
            if headers.get(CSRF_HEADER.lower().encode()):
                return None
            return (f"{CSRF_HEADER}: expected this header (any value, e.g. "
                    f"-H '{CSRF_HEADER}: 1') or an Origin header on a request that changes "
                    f"something, got neither")
        scheme, _, authority = origin.decode("latin-1").partition("://")
        if scheme in ("http", "https") and authority.lower() == host.lower():
            return None
        return (f"Origin: expected this server's own origin (host {host[:100]!r}), got "
                f"{origin.decode('latin-1')[:100]!r}")


class CrossSiteGuard:
    """ASGI middleware against other web sites making the page work: a request the browser
    marks as coming from another site (``Sec-Fetch-Site: cross-site`` or ``same-site``, e.g.
    another app on localhost) or as a no-cors subresource of another origin (an ``<img>``,
    ``<script>`` or no-cors ``fetch``: ``Sec-Fetch-Mode: no-cors``, which the page's own
    JavaScript never sends) is answered 403 before anything is read or computed. Exempt: the
    page itself (``GET /`` and ``/static/``: a static file, and a link from another site must
    open the page). Requests without these headers (scripts, older browsers) pass; the costly
    answers are cached for them (:class:`~teachable.web.page.TeachingPage`)."""

    REFUSED_SITES = {b"cross-site", b"same-site"}

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and not self._exempt(scope.get("path", "")):
            message = self._refusal(_headers(scope))
            if message is not None:
                await error_response(403, "cross-site request refused", message)(
                    scope, receive, send)
                return
        await self.app(scope, receive, send)

    @staticmethod
    def _exempt(path: str) -> bool:
        return path == "/" or path.startswith("/static/")

    def _refusal(self, headers: dict[bytes, bytes]) -> str | None:
        site = headers.get(b"sec-fetch-site", b"").strip().lower()
        mode = headers.get(b"sec-fetch-mode", b"").strip().lower()
        if site in self.REFUSED_SITES:
            return (f"Sec-Fetch-Site: expected a request of this page (same-origin) or one the "
                    f"user made (none), got {site.decode('latin-1')!r}: another web site "
                    f"cannot make this server work")
        if mode == b"no-cors":
            return ("Sec-Fetch-Mode: expected a request of this page's scripts (cors, "
                    "same-origin) or a navigation, got 'no-cors' (an image, script or no-cors "
                    "fetch, which this page never sends)")
        return None


def cookie_value(header: bytes, name: str) -> bytes | None:
    """The raw value of the first cookie called ``name`` in a ``Cookie`` header, or None.

    Lenient, as browsers are: the header is split at ``;``, each part at its first ``=``, and a
    part without a name, without ``=``, with spaces, quotes, JSON or bytes beyond ASCII (other
    apps on the same host set such cookies, and cookies are shared across ports) is skipped,
    never a reason to ignore the rest of the header.
    """
    wanted = name.encode("ascii")
    for part in header.split(b";"):
        key, equals, value = part.partition(b"=")
        if equals and key.strip() == wanted:
            value = value.strip()
            if len(value) >= 2 and value[:1] == value[-1:] == b'"':
                value = value[1:-1]
            return value
    return None


def login_link(url: str, token: str) -> str:
    """``url`` with ``?token=``, the token percent-encoded as UTF-8 (an ASCII link that works
    for any token)."""
    return f"{url}?token={quote(token, safe='')}"


class TokenGuard:
    """ASGI middleware: every request needs the token, as ``Authorization: Bearer <token>``
    (the token's UTF-8 bytes) or as the cookie :data:`TOKEN_COOKIE`, which ``GET /?token=<token>``
    (percent-encoded UTF-8, :func:`login_link`) sets (HttpOnly, SameSite=Strict) before it
    redirects to ``/``; otherwise 401."""

    def __init__(self, app, token: str) -> None:
        if not isinstance(token, str) or len(token) < 8:
            got = f"{len(token)} characters" if isinstance(token, str) else repr(type(token))
            raise ValueError(f"Expected token to be a string of at least 8 characters, got {got}")
        self.app = app
        self.token = token.encode("utf-8")
        # The cookie holds the token percent-encoded: ASCII, whatever the token's characters.
        self.cookie = quote(token, safe="").encode("ascii")

    def _matches(self, value: bytes | None, expected: bytes | None = None) -> bool:
        if value is None:
            return False
        return hmac.compare_digest(value, self.token if expected is None else expected)

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = _headers(scope)
        bearer = headers.get(b"authorization", b"").partition(b"Bearer ")[2]
        held = cookie_value(headers.get(b"cookie", b""), TOKEN_COOKIE)
        if self._matches(bearer) or self._matches(held, self.cookie):
            await self.app(scope, receive, send)
            return
        if scope.get("path") == "/" and self._matches(self._query_token(scope)):
            await self._login(scope, receive, send)
            return
        response = error_response(401, "token required",
                                  "Authorization: expected 'Bearer <token>' (the token given to "
                                  "teachable serve --token) or a page opened at /?token=<token>, "
                                  "got " + ("a wrong token" if bearer or held else "none"),
                                  headers={"WWW-Authenticate": "Bearer"})
        await response(scope, receive, send)

    @staticmethod
    def _query_token(scope) -> bytes | None:
        """The ``token`` of the query string, as the bytes its percent-encoding names (latin-1
        maps each byte to one character and back)."""
        query = scope.get("query_string", b"").decode("latin-1")
        for key, value in parse_qsl(query, keep_blank_values=True, encoding="latin-1"):
            if key == "token":
                return value.encode("latin-1")
        return None

    async def _login(self, scope, receive, send):
        from starlette.responses import RedirectResponse

        response = RedirectResponse("/", status_code=303)
        response.set_cookie(TOKEN_COOKIE, self.cookie.decode("ascii"), httponly=True,
                            samesite="strict", path="/")
        await response(scope, receive, send)
