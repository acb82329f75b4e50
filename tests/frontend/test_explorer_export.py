"""Sharing and export (issue 15 item 6): the CSV/JSON writers, the share link's parser, and in a real
browser (Debian's Chromium via Playwright) against the real API: a link ``?a=…&alpha=…&job=…`` opens the
explorer on that design and that job's front, "Make share link" gives that link back (and puts it in the
address bar), and the Share tab's downloads hold the shown front and the selected design's evaluation as
the API returns them."""

from __future__ import annotations

import csv
import io
import json
import math
import re
import time

import httpx
import pytest
from rpsp_explorer import export
from rpsp_explorer.page import parse_link, share_url

from tests._support import wait_job

from .browser_support import new_page, new_session

# ---- no browser ----------------------------------------------------------------------------------------


def test_csv_flattens_nested_values_and_reads_back_the_same_numbers():
    rows = [{"a": 0.83, "alpha": 0.46, "force_peak": [1.5, 2.25, None, float("nan")], "env": {"ok": True}},
            {"a": 1 / 3, "alpha": 0.5, "extra": "x,y"}]
    text = export.csv_bytes(rows).decode()
    got = list(csv.DictReader(io.StringIO(text)))
    assert list(got[0]) == ["a", "alpha", "force_peak.1", "force_peak.2", "force_peak.3", "force_peak.4",
                            "env.ok", "extra"]
    assert float(got[1]["a"]) == 1 / 3  # repr: 17 digits, the same float back
    assert got[0]["force_peak.2"] == "2.25" and got[0]["force_peak.3"] == "" and got[0]["force_peak.4"] == ""
    assert got[1]["extra"] == "x,y" and got[1]["force_peak.1"] == ""


def test_json_has_null_for_non_finite_and_plain_numbers():
    import numpy as np

    data = json.loads(export.json_bytes({"v": np.float64(0.5), "bad": float("inf"), "arr": np.arange(3)}))
    assert data == {"v": 0.5, "bad": None, "arr": [0, 1, 2]}


def test_front_export_orders_columns_and_refuses_empty_front():
    front = [{"gamma_pt": 4.7, "inv_volume": 43.6, "alpha": 0.46, "a": 0.83, "kci_max": 0.3}]
    name, data = export.front_export(front, {"id": "0123456789abcdef", "kind": "sweep"}, "t", "csv")
    assert name == "front_sweep_01234567.csv"
    assert data.decode().splitlines()[0] == "a,alpha,inv_volume,gamma_pt,kci_max"
    with pytest.raises(ValueError, match="no front is shown"):
        export.front_export([], None, None, "csv")
    with pytest.raises(ValueError, match="format: 'xml'"):
        export.front_export(front, None, None, "xml")


def test_design_export_one_row_per_duty_cycle():
    check = {"design": {"a": 0.83, "alpha": 0.46}, "spec": {"envelope": {}},
             "result": {"meets_spec": False, "reasons": ["r1"],
                        "duty_cycles": [{"name": "c1", "force_peak": [1, 2, 3, 4]}, {"name": "c2"}]}}
    name, data = export.design_export({"a": 0.83, "alpha": 0.46}, {"inv_volume": 40.0}, check, "csv")
    rows = list(csv.DictReader(io.StringIO(data.decode())))
    assert name == "design_a0.83_alpha0.46.csv"
    assert [r["cycle.name"] for r in rows] == ["c1", "c2"]
    assert rows[0]["cycle.force_peak.4"] == "4" and rows[1]["cycle.force_peak.4"] == ""
    assert all(r["check.meets_spec"] == "False" and r["evaluate.inv_volume"] == "40.0" for r in rows)


def test_map_export_one_row_per_cell():
    import numpy as np
    from rpsp_explorer.design_map import MapGrid

    rows = [[{"a": a, "alpha": al, "inv_volume": 10 * a + al, "empty": False} for al in (0.2, 0.4)]
            for a in (0.6, 0.9, 1.2)]
    grid = MapGrid(np.array([0.6, 0.9, 1.2]), np.array([0.2, 0.4]), rows, job_id="abcdef0123")
    name, data = export.map_export(grid, "csv")
    got = list(csv.DictReader(io.StringIO(data.decode())))
    assert name == "map_a_alpha_3x2_coarse_abcdef01.csv" and len(got) == 6
    assert list(got[0])[:4] == ["i", "j", "a", "alpha"]
    assert (got[3]["i"], got[3]["j"], float(got[3]["a"]), float(got[3]["inv_volume"])) == ("1", "1", 0.9, 9.4)
    doc = json.loads(export.map_export(grid, "json")[1])
    assert doc["xs"] == [0.6, 0.9, 1.2] and doc["rows"][2][1]["inv_volume"] == 12.4
    with pytest.raises(ValueError, match="no design map is shown"):
        export.map_export(None, "csv")


def test_parse_link_fields_and_reasons():
    assert parse_link("http://h:1/?a=0.9&alpha=0.6&job=abc") == {"a": 0.9, "alpha": 0.6, "job": "abc"}
    assert parse_link("http://h:1/") == {} and parse_link(None) == {}
    with pytest.raises(ValueError, match="link field a: 'x' is not a number"):
        parse_link("http://h/?a=x&alpha=0.5")
    with pytest.raises(ValueError, match="link field alpha: missing"):
        parse_link("http://h/?a=0.9")
    with pytest.raises(ValueError, match="link field alpha: 'nan' is not finite"):
        parse_link("http://h/?a=0.9&alpha=nan")
    assert share_url("http://h:8080/?old=1#x", 0.9, 0.6, "j1") == "http://h:8080/?a=0.9&alpha=0.6&job=j1"


# ---- in the browser ------------------------------------------------------------------------------------


def run_sweep(api_url: str) -> tuple[str, list[dict]]:
    """A 3×3 coarse sweep through the API; (job id, its Pareto front)."""
    body = {"kind": "sweep", "n_a": 3, "n_alpha": 3, "resolution": "coarse",
            "bounds": {"a": [0.6, 1.2], "alpha": [0.2, 1.2]}}
    r = httpx.post(f"{api_url}/api/v1/jobs", json=body, timeout=30)
    assert r.status_code in (200, 201, 202), r.text
    job_id = r.json()["id"]
    with httpx.Client(base_url=api_url, timeout=30) as api:
        st = wait_job(api, job_id, timeout=300, poll=0.5)
    assert st["status"] == "succeeded", st
    res = httpx.get(f"{api_url}/api/v1/jobs/{job_id}/result", timeout=30).json()
    front = [p for p in res["pareto"] if p.get("inv_volume") is not None]
    assert front
    return job_id, front


def wait_for(cond, timeout: float, what: str):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout:.0f} s: {what}")


def newest(explorer, before: set):
    """The newest session that was not there before (a page whose websocket dropped under load reconnects
    as a new session), or None."""
    new = [s for cid, s in list(explorer.sessions.items()) if cid not in before]
    return new[-1] if new else None


@pytest.mark.browser
@pytest.mark.timeout(1200)
def test_link_opens_design_and_downloads_hold_what_is_shown(browser, explorer, api_url, shots_dir):
    job_id, front = run_sweep(api_url)
    a, alpha = 0.9, 0.6
    page = new_page(browser, accept_downloads=True)
    ctx, errors = page.context, page.console_errors
    try:
        before = set(explorer.sessions)
        page.goto(f"{explorer.url}/?a={a}&alpha={alpha}&job={job_id}")
        new_session(explorer, before)

        def opened():
            s = newest(explorer, before)
            return s if s is not None and (s.state.a, s.state.alpha) == (a, alpha) and job_id[:8] in (
                s.state.front_title or "") else None
        # the link's design is selected and its job's front is shown
        seen: set = set()

        def opened_or_note():
            cur = newest(explorer, before)
            if cur is not None:
                seen.add(id(cur))
            return opened()
        try:
            s = wait_for(opened_or_note, 420, "the link's design and front")
        except AssertionError:
            cur = newest(explorer, before)
            raise AssertionError(f"the link was not opened in 420 s: {len(seen)} session(s) seen; newest: "
                                 f"a={cur.state.a if cur else None}, front {cur.state.front_title if cur else None!r}, "
                                 f"link {getattr(cur, 'link', None)}, timings "
                                 f"{ {k: v for k, v in cur.state.timings.items() if isinstance(v, float)} if cur else None}"
                                 ) from None
        st = s.state
        assert [(p["a"], p["alpha"]) for p in st.front] == [(p["a"], p["alpha"]) for p in front]
        # the page shows it: the a slider's box and the shown front's label
        page.get_by_role("tab", name="Share").click()
        # "Make share link" gives the same link back, and the address bar shows it
        page.get_by_role("button", name="Make share link").click()
        link = wait_for(lambda: s.panels.share.txt_link.value, 60, "the share link")
        assert parse_link(link) == {"a": a, "alpha": alpha, "job": job_id}
        wait_for(lambda: "job=" in page.url, 30, f"the address bar to show the link (now {page.url})")
        assert parse_link(page.url) == {"a": a, "alpha": alpha, "job": job_id}

        def download(group: str, fmt: str) -> tuple[str, bytes]:
            box = page.get_by_text(group, exact=True).locator("xpath=ancestor::div[.//button][1]")
            with page.expect_download(timeout=60_000) as info:
                box.get_by_role("button", name=fmt, exact=True).click()
            d = info.value
            return d.suggested_filename, open(d.path(), "rb").read()

        # the shown front: CSV and JSON rows are the job's Pareto front as the API returns it
        name, data = download("Shown front", "CSV")
        assert name == f"front_sweep_{job_id[:8]}.csv"
        rows = list(csv.DictReader(io.StringIO(data.decode())))
        assert len(rows) == len(front)
        for r, p in zip(rows, front):
            for k in ("a", "alpha", "inv_volume", "gamma_pt"):
                assert float(r[k]) == p[k], (k, r[k], p[k])
        name, data = download("Shown front", "JSON")
        doc = json.loads(data)
        assert name.endswith(".json") and doc["job"] == job_id and doc["points"] == front
        # the selected design: its evaluation as POST /designs/evaluate answers it (the panel's resolution)
        ev = httpx.post(f"{api_url}/api/v1/designs/evaluate", json={"design": st.design(),
                        "resolution": s.panels.design.resolution}, timeout=120).json()
        name, data = download("Selected design", "JSON")
        doc = json.loads(data)
        assert name == "design_a0.9_alpha0.6.json"
        assert doc["design"]["a"] == a and doc["design"]["alpha"] == alpha
        for k in ("inv_volume", "gamma_pt", "volume"):
            if ev.get(k) is not None:
                assert doc["evaluation"][k] == pytest.approx(ev[k], rel=1e-12), k
        name, data = download("Selected design", "CSV")
        (row,) = list(csv.DictReader(io.StringIO(data.decode())))
        assert float(row["a"]) == a and float(row["evaluate.inv_volume"]) == pytest.approx(ev["inv_volume"])
        page.screenshot(path=str(shots_dir / "export_share.png"))
        assert not errors, errors
    finally:
        ctx.close()


@pytest.mark.browser
@pytest.mark.timeout(600)
def test_malformed_link_is_announced_and_the_default_design_kept(browser, explorer):
    page = new_page(browser)
    try:
        before = set(explorer.sessions)
        page.goto(f"{explorer.url}/?a=abc&alpha=0.5")
        new_session(explorer, before)
        page.get_by_text(re.compile(r"link field a: 'abc' is not a number")).first.wait_for(timeout=300_000)
        s = newest(explorer, before)
        assert (s.state.a, s.state.alpha) == (0.83, 0.46)
        assert any("link field a" in n for n in s.state.notices)
        assert not page.console_errors, page.console_errors
    finally:
        page.context.close()


def test_link_values_round_trip_through_share_url():
    url = share_url("http://127.0.0.1:8080/", 0.83, math.pi / 4)
    got = parse_link(url)
    assert got["a"] == 0.83 and got["alpha"] == pytest.approx(math.pi / 4, rel=1e-6)
