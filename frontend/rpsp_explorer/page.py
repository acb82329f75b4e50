"""What the browser page tells Python that viser 1.1.1 does not: when it drew its first frame, and its URL.

viser gives Python neither. The websocket is opened at the page's address *without* its query string
(``getDefaultServerFromUrl`` in the client's ``App.tsx`` cuts at ``?``), ``ClientHandle`` carries no URL,
and no message tells Python which tab is open or that a frame was drawn. But the client runs the source of
a ``RunJavascriptMessage`` (``new Function(source)()``, what viser itself uses to load plotly.js), and
answers ``client.local_storage.get_item`` (a ``LocalStorageGetItemRequestMessage``, keys prefixed
``viser-user:``). :class:`PageProbe` sends one small script at connect that writes, under keys of its own
(a random token per page, so two tabs never read each other's):

- ``<token>:href``: ``window.location.href`` (the page's URL with its query), at once;
- ``<token>:frame``: the mark's number (1 for the first) three animation frames after the script ran. Messages are applied inside the
  render loop, in order: the scene messages sent before the script are in the scene when it runs, React
  commits them before the next frame, and that frame draws them (shaders compiled); three frames later the
  script reads one pixel of the 3D canvas, which blocks until the GPU (SwiftShader here) has executed those
  frames, so the mark says the scene sent before it is on the canvas.

Python reads them back with ``local_storage.get_item`` (every 0.4 s: each read makes the page draw a frame, as
any non-GUI message does) and removes them. A share link is then the page's
URL with ``?a=…&alpha=…&job=…`` (:func:`share_url`, :func:`parse_link`).
"""

from __future__ import annotations

import json
import math
import secrets
import time
from urllib.parse import parse_qs, urlencode, urlsplit, urlunsplit

import viser
from viser import _messages

#: localStorage prefix of viser's client (``LOCAL_STORAGE_PREFIX`` in its MessageHandler.tsx)
VISER_PREFIX = "viser-user:"
#: animation frames between the script and the ``frame`` mark
FRAMES = 3
#: Before the mark: wait until the GPU executed the frames (reading one pixel of the 3D canvas's WebGL context
#: blocks until every command before it ran). An animation frame only says the commands were *issued*; with a
#: software renderer (SwiftShader) the GPU process rasterises them seconds later.
SYNC = ("try{let b=null,m=0;for(const c of document.querySelectorAll('canvas')){const a=c.width*c.height;"
        "if(a>m){m=a;b=c;}}const g=b&&(b.getContext('webgl2')||b.getContext('webgl'));"
        "if(g){g.readPixels(0,0,1,1,g.RGBA,g.UNSIGNED_BYTE,new Uint8Array(4));}}catch(e){}")


class PageProbe:
    """The page's URL and first frame, read back through localStorage (see the module's docstring)."""

    def __init__(self, client: viser.ClientHandle):
        self.client = client
        self.token = f"rpsp-page-{secrets.token_hex(8)}"
        self._marks = 0
        self._href: str | None = None

    def send(self) -> None:
        """Queue the script (after whatever the client was sent so far): the page's URL now, the frame mark
        ``FRAMES`` animation frames later."""
        self._mark(href=True)

    def _mark(self, href: bool = False) -> None:
        self._marks += 1
        key = json.dumps(VISER_PREFIX + self.token)
        src = (f"const k={key};" + ("try{localStorage.setItem(k+':href',window.location.href);}catch(e){}"
                                    if href else "")
               + f"let n={FRAMES};const f=()=>{{if(--n>0){{requestAnimationFrame(f);}}else{{{SYNC}"
               f"try{{localStorage.setItem(k+':frame','{self._marks}');}}catch(e){{}}}}}};requestAnimationFrame(f);")
        self.client._websock_connection.queue_message(_messages.RunJavascriptMessage(source=src))
        self.client.flush()

    def _get(self, what: str, timeout: float) -> str | None:
        return self.client.local_storage.get_item(f"{self.token}:{what}", timeout=timeout)

    def wait_first_frame(self, timeout: float, poll_s: float = 0.4, closed=lambda: False) -> bool:
        """Block until the page drew what was sent before the last mark (True), or ``timeout`` s passed, the
        page left (``closed()``) or cannot answer (False)."""
        deadline, want = time.time() + timeout, str(self._marks)
        while time.time() < deadline and not closed():
            try:
                if self._get("frame", timeout=max(0.5, deadline - time.time())) == want:
                    return True
            except (RuntimeError, TimeoutError):
                return False
            time.sleep(poll_s)
        return False

    def settle(self, timeout: float, closed=lambda: False) -> bool:
        """Let the page apply and draw what it was sent so far before more is sent: a new mark, and wait for
        it. Sending a page everything at once freezes it (no frame, no click, no screenshot) for as long as
        its main thread works through it; settling between chunks keeps it drawing."""
        self._mark()
        return self.wait_first_frame(timeout, closed=closed)

    def href(self, timeout: float = 10.0) -> str | None:
        """The page's URL (with its query), or None when the page did not say."""
        if self._href is None:
            try:
                self._href = self._get("href", timeout=timeout)
            except (RuntimeError, TimeoutError):
                return None
        return self._href

    def forget(self) -> None:
        """Remove the page's keys from its localStorage."""
        for what in ("href", "frame"):
            self.client.local_storage.remove_item(f"{self.token}:{what}")


def parse_link(href: str | None) -> dict:
    """The design and job a share link names: ``{"a", "alpha", "job"}`` (each optional) from the URL's
    query ``?a=…&alpha=…&job=…``. Raises ValueError naming the field and the reason for a malformed value
    (a or α given alone, not a number, not finite)."""
    if not href:
        return {}
    q = parse_qs(urlsplit(href).query)
    out: dict = {}
    for name in ("a", "alpha"):
        if name in q:
            raw = q[name][-1]
            try:
                v = float(raw)
            except ValueError:
                raise ValueError(f"link field {name}: {raw!r} is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"link field {name}: {raw!r} is not finite")
            out[name] = v
    if ("a" in out) != ("alpha" in out):
        raise ValueError(f"link field {'alpha' if 'a' in out else 'a'}: missing (a link names a and alpha)")
    if q.get("job", [""])[-1]:
        out["job"] = q["job"][-1]
    return out


def share_url(href: str, a: float, alpha: float, job: str | None = None) -> str:
    """``href`` (the page's URL) with its query replaced by the design (a, α) and the shown front's job."""
    parts = urlsplit(href)
    query = {"a": f"{a:.6g}", "alpha": f"{alpha:.6g}"}
    if job:
        query["job"] = job
    return urlunsplit((parts.scheme, parts.netloc, parts.path or "/", urlencode(query), ""))
