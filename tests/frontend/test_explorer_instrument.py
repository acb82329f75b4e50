"""The explorer as a design instrument, without a browser (issue 15): the default front, the motion's
violation intervals, tick values, Table I labels, typed values out of range, why a leg is red, the ± of an
evaluation, and the coalescing of a dragged slider (the newest value wins, one request at a time, refined at
rest). The browser tests (test_explorer_browser.py) check the same on the page."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest
from rpsp.model import make_model
from rpsp_explorer.client import ApiError
from rpsp_explorer.drawing import nice_ticks
from rpsp_explorer.panels.common import out_of_range
from rpsp_explorer.panels.design import pm
from rpsp_explorer.panels.motion import violation_summary
from rpsp_explorer.panels.pose import bad_legs, leg_reasons
from rpsp_explorer.plots import label_positions
from rpsp_explorer.shared import Shared
from rpsp_explorer.state import Latest, SessionState


# ---- the default front ---------------------------------------------------------------------------------
class FakeApi:
    """Jobs with fronts of given sizes; ``broken`` ids answer an error."""

    def __init__(self, sizes: dict[str, int], broken=()):
        self.sizes, self.broken = sizes, set(broken)

    def list_jobs(self):
        return None

    def job(self, job_id):
        return {"status": "succeeded"}

    def job_result(self, job_id):
        if job_id in self.broken:
            raise ApiError("GET: HTTP 500", status=500)
        return {"pareto": [{"a": 0.8, "alpha": 0.4, "inv_volume": 1.0, "gamma_pt": 1.0}] * self.sizes[job_id]}


def shared_with(jobs: list[tuple[str, int, str | None]], broken=()) -> Shared:
    """Jobs (id, front size, owner) registered oldest first."""
    sh = Shared(FakeApi({j: n for j, n, _ in jobs}, broken), server=None)
    for k, (jid, _, owner) in enumerate(jobs):
        sh.register_job(jid, {"kind": "optimize", "algorithm": "mogeo"}, status="succeeded", owner=owner)
        sh.jobs[jid]["order"] = f"{k:04d}"
    return sh


def test_default_front_is_this_pages_newest_non_empty_one():
    sh = shared_with([("mine-old", 3, "p1"), ("mine-new", 4, "p1"), ("mine-empty", 0, "p1"),
                      ("other-new", 5, "p2"), ("fuzz", 0, None)])
    assert sh.default_front_job("p1")["id"] == "mine-new"  # not the newer empty one, not the other page's


def test_default_front_falls_back_to_anyones_newest_non_empty_one():
    sh = shared_with([("a", 2, "p2"), ("b", 6, None), ("c", 0, None), ("mine", 0, "p1")], broken=["d"])
    assert sh.default_front_job("p1")["id"] == "b"
    assert sh.default_front_job(None)["id"] == "b"
    assert shared_with([("e", 0, None)]).default_front_job("p1") is None  # every front empty: none


# ---- what the pages say ---------------------------------------------------------------------------------
def test_motion_violations_are_reported_as_intervals():
    assert violation_summary({"stroke_min": [[0.0, 6.283]], "kci": []}) == "stroke_min violated over 0.00–6.28 s"
    two = violation_summary({"stroke_max": [[0.5, 1.25], [3.0, 3.5]], "tilt": [[2.0, 2.0]]})
    assert two == "stroke_max violated over 0.50–1.25, 3.00–3.50 s; tilt violated over 2.00–2.00 s"
    assert violation_summary({}) == violation_summary(None) == "none"
    many = violation_summary({"kci": [[i, i + 0.5] for i in range(8)]})
    assert many == ("kci violated over 0.00–0.50, 1.00–1.50, 2.00–2.50, 3.00–3.50, 4.00–4.50, 5.00–5.50 s "
                    "and 2 more intervals")


@pytest.mark.parametrize("lo, hi, log, expected", [
    (0.3, 12.0, True, [1.0, 10.0]),
    (0.02, 0.9, True, [0.02, 0.05, 0.1, 0.2, 0.5]),
    (0.0123, 0.0456, False, [0.02, 0.03, 0.04]),
    (2.3, 7.9, False, [4.0, 6.0]),
    (1.0, 1.0, False, []),
])
def test_tick_values_are_round_and_inside_the_range(lo, hi, log, expected):
    ticks = nice_ticks(lo, hi, log=log)
    assert ticks == pytest.approx(expected)
    assert all(lo <= t <= hi for t in ticks)


def test_close_table_i_labels_go_to_opposite_sides():
    # mogeo_1 (0.83, 0.46) and mopso_1 (0.84, 0.45) sit almost on one point of the front plot
    pts = [{"inv_volume": 0.50, "gamma_pt": 1.00}, {"inv_volume": 0.505, "gamma_pt": 1.01},
           {"inv_volume": 2.0, "gamma_pt": 3.0}, {"inv_volume": 2.02, "gamma_pt": 2.98}]
    pos = label_positions(pts)
    assert pos[0] != pos[1] and pos[2] != pos[3]
    for i, j in ((0, 1), (2, 3)):  # one above and one below
        assert {pos[i].split()[0], pos[j].split()[0]} == {"top", "bottom"}
    # the two clusters label away from each other (a wide front's axes put them ~60 px apart: alternating
    # left/right along the order let mogeo_1's upper-left label meet mogeo_2's)
    assert [p.split()[1] for p in pos] == ["left", "left", "right", "right"]
    # with the far (0.5, pi/4) first (KCI off): the middle one goes left, each side still alternates
    five = [{"inv_volume": 0.1, "gamma_pt": 9.0}] + pts
    assert label_positions(five) == ["top left", "bottom left", "top left", "top right", "bottom right"]
    # of a close pair the one higher on the plot is labelled above it, the lower one below
    assert [p.split()[0] for p in label_positions(pts)] == ["bottom", "top", "top", "bottom"]
    assert label_positions([{"inv_volume": 1.0, "gamma_pt": 1.0}]) == ["top center"]


def test_a_typed_value_out_of_range_is_named_with_its_range():
    box = SimpleNamespace(label="h (m)", value=3.2, min=1.67, max=2.25)
    near, msg = out_of_range(box)
    assert near == 2.25 and msg == "h (m) = 3.2 is outside its range 1.670 … 2.250: set to 2.25"
    assert out_of_range(SimpleNamespace(label="x", value=2.0, min=1.67, max=2.25)) is None
    assert out_of_range(SimpleNamespace(label="Seed", value=-1, min=0, max=None))[0] == 0


def test_a_red_leg_says_why():
    m = make_model(0.83, 0.46)
    row = {"strokes": [m.s_max + 0.1, 2.0, None, 2.0], "slider_offsets": [0.1, m.b_max + 0.05, 0.1, None],
           "feasible": False, "violations": ["stroke_max"]}
    why = leg_reasons(row, m)
    assert why[0] == f"leg 1: s = {m.s_max + 0.1:.3f} > s_max {m.s_max:.3f} m"
    assert why[1] == f"leg 2: b = {m.b_max + 0.05:.3f} > b_max {m.b_max:.3f} m"
    assert why[2].startswith("leg 3: stroke undefined") and "block offset undefined" in why[3]
    assert bad_legs(row, m) == [True] * 4
    ok = {"strokes": [2.0] * 4, "slider_offsets": [0.1] * 4, "feasible": True, "violations": []}
    assert leg_reasons(ok, m) == [None] * 4 and leg_reasons(None, m) == [None] * 4


def test_an_evaluation_with_an_error_estimate_shows_plus_minus():
    assert pm(0.123456, 0.00321) == "0.1235 ± 0.0032"
    assert pm(12.5, 0.25) == "12.50 ± 0.25"
    assert pm(0.022946696858, 3.1566e-05) == "0.022947 ± 0.000032"  # V_T of (0.83, 0.46) at standard
    assert pm(4.708079, 0.0069327) == "4.7081 ± 0.0069"
    assert pm(0.5, None) == "0.5000" and pm(None, 0.1) == "—"


# ---- a dragged slider: the newest value, one request at a time, refined at rest ----------------------------
@pytest.fixture
def state():
    st = SessionState(lambda msg: None, name="live")
    yield st
    st.close()


def test_a_dragged_slider_sends_only_the_newest_value_one_at_a_time(state):
    worked, rested, running, peak = [], [], [0], [0]
    lock = threading.Lock()

    def work(v, seq):
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        time.sleep(0.15)  # an API answer takes a while
        worked.append(v)
        with lock:
            running[0] -= 1

    def rest(v, seq):
        work(v, seq)  # counted as in flight like a move's request
        rested.append((v, seq))

    live = Latest(state, work, rest, rest_s=0.3)
    for v in range(1, 31):  # 30 moves in 0.3 s: faster than the answers
        live.submit(v)
        time.sleep(0.01)
    deadline = time.time() + 10
    while time.time() < deadline and not rested:
        time.sleep(0.02)
    time.sleep(0.4)
    assert peak[0] == 1 and live.in_flight_max == 1  # never two requests at once
    assert worked[0] == 1 and worked[-1] == 30  # the first move at once, the newest last (then refined)
    assert worked == sorted(worked) and len(worked) <= 6  # no queue of stale moves
    assert rested == [(30, 30)]  # one refinement, of the value the slider rests on


def test_a_slider_that_keeps_moving_is_not_refined_until_it_rests(state):
    rested = []
    live = Latest(state, lambda v, s: None, lambda v, s: rested.append(v), rest_s=0.3)
    t_end = time.time() + 0.8
    v = 0
    while time.time() < t_end:  # a move every 0.1 s: never 0.3 s quiet
        v += 1
        live.submit(v)
        time.sleep(0.1)
    assert rested == []
    deadline = time.time() + 5
    while time.time() < deadline and not rested:
        time.sleep(0.02)
    assert rested == [v]


def test_a_failing_request_does_not_stop_the_next(state):
    reports = []
    state.report = reports.append
    done = []

    def work(v, seq):
        if v == 1:
            raise ApiError("POST /api/v1/designs/evaluate: HTTP 503: busy", status=503)
        done.append(v)

    live = Latest(state, work)
    live.submit(1)
    time.sleep(0.2)
    live.submit(2)
    deadline = time.time() + 5
    while time.time() < deadline and not done:
        time.sleep(0.02)
    assert done == [2] and reports == ["POST /api/v1/designs/evaluate: HTTP 503: busy"]


def test_the_pareto_plot_leaves_room_for_the_outer_labels():
    from rpsp_explorer.plots import pareto_figure

    tab = [{"label": "mogeo_1", "inv_volume": 43.66, "gamma_pt": 4.688},
           {"label": "mopso_2", "inv_volume": 158.33, "gamma_pt": 4.937}]
    fig = pareto_figure([], None, tab, None, None)
    (x0, x1), (y0, y1) = fig.layout.xaxis.range, fig.layout.yaxis.range
    span = 158.33 - 43.66
    assert x0 == pytest.approx(43.66 - 0.15 * span) and x1 == pytest.approx(158.33 + 0.15 * span)
    assert y0 < 4.688 and y1 > 4.937
    assert pareto_figure([], None, [], None, None).layout.xaxis.range is None  # nothing drawn: plotly's own
