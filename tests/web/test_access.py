"""Bind policy, Host, Origin and token checks (no sockets)."""

import pytest

from mavhexa.core.dashboard import access
from mavhexa.shell.dashboard import Dashboard
from tests.web.fakesim import FakeSim

PORT = 8765


@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.1.2.3", True), ("localhost", True), ("LOCALHOST", True),
    ("::1", True), ("[::1]", True), ("0.0.0.0", False), ("::", False), ("", False),
    ("192.168.1.5", False), ("example.com", False), ("localhost.example.com", False),
])
def test_is_loopback(host, loopback):
    assert access.is_loopback(host) is loopback


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "", "10.0.0.1", "myhost"])
def test_non_loopback_bind_without_token_is_refused(host):
    with pytest.raises(ValueError, match="token is required"):
        access.check_bind(host, None)
    with pytest.raises(ValueError, match="not a loopback address"):
        Dashboard(FakeSim(), host=host, port=0)
    with pytest.raises(ValueError):
        Dashboard(FakeSim(), host=host, port=0, token="")
    Dashboard(FakeSim(), host=host, port=0, token="s3cret")  # a token makes it acceptable


def check(path="/", token=None, loopback=True, **headers):
    headers.setdefault("Host", f"127.0.0.1:{PORT}")
    return access.check_request(path, headers, PORT, loopback, token)


def test_loopback_requests_from_the_page_or_a_script_pass():
    assert check() is None
    assert check("/ws", Origin=f"http://127.0.0.1:{PORT}") is None
    assert check("/ws", Host=f"localhost:{PORT}", Origin=f"http://localhost:{PORT}") is None
    assert check("/ws", Host=f"[::1]:{PORT}", Origin=f"http://[::1]:{PORT}") is None


@pytest.mark.parametrize("headers, status", [
    ({"Host": f"evil.example:{PORT}"}, 421),                 # DNS rebinding
    ({"Host": "127.0.0.1:9999"}, 421),                      # another port
    ({"Host": "127.0.0.1"}, 421),                           # port 80 implied
    ({"Host": ""}, 421),
    ({"Origin": "http://evil.example"}, 403),
    ({"Origin": f"http://localhost:{PORT}"}, 403),         # Host says 127.0.0.1
    ({"Origin": f"https://127.0.0.1:{PORT}"}, 403),
    ({"Origin": "null"}, 403),
])
def test_foreign_host_or_origin_is_refused(headers, status):
    refusal = check("/ws", **headers)
    assert refusal is not None and refusal.status == status


def test_token_is_needed_for_the_page_and_the_websocket_only():
    host = {"Host": f"10.1.2.3:{PORT}"}
    assert check("/?token=abc", "abc", False, **host) is None
    assert check("/ws?token=abc", "abc", False, **host) is None
    assert check("/ws?x=1&token=abc", "abc", False, **host) is None
    for path in ("/", "/ws", "/?token=abd", "/ws?token=", "/ws?token=abcd"):
        refusal = check(path, "abc", False, **host)
        assert refusal is not None and refusal.status == 401, path
    assert check("/static/app.js", "abc", False, **host) is None  # public package files


def test_dashboard_url_names_the_port_and_the_token():
    assert Dashboard(FakeSim(), port=1234).url == "http://127.0.0.1:1234/"
    assert Dashboard(FakeSim(), port=1234, token="t0k").url == "http://127.0.0.1:1234/?token=t0k"
    assert Dashboard(FakeSim(), host="::1", port=1234).url == "http://[::1]:1234/"


def test_rate_out_of_range_is_refused():
    with pytest.raises(ValueError, match="rate_hz"):
        Dashboard(FakeSim(), port=0, rate_hz=0.0)
