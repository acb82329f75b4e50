"""The reproduction report (rpsp.report.reproduce, issue 7): quick mode end to end, and the CLI."""

from __future__ import annotations

import time
from html.parser import HTMLParser
from pathlib import Path

import pytest

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class _Collect(HTMLParser):
    """<img src>, and the <tr class="design-row" data-key> rows of every table by table id."""

    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.rows: dict[str, list[str]] = {}
        self._table: str | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a["src"])
        elif tag == "table":
            self._table = a.get("id")
            self.rows.setdefault(self._table, [])
        elif tag == "tr" and a.get("class") == "design-row" and self._table:
            self.rows[self._table].append(a.get("data-key"))

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None


def _check_png(path: Path) -> None:
    assert path.is_file(), path
    data = path.read_bytes()
    assert len(data) > 1000, path
    assert data[:8] == PNG_SIGNATURE, path


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    calls: list[tuple[float, str]] = []
    from rpsp.report import reproduce

    t0 = time.perf_counter()
    result = reproduce(out, quick=True, progress=lambda f, m: calls.append((f, m)))
    return out, result, calls, time.perf_counter() - t0


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_quick_report_files_and_tables(quick_report):
    out, result, calls, wall = quick_report
    index = out / "index.html"
    assert index.is_file() and Path(result["index"]) == index
    text = index.read_text(encoding="utf-8")
    p = _Collect()
    p.feed(text)
    # every referenced figure exists and is a non-empty PNG; the figures the brief asks for are there
    assert len(p.images) >= 12
    for src in p.images:
        assert not src.startswith(("http:", "https:", "/")), src
        _check_png(out / src)
    for key in ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "fig11", "fig12", "fig13", "fig14"):
        assert key in result["figures"]
        _check_png(Path(result["figures"][key]))
    # Table I: the five designs under each parameter set; Table II: the two MOGEO designs
    five = ["mogeo_1", "mogeo_2", "mopso_1", "mopso_2", "non_optimal"]
    for tid in ("table1-paper", "table1-default", "table1-default_nokci"):
        assert sorted(p.rows[tid]) == sorted(five), tid
    assert p.rows["table2"] == ["mogeo_1", "mogeo_2"]
    # the paper's printed numbers are quoted
    for printed in ("284.41", "139.6", "1.395", "64.70", "39.50", "220.7", "-176.4", "588.6", "-450.9"):
        assert printed in text
    # summary.md with both tables, and results.json
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert summary.count("| 1st optimal design by MOGEO |") == 3
    assert "| The 2nd optimal design" in summary
    assert (out / "results.json").is_file()
    # progress: non-decreasing fractions in [0, 1], ending at 1
    fr = [f for f, _ in calls]
    assert fr and fr[-1] == 1.0
    assert all(0.0 <= a <= b <= 1.0 for a, b in zip(fr, fr[1:]))
    assert wall < 120, f"quick report took {wall:.0f} s"


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_quick_report_numbers(quick_report):
    out, result, _, _ = quick_report
    import json

    R = json.loads((out / "results.json").read_text(encoding="utf-8"))
    t1 = R["table1"]["configs"]
    # preset paper: KCI >= 0.3 empties every Table I design; default: only the reference design is empty
    assert all(r["empty"] for r in t1["paper"]["rows"].values())
    assert t1["default"]["rows"]["non_optimal"]["empty"] and t1["default"]["eta_note"]
    assert not any(t1["default"]["rows"][n]["empty"] for n in ("mogeo_1", "mogeo_2", "mopso_1", "mopso_2"))
    nk = t1["default_nokci"]["rows"]
    assert all(nk[n]["eta_V"] is not None for n in ("mogeo_1", "mogeo_2", "mopso_1", "mopso_2"))
    # the reference design has the largest V_T and Γ_pt of the five (docs/model.md, "Orders of magnitude")
    assert max(nk, key=lambda n: nk[n]["volume"]) == "non_optimal"
    assert max(nk, key=lambda n: nk[n]["gamma_pt"]) == "non_optimal"
    # h = 1 m is outside every workspace
    assert R["heave"]["h_min"] > 1.2 and R["heave"]["h_max"] <= 2.2 + 1e-9
    assert all(v["n_feasible"] == 0 for v in R["heave"]["per_design"].values())
    # singular instant of (0.96, 0.69); power balance; power far below Table II
    d2 = R["dynamics"]["designs"]["mogeo_2"]
    assert len(d2["singular_times"]) == 1 and abs(d2["singular_times"][0] - 0.5594) < 1e-3
    assert R["dynamics"]["designs"]["mogeo_1"]["singular_times"] == []
    for n in ("mogeo_1", "mogeo_2"):
        d = R["dynamics"]["designs"][n]
        assert d["balance_max_abs"] < 1e-2 * d["P_max_abs"]
        assert d["power_max"] < float(d["paper"]["p_max"])
    # open-loop divergence rate of the replay: a few per second
    assert 1.0 < R["forward"]["perturbed"]["fit"]["rate"] < 10.0
    if R["mujoco"]["available"]:
        for v in R["mujoco"]["designs"].values():
            assert v["max_rel"] < 1e-6
    assert len(result["findings"]) >= 12


# The console script (`rpsp reproduce --quick`: what it prints, its progress bar, the links of the HTML it
# writes) is tested in tests/docs/test_links.py, on one CLI run.
