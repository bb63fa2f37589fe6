"""The live app's per-run secret (rehabctl.live.secret): the page, its assets and its websocket
answer only requests that carry the run's key (the ``key`` query parameter, or the cookie the
keyed page sets); everything else is 403 Forbidden. Checked with plain HTTP and websocket
clients against the running app (sim:point)."""

from __future__ import annotations

import re
import urllib.error
import urllib.request

import pytest
import viser
import websockets.exceptions
import websockets.sync.client

from live_browser import free_port
from rehabctl.errors import RehabctlError
from rehabctl.live.secret import authorised, cookie_name, guarded_server, new_key


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    from rehabctl.live.app import LiveApp
    from rehabctl.live.loop import LoopProcess

    loop = LoopProcess("point", realtime=False)
    a = LiveApp(loop, "127.0.0.1", free_port(), tmp_path_factory.mktemp("live"))
    yield a
    a.close()


def get(url: str, cookie: str | None = None) -> tuple[int, dict, bytes]:
    req = urllib.request.Request(url, headers={"Cookie": cookie} if cookie else {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def test_the_url_carries_a_fresh_key(app):
    assert re.fullmatch(r"http://127\.0\.0\.1:\d+/\?key=[A-Za-z0-9_-]{32}", app.url)
    assert new_key() != new_key()


def test_the_page_without_the_key_is_forbidden(app):
    for url in (app.base_url + "/", app.base_url + "/?key=wrong" + "x" * 27, app.base_url):
        code, _, body = get(url)
        assert code == 403, url
        assert b"forbidden" in body
    code, _, _ = get(app.base_url + "/", cookie=f"{cookie_name(1)}={app.key}")  # other port's
    assert code == 403


def test_the_page_with_the_key_is_served_and_sets_the_cookie(app):
    code, headers, body = get(app.url)
    assert code == 200 and b"<html" in body.lower()
    port = int(app.base_url.rsplit(":", 1)[1])
    cookie = headers.get("Set-Cookie", "")
    assert cookie.startswith(f"{cookie_name(port)}={app.key};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    # a reload (or an asset) then passes with the cookie alone, and sets no new cookie
    code, headers, _ = get(app.base_url + "/", cookie=f"{cookie_name(port)}={app.key}")
    assert code == 200 and "Set-Cookie" not in headers


def test_a_websocket_without_the_key_is_refused(app):
    ws = app.base_url.replace("http://", "ws://")
    proto = [f"viser-v{viser.__version__}"]
    with pytest.raises(websockets.exceptions.InvalidStatus) as err:
        websockets.sync.client.connect(ws + "/", subprotocols=proto, open_timeout=10)
    assert err.value.response.status_code == 403
    n0 = len(app.server.get_clients())
    with websockets.sync.client.connect(
        f"{ws}/?key={app.key}", subprotocols=proto, open_timeout=10
    ) as conn:
        assert conn.subprotocol == proto[0]
        conn.recv(timeout=10)  # the scene's first messages arrive
    assert n0 == 0


def test_authorised_compares_query_and_cookie():
    key = new_key()
    assert authorised(f"/?key={key}", None, key, 8080) == (True, True)
    assert authorised("/", f"a=b; {cookie_name(8080)}={key}", key, 8080) == (True, False)
    assert authorised("/", f"{cookie_name(8081)}={key}", key, 8080) == (False, False)
    assert authorised("/?key=", None, key, 8080) == (False, False)


def test_a_short_key_is_refused():
    with pytest.raises(RehabctlError, match="'key'"):
        guarded_server("127.0.0.1", free_port(), "short")


def test_viser_prints_no_url_without_the_key(capfd):
    """viser's own banner gives the bare URL, which the page refuses (403): it is kept off the
    terminal, where the app prints the URL with the key."""
    port = free_port()
    server = guarded_server("127.0.0.1", port, new_key(), verbose=False)
    try:
        out = capfd.readouterr().out
        assert f"127.0.0.1:{port}" not in out, out
    finally:
        server.stop()
