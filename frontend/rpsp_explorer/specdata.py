"""What the Spec tab works with, without a GUI: the specification presets, the design space as the API
states it (variables and objectives from its OpenAPI document, units and preset values from
``GET /designs/parameters``), the ``POST /jobs`` body of an N-variable job, the rows of its front, and the
text of a ``POST /designs/check`` answer (verdict, envelope, sizing per duty cycle and per leg).

Nothing here computes a physical quantity: every number shown comes from an API answer. The defaults of a
variable's bounds are input suggestions (the preset's value ± 20 %, a over [a_min, a_max]), not results.
"""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass, field
from typing import Any, Sequence

from .panels.common import fmt

# ---- presets ---------------------------------------------------------------------------------------------
CENTRE = [1.95, 0.0, 0.0, 0.7854]

#: The README's "Sizing a platform to a specification": a 28 kg cabin, the envelope heave ±0.1 m, roll and
#: pitch ±0.08 rad, yaw ±0.15 rad, a heave test (±0.08 m at 1 Hz) and a roll test (±0.08 rad at 0.5 Hz)
#: within 250 N, 0.6 m/s and 60 W per leg; variables a, α, s_min, s_max; objectives stroke range, peak
#: force and the envelope's margin (NSGA-III).
README_SPEC = {
    "envelope": {"centre": list(CENTRE), "half_widths": [0.1, 0.08, 0.08, 0.15], "n": 5},
    "duty_cycles": [
        {"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.08, "frequency": 1.0,
                                         "centre": list(CENTRE), "duration": 1.0}, "n_samples": 201},
        {"name": "roll", "trajectory": {"kind": "sine", "axis": "phi_x", "amplitude": 0.08, "frequency": 0.5,
                                        "centre": list(CENTRE), "duration": 2.0}, "n_samples": 201}],
    "limits": {"force_max": 250.0, "speed_max": 0.6, "power_max": 60.0}}

#: docs/specs.md's example: a 28 kg cabin, a smaller envelope, a 0.5 Hz heave sine and a 1 Hz roll sine,
#: actuators of 150 N, 0.5 m/s and 50 W.
SPECS_MD_SPEC = {
    "envelope": {"centre": list(CENTRE), "half_widths": [0.1, 0.05, 0.05, 0.1], "n": 5},
    "duty_cycles": [
        {"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05, "frequency": 0.5,
                                         "centre": list(CENTRE), "duration": 4.0}, "n_samples": 401},
        {"name": "roll", "trajectory": {"kind": "sine", "axis": "phi_x", "amplitude": 0.05, "frequency": 1.0,
                                        "centre": list(CENTRE), "duration": 2.0}, "n_samples": 401}],
    "limits": {"force_max": 150.0, "speed_max": 0.5, "power_max": 50.0}}


@dataclass(frozen=True)
class Preset:
    """A specification with the payload (parameter overrides of the design) and an N-variable job's
    suggested variables and objectives."""

    spec: dict
    params: dict = field(default_factory=dict)
    variables: dict = field(default_factory=dict)
    objectives: tuple = ()
    algorithm: str = "nsga3"


PRESETS: dict[str, Preset] = {
    "README: sizing to a spec (28 kg cabin)": Preset(
        README_SPEC, {"m_sc": 28.0},
        {"a": [0.45, 1.2], "alpha": [0.1, 1.5], "s_min": [1.5, 1.9], "s_max": [2.0, 2.6]},
        ("stroke_range", "force_peak", "margin")),
    "docs/specs.md: heave and roll tests (28 kg)": Preset(
        SPECS_MD_SPEC, {"m_sc": 28.0},
        {"a": [0.6, 1.2], "alpha": [0.2, 1.2], "s_max": [2.1, 2.5]}, ("inv_volume", "force_peak", "margin")),
    "small envelope (±5 cm, ±0.03 rad) + heave": Preset(
        {"envelope": {"centre": list(CENTRE), "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 3},
         "duty_cycles": [{"name": "heave", "trajectory": {"kind": "sine", "axis": "h", "amplitude": 0.05,
                                                          "frequency": 0.5, "centre": list(CENTRE),
                                                          "duration": 2.0}, "n_samples": 101}],
         "limits": {"force_max": 2000.0}},
        {}, {"a": [0.6, 1.2], "alpha": [0.2, 1.2], "s_max": [2.1, 2.5]}, ("stroke_range", "force_peak", "margin")),
    "small envelope only (±5 cm, ±0.03 rad)": Preset(
        {"envelope": {"centre": list(CENTRE), "half_widths": [0.05, 0.03, 0.03, 0.05], "n": 3}},
        {}, {"a": [0.6, 1.2], "alpha": [0.2, 1.2], "s_max": [2.1, 2.5]}, ("inv_volume", "gamma_pt", "margin")),
    "wide envelope (±0.3 m, ±0.3 rad, ±0.5 rad yaw)": Preset(
        {"envelope": {"centre": list(CENTRE), "half_widths": [0.3, 0.3, 0.3, 0.5], "n": 3}},
        {}, {"a": [0.6, 1.2], "alpha": [0.2, 1.2], "s_max": [2.1, 2.6]}, ("inv_volume", "gamma_pt", "margin")),
}
DEFAULT_PRESET = "README: sizing to a spec (28 kg cabin)"


def preset(label: str) -> Preset:
    """A deep copy of preset ``label`` (the panel edits it)."""
    return copy.deepcopy(PRESETS[label])


# ---- the design space, as the API states it ------------------------------------------------------------
@dataclass
class Objective:
    name: str
    unit: str = ""
    direction: str = "min"
    description: str = ""


@dataclass
class DesignSpace:
    """The N-variable jobs' variables and objectives (from the API's OpenAPI document), the optimisers, the
    variables' units and the presets' parameter values (``GET /designs/parameters``)."""

    variables: list[str]
    objectives: list[Objective]
    algorithms: list[str]
    units: dict[str, str] = field(default_factory=dict)
    presets: dict[str, dict] = field(default_factory=dict)
    max_population: int | None = None

    def objective(self, name: str) -> Objective:
        return next((o for o in self.objectives if o.name == name), Objective(name))

    def unit(self, name: str) -> str:
        """The unit of a variable or objective ('' when the API gives none)."""
        if name in self.units:
            return self.units[name]
        return self.objective(name).unit


def _enum(schema: Any) -> list[str]:
    """The first ``enum`` found inside a JSON schema (depth first)."""
    if isinstance(schema, dict):
        if isinstance(schema.get("enum"), list):
            return [str(x) for x in schema["enum"]]
        for key in ("propertyNames", "items", "anyOf", "oneOf", "allOf"):
            if key in schema:
                found = _enum(schema[key])
                if found:
                    return found
    elif isinstance(schema, list):
        for s in schema:
            found = _enum(s)
            if found:
                return found
    return []


#: "name (unit, minimised|maximised): description" in the objectives field's description (a unit may hold
#: parentheses: "1/(m·rad³)")
_OBJ_RE = re.compile(r"(?:^|[;.] )(\w+) \(([^;]*?), (minimised|maximised)\): ")


def _objectives_described(text: str) -> dict[str, Objective]:
    """Each objective's unit, sense and description from the API's text ("inv_volume (1/(m·rad³),
    minimised): 1/V_T, …; gamma_pt (W, minimised): …. Default [...]")."""
    found = list(_OBJ_RE.finditer(text))
    out = {}
    for k, m in enumerate(found):
        end = found[k + 1].start() if k + 1 < len(found) else len(text)
        d = text[m.end():end].strip()
        d = re.split(r"\.\s+Default\b", d)[0].rstrip("; .").strip()
        out[m.group(1)] = Objective(m.group(1), m.group(2), "max" if m.group(3) == "maximised" else "min", d)
    return out


def design_space(openapi: dict, parameters: dict | None = None) -> DesignSpace:
    """The design space from the API's OpenAPI document (``OptimizeJob``'s ``variables`` names and
    ``objectives`` enum; each objective's unit and sense from that field's description) and, if given, the
    ``GET /designs/parameters`` answer. ValueError when the document has no N-variable job."""
    try:
        job = openapi["components"]["schemas"]["OptimizeJob"]["properties"]
    except (KeyError, TypeError) as exc:
        raise ValueError("the API's OpenAPI document has no OptimizeJob schema (no N-variable jobs)") from exc
    variables, names = _enum(job.get("variables")), _enum(job.get("objectives"))
    if not variables or not names:
        raise ValueError("the API's OpenAPI document lists no design variables or objectives")
    desc = _objectives_described(str((job.get("objectives") or {}).get("description", "")))
    objectives = [desc.get(n, Objective(n)) for n in names]
    algorithms = _enum(job.get("algorithm")) or ["mogeo", "mopso", "nsga2"]
    pop = job.get("population") or {}
    max_pop = pop.get("maximum")
    units, presets = {}, {}
    if parameters:
        units = {k: str(v.get("unit", "")) for k, v in (parameters.get("parameters") or {}).items()}
        presets = dict(parameters.get("presets") or {})
    return DesignSpace(variables, objectives, algorithms, units, presets,
                       int(max_pop) if isinstance(max_pop, (int, float)) else None)


def default_bounds(name: str, space: DesignSpace, preset_name: str = "default") -> list[float]:
    """Suggested [lo, hi] of a variable (an input to edit): a over the preset's [a_min, a_max], α over
    [0.1, 1.5] rad, kci_min over [0, 2·value], else the preset's value ± 20 % (rounded to 4 digits)."""
    vals = space.presets.get(preset_name) or next(iter(space.presets.values()), {})
    if name == "a" and "a_min" in vals and "a_max" in vals:
        return [float(vals["a_min"]), float(vals["a_max"])]
    if name == "alpha":
        return [0.1, 1.5]
    v = vals.get(name)
    if not isinstance(v, (int, float)) or not math.isfinite(v):
        return [0.0, 1.0]
    if name == "kci_min":
        return [0.0, round(min(0.9, max(2 * v, 0.1)), 4)]
    lo, hi = sorted((0.8 * v, 1.2 * v))
    if name == "gamma_max":
        hi = min(hi, 1.5707)
    if lo == hi:
        lo, hi = lo - 1.0, hi + 1.0
    return [round(lo, 4), round(hi, 4)]


# ---- the spec ------------------------------------------------------------------------------------------
def parse_json(text: str, what: str) -> Any:
    """``json.loads`` with a readable ValueError naming the box."""
    try:
        return json.loads(text) if text.strip() else {}
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from exc


def parse_spec(text: str) -> dict:
    spec = parse_json(text, "Spec (JSON)")
    if not isinstance(spec, dict):
        raise ValueError("Spec (JSON) must be an object with envelope, duty_cycles and limits")
    return spec


def dumps(obj: Any) -> str:
    """The JSON a box shows: one line per top-level part of a spec."""
    if isinstance(obj, dict) and obj:
        parts = [f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(parts) + "\n}"
    return json.dumps(obj)


def with_fields(spec: dict, envelope: tuple[Sequence[float], Sequence[float], int] | None,
                limits: dict[str, float | None]) -> dict:
    """``spec`` with its envelope (centre, half_widths, n; None removes it) and its limits replaced (a limit
    of None or ≤ 0 is not set; no limit left removes ``limits``)."""
    out = copy.deepcopy(spec)
    if envelope is None:
        out.pop("envelope", None)
    else:
        centre, hw, n = envelope
        out["envelope"] = {"centre": [float(x) for x in centre], "half_widths": [float(x) for x in hw],
                           "n": int(n)}
    lim = {k: float(v) for k, v in limits.items() if v is not None and v > 0}
    if lim:
        out["limits"] = lim
    else:
        out.pop("limits", None)
    return out


def merged_params(payload: dict | None, design_params: dict | None) -> dict | None:
    """The parameters of a checked design: the payload box's, overridden by the design's own."""
    out = {**(payload or {}), **(design_params or {})}
    return out or None


# ---- a check's answer, as text ---------------------------------------------------------------------------
def _pose(q: Sequence[float | None] | None) -> str:
    return "[" + ", ".join(fmt(x, 4) for x in (q or [])) + "]"


def verdict_markdown(res: dict) -> str:
    """meets_spec with its reasons, and the envelope's check (contained, margin, worst point)."""
    ok = bool(res.get("meets_spec"))
    lines = [f"**meets_spec: {'true' if ok else 'false'}** — "
             f"{'the design meets the spec' if ok else 'the design does not meet the spec'}"]
    for r in res.get("reasons") or []:
        lines.append(f"- {r}")
    env = res.get("envelope")
    if env:
        head = "contained" if env.get("contained") else "**NOT contained**"
        lines.append("")
        lines.append(f"**Envelope**: {head} — {fmt(env.get('n_infeasible'))} of {fmt(env.get('n_points'))} "
                     f"check points infeasible; **margin {fmt(env.get('margin'))}** (binding "
                     f"{env.get('binding_constraint') or '—'} at {_pose(env.get('worst_pose'))})")
        if env.get("worst_constraints"):
            lines.append(f"worst point violates {', '.join(env['worst_constraints'])}")
        if env.get("violations"):
            lines.append("violations (points): " + ", ".join(f"{k} {v}" for k, v in env["violations"].items()))
    else:
        lines.append("\n_No envelope in the spec._")
    cached = "cached" if res.get("cached") else "computed"
    lines.append(f"\n_from POST /designs/check ({cached}, {fmt(res.get('wall_s'), 3)} s on the server)_")
    return "\n".join(lines)


def _intervals(iv: Sequence[Sequence[float | None]]) -> str:
    return ", ".join(f"{fmt(a, 2)}–{fmt(b, 2)} s" for a, b in iv)


def cycle_markdown(c: dict) -> str:
    """One duty cycle's sizing: a table per leg (force peak and RMS, speed peak, power peak), then the
    machine's power, energy, conditioning, singularities, violations and limits."""
    state = "meets the spec" if c.get("meets_spec") else "does NOT meet the spec"
    lim = "within limits" if c.get("within_limits") else f"exceeds {', '.join(c.get('exceeded') or [])}"
    lines = [f"**Duty cycle `{c.get('name')}`** ({fmt(c.get('n_samples'))} samples over "
             f"{fmt(c.get('duration'), 3)} s): {lim}; {state}", "",
             "| per leg | leg 1 | leg 2 | leg 3 | leg 4 |", "|---|---|---|---|---|"]
    for key, label, nd in (("force_peak", "force peak (N)", 2), ("force_rms", "force RMS (N)", 2),
                           ("speed_peak", "speed peak (m/s)", 4), ("leg_power_peak", "power peak (W)", 2)):
        vals = list(c.get(key) or []) + [None] * 4
        lines.append(f"| {label} | " + " | ".join(fmt(v, nd) for v in vals[:4]) + " |")
    lines.append("")
    lines.append(f"total input power: peak {fmt(c.get('power_peak'), 3)} W, min {fmt(c.get('power_min'), 3)} W; "
                 f"energy per cycle: net {fmt(c.get('energy'), 3)} J, positive part "
                 f"{fmt(c.get('energy_positive'), 3)} J")
    sing = c.get("singular_times") or []
    viol = c.get("violations") or {}
    lines.append(f"KCI min {fmt(c.get('kci_min'))}; singular instants: "
                 f"{', '.join(fmt(t, 4) + ' s' for t in sing) if sing else 'none'}; near-singular samples: "
                 f"{fmt(c.get('n_near_singular'))}; constraint violations: "
                 + ("; ".join(f"{k} over {_intervals(v)}" for k, v in viol.items()) if viol else "none"))
    for r in c.get("reasons") or []:
        lines.append(f"- {r}")
    return "\n".join(lines)


def sizing_markdown(res: dict) -> str:
    cycles = res.get("duty_cycles") or []
    if not cycles:
        return "_No duty cycle in the spec: no sizing._"
    return "\n\n".join(cycle_markdown(c) for c in cycles)


# ---- N-variable jobs -------------------------------------------------------------------------------------
SAMPLE_METHODS = ("sobol", "lhs")


def job_body(algorithm: str, variables: dict[str, Sequence[float]], objectives: Sequence[str], spec: dict,
             params: dict | None, preset_name: str = "default", resolution: Any = "coarse",
             final_resolution: Any = None, population: int = 8, iterations: int = 2, seed: int = 0,
             n: int = 16) -> dict:
    """The ``POST /jobs`` body of an N-variable optimize job (``algorithm`` an optimiser) or of a sample
    job (``algorithm`` ``sample sobol`` / ``sample lhs``). ValueError for fewer than two objectives or no
    variable (the API would say so too, as a 422)."""
    if len(objectives) < 2:
        raise ValueError("choose at least two objectives")
    if not variables:
        raise ValueError("choose at least one design variable")
    body: dict[str, Any] = {"variables": {k: [float(v[0]), float(v[1])] for k, v in variables.items()},
                            "objectives": list(objectives), "resolution": resolution, "preset": preset_name}
    if spec:
        body["spec"] = spec
    if params:
        body["params"] = dict(params)
    if algorithm.startswith("sample"):
        method = algorithm.split()[-1]
        body.update(kind="sample", n=int(n), method=method if method in SAMPLE_METHODS else "sobol",
                    seed=int(seed))
    else:
        body.update(kind="optimize", algorithm=algorithm, population=int(population),
                    iterations=int(iterations), seed=int(seed))
        if final_resolution is not None:
            body["final_resolution"] = final_resolution
    return body


def front_rows(result: dict) -> list[dict]:
    """The front of an N-variable job's result: the ``pareto`` rows that carry variables and objectives."""
    return [r for r in result.get("pareto") or [] if isinstance(r.get("variables"), dict)
            and isinstance(r.get("objectives"), dict)]


def names_of(result: dict, rows: list[dict]) -> tuple[list[str], list[str]]:
    """(variable names, objective names) of a result, in the API's order."""
    var = list(result.get("variable_names") or (rows[0]["variables"] if rows else []))
    obj = list(result.get("objective_names") or (rows[0]["objectives"] if rows else []))
    return var, obj


def design_of_row(row: dict, job_params: dict | None = None) -> tuple[float, float, dict]:
    """(a, α, parameter overrides) of a front row: every variable of the row over the job's own params."""
    v = row["variables"]
    a = float(v.get("a", row.get("a")))
    alpha = float(v.get("alpha", row.get("alpha")))
    params = {**(job_params or {}), **{k: float(x) for k, x in v.items() if k not in ("a", "alpha")}}
    return a, alpha, params


def row_label(i: int, row: dict, var: Sequence[str], obj: Sequence[str]) -> str:
    """The dropdown entry of front row ``i``: ``#k: a=… α=… s_max=… | stroke_range=… …``."""
    short = {"alpha": "α"}
    vs = " ".join(f"{short.get(n, n)}={row['variables'].get(n, float('nan')):.3f}" for n in var)
    os_ = " ".join(f"{n}={row['objectives'].get(n, float('nan')):.4g}" for n in obj)
    return f"#{i + 1}: {vs} | {os_}"


def objective_matrix(rows: list[dict], names: Sequence[str]) -> list[list[float]]:
    """The rows' objective values (own unit and sense), NaN where a value is missing."""
    out = []
    for r in rows:
        o = r.get("objectives") or {}
        out.append([float(o[n]) if o.get(n) is not None else math.nan for n in names])
    return out


def parcoords_figure(rows: list[dict], var: Sequence[str], obj: Sequence[str], space: DesignSpace | None,
                     selected: int | None = None, title: str = "") -> Any:
    """Parallel coordinates of an N-variable front: one axis per variable, then per objective (▼ minimised,
    ▲ maximised), each line a design coloured by the first objective, or, once a design is selected, that design's
    line orange and the others grey-blue."""
    from . import plots

    go = plots.go
    fig = go.Figure()
    if not rows:
        return plots.empty_figure("no N-variable front yet: run a job")

    def dims(subset):
        out = []
        for n in var:
            u = space.unit(n) if space else ""
            out.append(dict(label=f"{n} ({u})" if u else n, values=[r["variables"].get(n) for r in subset]))
        for n in obj:
            o = space.objective(n) if space else Objective(n)
            arrow = "▲" if o.direction == "max" else "▼"
            label = f"{n} ({o.unit}) {arrow}" if o.unit else f"{n} {arrow}"
            out.append(dict(label=label, values=[r["objectives"].get(n) for r in subset]))
        return out

    line: dict[str, Any]
    if selected is not None and 0 <= selected < len(rows):  # the selected design's line stands out
        line = dict(color=[1.0 if i == selected else 0.0 for i in range(len(rows))],
                    colorscale=[[0.0, "#9db4d0"], [1.0, "#ff8c00"]], cmin=0.0, cmax=1.0, showscale=False)
        title = (title or "N-variable front") + f" — selected #{selected + 1} (orange)"
    else:
        line = dict(color=[r["objectives"].get(obj[0]) for r in rows] if obj else None, colorscale="Viridis",
                    showscale=True, colorbar=dict(title=obj[0] if obj else ""))
    fig.add_trace(go.Parcoords(dimensions=dims(rows), line=line))
    fig.update_layout(title=dict(text=title or "N-variable front", font=dict(size=12)),
                      margin=dict(l=40, r=40, t=60, b=20), height=320, template="plotly_white")
    return fig
