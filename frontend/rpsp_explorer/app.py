"""The viser explorer's server: ``run(api_url, host, port)`` (blocking) and ``build_server`` for tests.

State shared by every browser (the API client, a cache of evaluations, the jobs started from any page) lives
in :class:`~rpsp_explorer.shared.Shared`; everything a user touches (panels, scene, selected design, pose,
motion) is per browser, in a :class:`~rpsp_explorer.session.Session` built in ``@server.on_client_connect``
and closed (its executor shut down) in ``@server.on_client_disconnect``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import viser

from .client import ApiClient
from .session import Session
from .shared import Shared


@dataclass
class ExplorerHandle:
    """What :func:`build_server` returns besides the server: the shared state and the live sessions."""

    server: viser.ViserServer
    shared: Shared
    api: ApiClient
    sessions: dict[int, Session] = field(default_factory=dict)
    url: str = ""

    def stop(self) -> None:
        for s in list(self.sessions.values()):
            s.close()
        self.server.stop()
        self.api.close()


def build_server(api_url: str, host: str = "127.0.0.1", port: int = 8080,
                 token: str | None = None) -> tuple[viser.ViserServer, ExplorerHandle]:
    """Start the viser server (non-blocking) talking to the API at ``api_url``.

    ``token`` (default ``$RPSP_API_TOKEN``) is sent as a bearer token when the API requires one.
    """
    token = token if token is not None else os.environ.get("RPSP_API_TOKEN")
    headers = {"Authorization": f"Bearer {token}"} if token else None
    api = ApiClient(api_url, headers=headers)
    server = viser.ViserServer(host=host, port=port, label="4RPSP+PS explorer", verbose=False)
    server.gui.configure_theme(control_width="large", show_logo=False, show_share_button=False)
    server.gui.main_panel.dock_right()  # a docked panel: the 3D canvas takes the rest of the window
    shared = Shared(api, server)
    handle = ExplorerHandle(server=server, shared=shared, api=api, url=f"http://{host}:{port}")

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        handle.sessions[client.client_id] = Session(shared, client)

    @server.on_client_disconnect
    def _(client: viser.ClientHandle) -> None:
        s = handle.sessions.pop(client.client_id, None)
        if s is not None:
            s.close()

    return server, handle


def run(api_url: str, host: str = "127.0.0.1", port: int = 8080) -> None:
    """Serve the explorer at http://host:port until interrupted (blocking)."""
    server, handle = build_server(api_url, host, port)
    print(f"rpsp explorer: http://{host}:{port}  (API {api_url})", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        handle.stop()
