"""A Zenoh router run by the Zenoh library in router mode (no ``zenohd`` needed)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from pathlib import Path

from replay.zenoh_io import DEFAULT_ENDPOINT, ZenohSettings, open_session


def router_settings(
    listen: Sequence[str] | None, config_file: str | Path | None = None
) -> ZenohSettings:
    """Router mode; listens on ``listen``, else on the config's endpoints, else the default."""
    endpoints = tuple(listen or ()) or (() if config_file else (DEFAULT_ENDPOINT,))
    return ZenohSettings(
        "router", listen=endpoints, config_file=str(config_file) if config_file else None
    )


def run_router(
    settings: ZenohSettings, stop: threading.Event, say: Callable[[str], None] = print
) -> None:
    """Serve until ``stop`` is set."""
    session = open_session(settings)
    try:
        where = ", ".join(settings.listen) or "the endpoints of " + str(settings.config_file)
        say(f"zenoh router {session.info.zid()} listening on {where}")
        # A signal taken by one of Zenoh's threads runs its Python handler only when the
        # main thread next runs: it must not block for good.
        while not stop.wait(0.2):
            pass
    finally:
        session.close()
