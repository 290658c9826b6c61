"""Many dashboard connections: beyond MAX_CLIENTS each is refused cleanly, the others go on."""

from __future__ import annotations

import time

import pytest
from websockets.exceptions import InvalidStatus

from mavhexa.web import server
from tests.web.fakesim import SimThread
from tests.web.test_server import T, frames_for, next_message, stalled_client, ws_connect


def test_connections_beyond_the_limit_are_refused_and_the_others_go_on():
    with SimThread() as st, ws_connect(st) as reader:
        idle = [stalled_client(st.dash.port) for _ in range(server.MAX_CLIENTS - 1)]
        try:
            for _ in range(3):
                with pytest.raises(InvalidStatus) as refused:
                    ws_connect(st)
                assert refused.value.response.status_code == 503
            assert len(frames_for(reader, 0.5)) > 20  # the connected ones go on
            idle.pop().close()
            deadline = time.monotonic() + T
            while True:  # the server sees the close within a few loop turns
                try:
                    with ws_connect(st) as again:
                        assert next_message(again)["type"] == "hello"
                    break
                except InvalidStatus:
                    assert time.monotonic() < deadline, "a freed place was never offered again"
                    time.sleep(0.01)
        finally:
            for s in idle:
                s.close()
