"""The Share tab: a link that opens the explorer on the selected design and the shown front
(``?a=…&alpha=…&job=…``, read back by :mod:`rpsp_explorer.page`), and downloads of the shown front and of the
selected design's numbers (its evaluation and its sizing against the last checked spec) and of the design
map's grid, as CSV or JSON
(:mod:`rpsp_explorer.export`)."""

from __future__ import annotations

import json

from viser import _messages

from .. import export
from ..page import share_url
from .common import Panel


class SharePanel(Panel):
    """The share link and the download buttons."""

    def build(self) -> None:
        g = self.gui
        g.add_markdown("**Share link**: opens the explorer on the selected design and the shown front.")
        g.add_button("Make share link").on_click(lambda _: self.run(self.make_link))
        self.txt_link = g.add_text("Link", "", hint="Copy it; the browser's address bar shows it too.")
        g.add_markdown("**Downloads**")
        self.bg_front = g.add_button_group("Shown front", ["CSV", "JSON"])
        self.bg_front.on_click(lambda e: self.run(self.download_front, e.target.value.lower()))
        self.bg_design = g.add_button_group("Selected design", ["CSV", "JSON"])
        self.bg_design.on_click(lambda e: self.run(self.download_design, e.target.value.lower()))
        self.bg_map = g.add_button_group("Design map grid", ["CSV", "JSON"])
        self.bg_map.on_click(lambda e: self.run(self.download_map, e.target.value.lower()))
        self.md_share = g.add_markdown("_The design's file holds its evaluation, and its sizing per duty cycle "
                                       "and per leg once it was checked against a spec (Spec tab)._")

    # ---- the link --------------------------------------------------------------------------------------
    def shown_job(self) -> dict | None:
        """The job whose front is shown (its id, kind, algorithm), or None."""
        front = self.session.panels.front
        job_id = front._job_labels.get(front.dd_job.value)
        if not job_id:
            return None
        return dict(self.shared.job_info(job_id), id=job_id)

    def make_link(self) -> str:
        href = self.session.page.href()
        if not href:
            raise ValueError("the page did not tell its address: no link")
        job = self.shown_job()
        url = share_url(href, self.state.a, self.state.alpha, job["id"] if job else None)
        self.txt_link.value = url
        # the address bar shows the link too (no reload: history.replaceState)
        self.client._websock_connection.queue_message(_messages.RunJavascriptMessage(
            source=f"window.history.replaceState(null, '', {json.dumps(url)});"))
        self.md_share.content = f"Link to a = {self.state.a:g}, α = {self.state.alpha:g}" + (
            f" on the front of job `{job['id'][:8]}`." if job else ".")
        return url

    # ---- downloads -------------------------------------------------------------------------------------
    def _send(self, name: str, data: bytes) -> None:
        export.send(self.client, name, data)
        self.md_share.content = f"Sent `{name}` ({len(data):,} bytes)."

    def download_front(self, fmt: str) -> None:
        st = self.state
        self._send(*export.front_export(list(st.front), self.shown_job(), st.front_title, fmt))

    def download_map(self, fmt: str) -> None:
        panel = vars(self.session.panels).get("map")
        self._send(*export.map_export(getattr(getattr(panel, "plane", None), "grid", None), fmt))

    def download_design(self, fmt: str) -> None:
        st = self.state
        design = st.design()
        design_panel = self.session.panels.design
        ev = dict(design_panel.evaluate(st.a, st.alpha), resolution=design_panel.resolution)  # cached: shown
        check = getattr(vars(self.session.panels).get("spec"), "last_check", None)
        if check and (check["design"].get("a"), check["design"].get("alpha")) != (st.a, st.alpha):
            check = None  # checked another design
        self._send(*export.design_export(design, ev, check, fmt))
