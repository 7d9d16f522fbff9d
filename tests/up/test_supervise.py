"""``twin up`` awaits its services on their liveliness tokens, against a real router."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from replay.topics import alive_key
from replay.zenoh_io import ZenohSettings, free_endpoint, open_session
from twin.up.settings import UpError
from twin.up.supervise import Child, wait_services


def test_a_service_comes_up_with_its_token_and_one_without_is_named(
    zenoh_router: str, tmp_path: Path
) -> None:
    session = open_session(ZenohSettings("client", connect=(zenoh_router,)))
    # a live process that never holds the token it is awaited on
    child = Child("twin", ["router", "--listen", free_endpoint()], tmp_path)
    try:
        token = session.liveliness().declare_token(alive_key("upwait", "alerts"))
        wait_services(session, "upwait", {"alerts": child}, 10.0, threading.Event())
        token.undeclare()
        with pytest.raises(UpError) as err:
            wait_services(session, "upwait", {"twin": child}, 1.0, threading.Event())
        assert str(err.value).startswith(
            "twin did not come up within 1 s (no liveliness token drill/upwait/alive/twin)"
        )
        child.kill()
        with pytest.raises(UpError, match=r"^twin exited \(code -9\) before it was ready"):
            wait_services(session, "upwait", {"twin": child}, 10.0, threading.Event())
    finally:
        child.kill()
        session.close()
