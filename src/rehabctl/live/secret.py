"""The live app's per-run secret: the page and its websocket answer only who has the key.

The live app is a robot's remote control, so it does not answer whoever reaches its port. Each
run draws a key (:func:`new_key`, 192 random bits) and prints the URL with it,
``http://127.0.0.1:8080/?key=KEY``. Every HTTP request and websocket handshake must carry the
key, either as the ``key`` query parameter or as the cookie the first keyed page response sets
(``rehabctl_live_PORT``, HttpOnly, SameSite=Strict: the page's assets and its websocket then
carry it without the key in their URLs). Anything else gets **403 Forbidden** and no scene.
The key is compared in constant time (:func:`hmac.compare_digest`).

viser (1.1) serves the page and the websocket itself, through ``websockets``'
``serve(..., process_request=...)``, and has no option for such a check. :func:`guarded_server`
therefore wraps ``websockets.asyncio.server.serve`` while (and only while) it starts one
:class:`viser.ViserServer`: the wrapper puts the key check in front of viser's own
``process_request``. The hook checks viser's version (:data:`VISER_VERSIONS`): another version
is refused at start, so that an upgrade cannot silently drop the check.
"""

from __future__ import annotations

import contextlib
import hmac
import http
import io
import secrets
import threading
from urllib.parse import parse_qs, urlsplit

from ..errors import RehabctlError

#: viser versions whose server start-up the hook is known to wrap (``major.minor``)
VISER_VERSIONS = ("1.1",)
KEY_PARAM = "key"
_lock = threading.Lock()


def new_key() -> str:
    """A fresh per-run key (URL-safe, 32 characters, 192 bits).

    Returns:
        The key.
    """
    return secrets.token_urlsafe(24)


def cookie_name(port: int) -> str:
    """The cookie that carries the key for the app on ``port``.

    Args:
        port: the app's port.

    Returns:
        The cookie's name.
    """
    return f"rehabctl_live_{int(port)}"


def _cookies(header: str | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for part in (header or "").split(";"):
        name, sep, value = part.strip().partition("=")
        if sep:
            out[name] = value
    return out


def authorised(path: str, cookie_header: str | None, key: str, port: int) -> tuple[bool, bool]:
    """Whether a request may pass, and whether it carried the key in its URL.

    Args:
        path: the request's path with its query.
        cookie_header: its ``Cookie`` header.
        key: the run's key.
        port: the app's port (names the cookie).

    Returns:
        (authorised, by the query parameter).
    """
    q = parse_qs(urlsplit(path).query).get(KEY_PARAM, [])
    if any(hmac.compare_digest(v.encode(), key.encode()) for v in q):
        return True, True
    c = _cookies(cookie_header).get(cookie_name(port))
    return (c is not None and hmac.compare_digest(c.encode(), key.encode())), False


def _guard(inner, key: str):
    """A ``process_request`` that checks the key, then runs viser's (``inner``)."""

    def process_request(connection, request):
        port = connection.local_address[1]
        ok, by_query = authorised(request.path, request.headers.get("Cookie"), key, port)
        if not ok:
            return connection.respond(
                http.HTTPStatus.FORBIDDEN,
                "rehabctl live: forbidden. Open the URL the app printed (it carries ?key=).\n",
            )
        response = inner(connection, request) if inner is not None else None
        if response is not None and by_query:
            response.headers["Set-Cookie"] = (
                f"{cookie_name(port)}={key}; Path=/; HttpOnly; SameSite=Strict"
            )
        return response

    return process_request


def check_viser_version() -> str:
    """viser's version, if the hook supports it.

    Returns:
        The version string.

    Raises:
        RehabctlError: the key check is not written for this viser version.
    """
    import viser

    version = getattr(viser, "__version__", "?")
    if ".".join(version.split(".")[:2]) not in VISER_VERSIONS:
        raise RehabctlError(
            f"viser {version}: the live app's key check is written for viser "
            f"{', '.join(VISER_VERSIONS)} (rehabctl.live.secret); install one of those"
        )
    return version


def guarded_server(host: str, port: int, key: str, **options):
    """A :class:`viser.ViserServer` whose page and websocket require ``key`` (module doc).

    Args:
        host: the address to serve on.
        port: the port (viser moves on if it is taken).
        key: the run's key (:func:`new_key`).
        **options: passed to :class:`viser.ViserServer`.

    Returns:
        The started server.
    """
    import viser
    import websockets.asyncio.server as ws_server

    check_viser_version()
    if not isinstance(key, str) or len(key) < 16:
        raise RehabctlError("'key' must be a string of at least 16 characters")
    with _lock:
        original = ws_server.serve
        used = []

        def serve(*args, **kwargs):
            kwargs["process_request"] = _guard(kwargs.get("process_request"), key)
            used.append(True)
            return original(*args, **kwargs)

        ws_server.serve = serve
        # viser prints its own banner with the URL *without* the key (a click on it is
        # refused, 403): the banner is kept off the terminal, the app prints the keyed URL
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                server = viser.ViserServer(host=host, port=port, **options)
        finally:
            ws_server.serve = original
    if not used:
        server.stop()
        raise RehabctlError("viser started without the key check (rehabctl.live.secret)")
    return server


__all__ = ["KEY_PARAM", "authorised", "cookie_name", "guarded_server", "new_key"]
