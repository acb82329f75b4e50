"""Design variables and objectives of a design search (issue 14: N design variables, k objectives).

* **Variables** (:data:`VARIABLE_NAMES`, :func:`make_variables`): any numeric scalar model parameter of
  :data:`rpsp.model.PARAMETERS` (``a``, ``alpha``, ``s_min``, ``s_max``, ``b_max``, ``l_pl``, ``gamma_max``,
  the masses, ...; not ``a_min``/``a_max``, which are the bounds of ``a``) with bounds ``(lo, hi)``. Bounds
  must be finite, ordered (lo < hi) and inside the parameter's physical range (:func:`variable_limits`:
  ``a`` in [a_min, a_max] of the base design, ``alpha`` in [0, π/2], ``gamma_max`` in
  [GAMMA_MAX_MIN, π/2], ``kci_min`` in [0, 1), lengths and masses > 0 or >= 0 as the model says); bad
  bounds raise :class:`DesignSpaceError` (a ``ValueError`` with the ``field`` it concerns). A *combination*
  of values the model refuses (``s_min >= s_max``, ``l_cyl > s_max``, ...) is not an error: it is an
  infeasible design with the model's reason and a graded violation (:func:`design_of`).
* **Objectives** (:data:`OBJECTIVES`): each with a unit and a direction. Minimised internally; a maximised
  objective (``margin``) is minimised as its negative (:func:`Objective.internal`).

The variables are always ordered as in :data:`VARIABLE_NAMES` (the model's parameter order: ``a``,
``alpha``, ``l_pl``, ...), whatever order a caller lists them in.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from .model import GAMMA_MAX_MIN, PARAMETERS, PRESETS, Model, make_model

__all__ = ["VARIABLE_NAMES", "OBJECTIVES", "Objective", "Variable", "DesignSpaceError", "variable_limits",
           "make_variables", "check_objectives", "design_of", "model_violation", "INVALID_MODEL_VIOLATION"]

#: the scalar parameters that can be design variables, in the model's order
VARIABLE_NAMES: tuple[str, ...] = tuple(n for n, p in PARAMETERS.items()
                                        if p.kind == "scalar" and n not in ("a_min", "a_max"))

#: violation given to a combination of values the model refuses (an invalid machine), plus the graded
#: amount of the broken pair rule: above any empty workspace's (kci_min + 1 + probe excess, ~1-3), so a
#: buildable machine always beats one that cannot be built under constrained dominance
INVALID_MODEL_VIOLATION = 10.0


class DesignSpaceError(ValueError):
    """Bad variables or objectives; ``field`` is the request path it concerns, e.g. ``("variables", "s_max")``."""

    def __init__(self, field: tuple, message: str):
        super().__init__(message)
        self.field = tuple(field)


@dataclass(frozen=True)
class Objective:
    name: str
    unit: str
    direction: str  # "min" | "max"
    description: str
    needs: str  # "evaluation" | "duty_cycles" | "envelope" | "params"

    @property
    def sign(self) -> float:
        """+1 for a minimised objective, -1 for a maximised one (internally every objective is minimised)."""
        return 1.0 if self.direction == "min" else -1.0

    def internal(self, value: float) -> float:
        return self.sign * value


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (
    Objective("inv_volume", "1/(m·rad³)", "min", "1/V_T, the inverse workspace volume (eq. 94)", "evaluation"),
    Objective("gamma_pt", "W", "min", "Γ_pt, the mean translational power index over the workspace (eq. 93)",
              "evaluation"),
    Objective("force_peak", "N", "min", "largest |F_i| over every duty cycle and leg", "duty_cycles"),
    Objective("power_peak", "W", "min", "largest total input power Σ F_i ṡ_i over every duty cycle",
              "duty_cycles"),
    Objective("stroke_range", "m", "min", "s_max − s_min, the actuator-cost proxy", "params"),
    Objective("margin", "1", "max", "the envelope's margin: smallest normalised constraint slack over its "
              "check points (negative when not contained)", "envelope"),
)}


@dataclass(frozen=True)
class Variable:
    name: str
    lo: float
    hi: float

    @property
    def unit(self) -> str:
        return PARAMETERS[self.name].unit


def variable_limits(name: str, base: Model) -> tuple[float, float, bool]:
    """``(lo, hi, lo_open)``: the physical range of variable ``name`` (lo excluded when ``lo_open``)."""
    if name == "a":
        return float(base.a_min), float(base.a_max), False
    if name == "alpha":
        return 0.0, math.pi / 2, False
    if name == "gamma_max":
        return GAMMA_MAX_MIN, math.pi / 2, False
    if name == "kci_min":
        return 0.0, math.nextafter(1.0, 0.0), False
    info = PARAMETERS[name]
    if info.positive:
        return 0.0, math.inf, True
    if info.nonnegative:
        return 0.0, math.inf, False
    return -math.inf, math.inf, False


def _real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def make_variables(bounds: Mapping[str, Sequence[float]], base: Model) -> list[Variable]:
    """Validated variables of ``bounds`` (``{name: (lo, hi)}``) in :data:`VARIABLE_NAMES` order;
    :class:`DesignSpaceError` naming the variable otherwise."""
    if not isinstance(bounds, Mapping) or not bounds:
        raise DesignSpaceError(("variables",), "variables: give at least one variable with its [lo, hi]")
    unknown = sorted(set(bounds) - set(VARIABLE_NAMES))
    if unknown:
        raise DesignSpaceError(("variables", unknown[0]),
                               f"variables: unknown design variable(s) {unknown}; known: {list(VARIABLE_NAMES)}")
    out = []
    for name in VARIABLE_NAMES:
        if name not in bounds:
            continue
        pair = bounds[name]
        loc = ("variables", name)
        if isinstance(pair, (str, bytes)) or not isinstance(pair, Sequence) or len(pair) != 2 \
                or not all(_real(v) for v in pair):
            raise DesignSpaceError(loc, f"variables.{name}: must be a [lo, hi] pair of numbers, got {pair!r}")
        lo, hi = float(pair[0]), float(pair[1])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise DesignSpaceError(loc, f"variables.{name}: bounds must be finite, got [{lo}, {hi}]")
        if not lo < hi:
            raise DesignSpaceError(loc, f"variables.{name}: bounds must satisfy lo < hi, got [{lo}, {hi}]")
        plo, phi, open_lo = variable_limits(name, base)
        unit = PARAMETERS[name].unit
        if lo < plo or (open_lo and lo <= plo) or hi > phi:
            lo_s = f"({plo}" if open_lo else f"[{plo}"
            raise DesignSpaceError(loc, f"variables.{name}: bounds [{lo}, {hi}] leave the physical range "
                                        f"{lo_s}, {phi}] {unit}")
        out.append(Variable(name, lo, hi))
    return out


def check_objectives(names: Sequence[str], has_duty_cycles: bool, has_envelope: bool) -> list[Objective]:
    """The registry's objectives of ``names`` (unique, known, their spec part present); else
    :class:`DesignSpaceError` naming ``objectives``."""
    if isinstance(names, (str, bytes)) or not isinstance(names, Sequence) or not names:
        raise DesignSpaceError(("objectives",), "objectives: give a list of objective names")
    out = []
    for i, n in enumerate(names):
        if n not in OBJECTIVES:
            raise DesignSpaceError(("objectives", i), f"objectives: unknown objective {n!r}; known: {list(OBJECTIVES)}")
        if n in names[:i]:
            raise DesignSpaceError(("objectives", i), f"objectives: {n!r} is listed twice")
        o = OBJECTIVES[n]
        if o.needs == "duty_cycles" and not has_duty_cycles:
            raise DesignSpaceError(("objectives", i), f"objectives: {n!r} needs spec.duty_cycles")
        if o.needs == "envelope" and not has_envelope:
            raise DesignSpaceError(("objectives", i), f"objectives: {n!r} needs spec.envelope")
        out.append(o)
    return out


def model_violation(values: Mapping[str, float]) -> float:
    """Graded amount by which the pair rules of :func:`rpsp.model.make_model` are broken (0 when none is):
    s_min < s_max, b_min < b_max, l_cyl and l_pis <= s_max, a in [a_min, a_max], relative to the length
    scale of the pair."""
    v = 0.0

    def rel(excess: float, scale: float) -> float:
        return max(excess, 0.0) / max(abs(scale), 1e-9)

    if values["s_min"] >= values["s_max"]:
        v += rel(values["s_min"] - values["s_max"], values["s_max"]) + 1e-9
    if values["b_min"] >= values["b_max"]:
        v += rel(values["b_min"] - values["b_max"], values["b_max"]) + 1e-9
    v += rel(values["l_cyl"] - values["s_max"], values["s_max"]) + rel(values["l_pis"] - values["s_max"], values["s_max"])
    v += rel(values["a_min"] - values["a"], values["a_min"]) + rel(values["a"] - values["a_max"], values["a_max"])
    return v


def design_of(base: Mapping[str, Any], names: Sequence[str], x: Sequence[float]) -> tuple[dict, Model | None, str | None, float]:
    """The design spec ``{"a", "alpha", "preset", "params"}`` of the base design with variables ``names`` set
    to ``x``, its validated model (``None`` when the model refuses the combination), the model's reason
    (``None`` when valid) and the violation (0 when valid, else ``INVALID_MODEL_VIOLATION`` + graded)."""
    preset = base.get("preset") or "default"
    params = dict(base.get("params") or {})
    a, alpha = base.get("a"), base.get("alpha")
    for n, v in zip(names, x):
        if n == "a":
            a = float(v)
        elif n == "alpha":
            alpha = float(v)
        else:
            params[n] = float(v)
    design = {"a": a, "alpha": alpha, "preset": preset, "params": params}
    try:
        model = make_model(a, alpha, preset, params or None)
    except ValueError as exc:
        values = {**PRESETS.get(preset, PRESETS["default"]), **params}
        values.update(a=float(a) if a is not None else values["a"], alpha=float(alpha) if alpha is not None else values["alpha"])
        try:
            graded = model_violation(values)
        except (KeyError, TypeError):
            graded = 0.0
        return design, None, f"invalid design: {exc}", INVALID_MODEL_VIOLATION + graded
    return design, model, None, 0.0
