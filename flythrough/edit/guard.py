"""Who may talk to the editor: the browser the user opened with the printed address, no web page and no other
local user.

viser accepts a websocket from any page (a site open in the user's browser could read the scene and press Save:
cross-site WebSocket hijacking) and from any process of the machine. As Jupyter does, the editor makes a random
token per session and prints (and opens) its address with ``?token=``. The page request carrying it gets the
token back as an ``HttpOnly; SameSite=Strict`` cookie (the viser client opens its websocket without the page's
query); the websocket handshake is refused (403) unless its Origin is the editor's own address and it carries
the cookie. The check wraps the request hook viser gives ``websockets``' server while the server starts.
"""

from __future__ import annotations

import contextlib
import hashlib
import http
import secrets
import socket
from collections.abc import Callable, Iterator
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

from flythrough.errors import InputError

#: What a refused request is told.
REFUSED = "flythrough edit: open the address the editor printed (it carries this session's token)\n"


def new_token() -> str:
    """A session token: 128 random bits, URL-safe."""
    return secrets.token_urlsafe(16)


def check_address(host: str, port: int) -> None:
    """Refuse, before viser starts (whose server thread would die with a traceback and leave the editor running
    with nothing served), a port outside 0..65535, a host that does not resolve and a port already in use."""
    where = f"cannot serve the editor on {host}:{port}"
    if not 0 <= port <= 65535:
        raise InputError(f"{where}: a port is a number from 0 to 65535")
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError, ValueError) as error:
        raise InputError(f"{where}: {getattr(error, 'strerror', None) or error}") from None
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server will
        try:
            probe.bind(address)
        except OSError as error:
            reason = "the port is in use (pick another with --port)" if error.errno == 98 else error.strerror
            raise InputError(f"{where}: {reason or error}") from None


def _guarded(process_request: Callable | None, token: str, cookie: str) -> Callable:
    """viser's request hook wrapped: the handshake and page checks of the module's docstring."""

    def process(connection: Any, request: Any) -> Any:
        headers = request.headers
        try:
            jar = SimpleCookie(headers.get("Cookie", ""))
        except CookieError:
            jar = SimpleCookie()
        has_cookie = cookie in jar and secrets.compare_digest(jar[cookie].value, token)
        if headers.get("Upgrade", "").lower() == "websocket":
            origin, host = headers.get("Origin"), headers.get("Host")
            if not (has_cookie and host and origin in (f"http://{host}", f"https://{host}")):
                return connection.respond(http.HTTPStatus.FORBIDDEN, REFUSED)
            return None  # the handshake goes on
        split = urlsplit(request.path)
        given = parse_qs(split.query).get("token", [""])[0]
        good = secrets.compare_digest(given, token)
        if split.path in ("", "/", "/index.html") and not (good or has_cookie):
            return connection.respond(http.HTTPStatus.FORBIDDEN, REFUSED)
        response = process_request(connection, request) if process_request is not None else None
        if good and response is not None:
            response.headers["Set-Cookie"] = f"{cookie}={token}; HttpOnly; SameSite=Strict; Path=/"
        return response

    return process


def serve(viser: Any, host: str, port: int) -> tuple[Any, str]:
    """viser's server on ``host:port`` behind the guard, and its session token (for the address printed);
    InputError naming the address when it cannot serve there."""
    check_address(host, port)
    token = new_token()
    try:
        with _guarding(token):
            server = viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as error:
        raise InputError(f"cannot serve the editor on {host}:{port}: {error.strerror or error}") from None
    return server, token


@contextlib.contextmanager
def _guarding(token: str) -> Iterator[None]:
    """While viser's server starts (it calls ``websockets.asyncio.server.serve`` before its constructor returns),
    every server it starts gets the guarded request hook. The cookie is named after the token's hash: cookies
    are not kept per port, so two editors of one machine must not overwrite each other's."""
    import websockets.asyncio.server as server

    cookie = "flythrough-edit-" + hashlib.sha256(token.encode()).hexdigest()[:12]

    original = server.serve

    def serve(*args: Any, process_request: Callable | None = None, **kwargs: Any) -> Any:
        return original(*args, process_request=_guarded(process_request, token, cookie), **kwargs)

    server.serve = serve
    try:
        yield
    finally:
        server.serve = original
