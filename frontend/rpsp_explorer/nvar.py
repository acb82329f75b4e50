"""The variables of an N-variable design, for the Map tab's choice of two of them and the Design tab's one
slider per variable: which job's variables are shown (the Spec tab's front), their bounds (the job's own),
and the selected design's value of each (no GUI here)."""

from __future__ import annotations

import math
from typing import Any

#: a and α have the Design tab's own sliders; the others of a job get one each
BASE = ("a", "alpha")


def job_bounds(body: dict | None) -> dict[str, tuple[float, float]]:
    """{variable: (lo, hi)} of an N-variable job's body (its ``variables``, in the job's order); {} for a job
    of a and α only (a sweep, a 2-variable optimisation) or an unknown one."""
    v = (body or {}).get("variables")
    if not isinstance(v, dict):
        return {}
    return {str(k): (float(b[0]), float(b[1])) for k, b in v.items()}


def shown_job(session: Any) -> tuple[str, dict[str, tuple[float, float]], str] | None:
    """(job id, its variables' bounds, its preset) of the N-variable front the Spec tab shows, None when it
    shows none (or is not built yet: this never waits for the tab)."""
    spec = vars(session.panels).get("spec")
    job_id = getattr(spec, "front_job", None)
    if not job_id:
        return None
    info = session.shared.job_info(job_id)
    bounds = job_bounds(info.get("spec"))
    if not bounds:
        return None
    return job_id, bounds, str((info.get("spec") or {}).get("preset") or "default")


def design_values(a: float, alpha: float, params: dict | None) -> dict[str, float]:
    """The selected design as {a, alpha, **its parameters}."""
    return {"a": float(a), "alpha": float(alpha), **{k: float(v) for k, v in (params or {}).items()}}


def slider_variables(bounds: dict[str, tuple[float, float]], design_params: dict | None
                     ) -> list[tuple[str, float, float, float]]:
    """(name, lo, hi, value) of each variable of the job but a and α, when the selected design is one of that
    job (its parameters give every one of them a value); [] otherwise (a 2-variable design: no sliders)."""
    extra = [n for n in bounds if n not in BASE]
    p = design_params or {}
    if not extra or any(n not in p for n in extra):
        return []
    return [(n, bounds[n][0], bounds[n][1], float(p[n])) for n in extra]


def slider_step(lo: float, hi: float) -> float:
    """A round slider step of about 1/200 of the range (1, 2 or 5 × 10^k)."""
    span = hi - lo
    if not (math.isfinite(span) and span > 0):
        return 0.001
    raw = span / 200
    k = math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if m * 10 ** k >= raw:
            return float(f"{m * 10 ** k:.1e}")
    return float(10 ** (k + 1))  # pragma: no cover - m = 10 always fits
