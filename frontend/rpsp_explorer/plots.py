"""Plotly figures of the explorer (display only: plotly panels send no click events to Python)."""

from __future__ import annotations

from typing import Any

try:  # viser's add_plotly needs plotly; the explorer still runs without it (panels become text)
    import plotly.graph_objects as go
except ImportError:  # pragma: no cover - exercised only where plotly is missing
    go = None

HAVE_PLOTLY = go is not None
LEG_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"]
_LAYOUT = dict(margin=dict(l=50, r=10, t=30, b=40), height=300, template="plotly_white",
               legend=dict(orientation="h", y=-0.25, font=dict(size=10)))


def _sorted(points: list[dict]) -> list[dict]:
    return sorted(points, key=lambda p: (p["inv_volume"], p["gamma_pt"]))


def label_positions(points: list[dict]) -> list[str]:
    """Text positions of labelled markers so that neighbours' labels do not overlap: in the order of 1/V_T,
    the first half (the middle one included) is labelled on the left of its markers and the rest on the
    right; on each side the lowest marker's label goes below it, the others' above. Two near neighbours (mogeo_1 (0.83, 0.46) and mopso_1
    (0.84, 0.45) sit a few pixels apart) get one label above and one below, and two clusters (those two, and
    mogeo_2 / mopso_2, ~60 px apart when a wide front sets the axes) label away from each other; alternating
    left and right along the whole order let the left cluster's upper label meet the right cluster's."""
    n = len(points)
    if n < 2:
        return ["top center"] * n
    order = sorted(range(n), key=lambda k: (points[k]["inv_volume"], points[k]["gamma_pt"]))
    n_left = (n + 1) // 2
    out = [""] * n
    for side, members in (("left", order[:n_left]), ("right", order[n_left:])):
        # on each side the lowest marker (smallest Γ_pt) is labelled below it, the others above: of a close
        # pair the upper one's label goes up and the lower one's down, so they cannot meet between them
        low = min(members, key=lambda k: (points[k]["gamma_pt"], points[k]["inv_volume"])) if len(members) > 1 \
            else None
        for k in members:
            out[k] = f"{'bottom' if k == low else 'top'} {side}"
    return out


def pareto_figure(front: list[dict], sweep_front: list[dict] | None, table_i: list[dict],
                  selected: dict | None, compare: dict | None, title: str = "") -> Any:
    """1/V_T vs Γ_pt: the job's front, the exact sweep front, Table I designs, selected and compared design."""
    fig = go.Figure()
    if sweep_front:
        pts = _sorted(sweep_front)
        fig.add_trace(go.Scatter(x=[p["inv_volume"] for p in pts], y=[p["gamma_pt"] for p in pts],
                                 mode="lines+markers", name="sweep front (exact)",
                                 line=dict(color="#999", dash="dot"), marker=dict(size=5, color="#999")))
    if front:
        pts = _sorted(front)
        fig.add_trace(go.Scatter(
            x=[p["inv_volume"] for p in pts], y=[p["gamma_pt"] for p in pts], mode="markers+lines",
            name="front", marker=dict(size=8, color="#3c6ec8"), line=dict(color="#3c6ec8", width=1),
            text=[f"a={p['a']:.3f} α={p['alpha']:.3f}" for p in pts], hoverinfo="text+x+y"))
    tab = [p for p in table_i if p.get("inv_volume") is not None]
    if tab:
        fig.add_trace(go.Scatter(x=[p["inv_volume"] for p in tab], y=[p["gamma_pt"] for p in tab],
                                 mode="markers+text", name="Table I", text=[p["label"] for p in tab],
                                 textposition=label_positions(tab), textfont=dict(size=9),
                                 marker=dict(symbol="diamond", size=10, color="#14a03c")))
    for p, name, color in ((selected, "selected", "#ffc800"), (compare, "compare", "#dc00c8")):
        if p and p.get("inv_volume") is not None and p.get("gamma_pt") is not None:
            fig.add_trace(go.Scatter(x=[p["inv_volume"]], y=[p["gamma_pt"]], mode="markers", name=name,
                                     marker=dict(symbol="star", size=16, color=color,
                                                 line=dict(color="#333", width=1))))
    fig.update_layout(title=dict(text=title or "Pareto front", font=dict(size=12)),
                      xaxis_title="1/V_T (1/(m·rad³))", yaxis_title="Γ_pt", **_LAYOUT)
    xs = [x for tr in fig.data for x in (tr.x or ()) if x is not None]
    ys = [y for tr in fig.data for y in (tr.y or ()) if y is not None]
    if xs and ys:  # room for the labels of the outermost markers (plotly fits the markers, not their text)
        dx, dy = (max(xs) - min(xs)) or abs(max(xs)) or 1.0, (max(ys) - min(ys)) or abs(max(ys)) or 1.0
        fig.update_xaxes(range=[min(xs) - 0.15 * dx, max(xs) + 0.15 * dx])
        fig.update_yaxes(range=[min(ys) - 0.1 * dy, max(ys) + 0.12 * dy])
    return fig


def _time_figure(t: list[float], series: list[list[float | None]], ylabel: str, title: str,
                 singular: list[float], total: list[float | None] | None = None) -> Any:
    fig = go.Figure()
    for i in range(4):
        fig.add_trace(go.Scatter(x=t, y=[row[i] if row else None for row in series], mode="lines",
                                 name=f"leg {i + 1}", line=dict(color=LEG_COLORS[i], width=1.5)))
    if total is not None:
        fig.add_trace(go.Scatter(x=t, y=total, mode="lines", name="total", line=dict(color="#000", width=2)))
    for ts in singular:
        fig.add_vline(x=ts, line=dict(color="red", dash="dash", width=1))
    if singular:  # legend entry for the singular instants
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name="singular",
                                 line=dict(color="red", dash="dash")))
    fig.update_layout(title=dict(text=title, font=dict(size=12)), xaxis_title="t (s)", yaxis_title=ylabel,
                      **_LAYOUT)
    return fig


def dynamics_figures(dyn: dict) -> tuple[Any, Any, Any]:
    """Forces, stroke rates and input power vs time from a /dynamics/inverse answer."""
    t = dyn["t"]
    sing = [x for x in dyn.get("singular_times", []) if x is not None]
    return (_time_figure(t, dyn["forces"], "F (N)", "actuator forces", sing),
            _time_figure(t, dyn["stroke_rates"], "ṡ (m/s)", "stroke rates", sing),
            _time_figure(t, dyn["powers"], "P (W)", "input power", sing, total=dyn.get("power_total")))


def empty_figure(text: str) -> Any:
    fig = go.Figure()
    fig.add_annotation(text=text, showarrow=False, x=0.5, y=0.5, xref="paper", yref="paper")
    fig.update_layout(xaxis=dict(visible=False), yaxis=dict(visible=False), **{**_LAYOUT, "height": 200})
    return fig
