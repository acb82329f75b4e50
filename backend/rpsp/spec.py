"""Design to a specification: a required motion envelope, duty cycles to play and actuator limits, and the
check of one design against them (sizing: peak and RMS forces, speeds, powers, energy per cycle).

A :class:`Spec` holds an optional :class:`Envelope` (a box of poses that must lie in the workspace), a tuple of
:class:`DutyCycle` (named trajectories: the paper's eq. 98, user samples, or a single-axis sine) and the
actuator :class:`Limits`. :func:`check_envelope` tests the box's n⁴ grid points against every constraint of
the model (eqs. 96c-g, :func:`rpsp.kinematics.evaluate_constraints`) and reports a signed, normalised margin
(:func:`rpsp.kinematics.constraint_slacks`); :func:`check_design` adds each duty cycle's sizing from
:func:`rpsp.dynamics.inverse_dynamics` (the very numbers of ``POST /api/v1/dynamics/inverse`` for the same
trajectory and ``n_samples``) and one verdict with its reasons.

Every validation error is a ``ValueError`` whose message starts with the field's path, e.g.
``"spec.envelope.half_widths[2]: must be >= 0 rad, got -0.1"``.

Units: m, rad, s, N, W, J. The payload (cabin mass, inertia, mass centre) is part of the model
(``make_model(..., params={"m_sc": ..., "I_sc": ..., "d_sc": ...})``), not of the spec.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import dynamics
from . import trajectory as tr
from .kinematics import (CONSTRAINT_NAMES, PHI_Y_LIMIT, constraint_slacks, evaluate_constraints, pose_data)
from .model import Model

#: Bumped whenever a formula of this module changes a number of a check (part of the services' cache key).
CHECK_VERSION = "1"
#: Grid points per axis of an envelope: at least the two ends, at most this (n⁴ = 50,625 poses).
ENVELOPE_N_MAX = 15
#: Samples of a duty cycle when none are given (the grid /dynamics/inverse evaluates for that n_samples).
DEFAULT_N_SAMPLES = 401
#: Duty cycles one spec may hold.
MAX_DUTY_CYCLES = 16
#: Longest duty-cycle name (characters).
MAX_NAME = 100
#: The limits a spec may set, with their units.
LIMIT_UNITS: dict[str, str] = {"force_max": "N", "speed_max": "m/s", "power_max": "W"}
_AXIS_UNITS = ("m", "rad", "rad", "rad")


# ---------------------------------------------------------------------------------------------------
# validation helpers: every message starts with the field's path


def _number(path: str, value: Any) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{path}: must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{path}: must be finite, got {v}")
    return v


def _vector4(path: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise ValueError(f"{path}: must be 4 numbers [h, phi_x, phi_y, phi_z], got {value!r}")
    if len(value) != 4:
        raise ValueError(f"{path}: must be 4 numbers [h, phi_x, phi_y, phi_z], got {len(value)}")
    return tuple(_number(f"{path}[{k}]", v) for k, v in enumerate(value))


def _mapping(path: str, value: Any, known: tuple[str, ...]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ValueError(f"{path}: must be an object, got {type(value).__name__}")
    unknown = sorted(str(k) for k in value if k not in known)
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {unknown}; known: {list(known)}")
    return value


def _rebased(exc: ValueError, old: str, new: str) -> ValueError:
    msg = str(exc)
    return ValueError(new + msg[len(old):]) if msg.startswith(old) else ValueError(f"{new}: {msg}")


# ---------------------------------------------------------------------------------------------------
# the specification


@dataclass(frozen=True)
class Envelope:
    """The required motion envelope: the box ``centre ± half_widths`` in (h m, φx, φy, φz rad), checked at the
    n⁴ points of ``linspace(centre − half_widths, centre + half_widths, n)`` per axis (ends included)."""

    centre: tuple[float, float, float, float]
    half_widths: tuple[float, float, float, float]
    n: int = 5

    def __post_init__(self) -> None:
        self._validate("spec.envelope")

    def _validate(self, path: str) -> None:
        c = _vector4(f"{path}.centre", self.centre)
        w = _vector4(f"{path}.half_widths", self.half_widths)
        for k, (wk, unit) in enumerate(zip(w, _AXIS_UNITS)):
            if wk < 0:
                raise ValueError(f"{path}.half_widths[{k}]: must be >= 0 {unit}, got {wk}")
        if isinstance(self.n, (bool, np.bool_)) or not isinstance(self.n, numbers.Integral):
            raise ValueError(f"{path}.n: must be an integer, got {self.n!r}")
        if not (2 <= int(self.n) <= ENVELOPE_N_MAX):
            raise ValueError(f"{path}.n: must be in [2, {ENVELOPE_N_MAX}] points per axis, got {self.n}")
        if c[0] - w[0] <= 0:
            raise ValueError(f"{path}.half_widths[0]: the lowest heave centre[0] - half_widths[0] = "
                             f"{c[0] - w[0]} m must be > 0")
        if abs(c[2]) + w[2] >= PHI_Y_LIMIT:
            raise ValueError(f"{path}.half_widths[2]: |phi_y| reaches {abs(c[2]) + w[2]} rad; it must stay "
                             f"below pi/2 (the Euler-angle singularity of eq. 4)")
        object.__setattr__(self, "centre", c)
        object.__setattr__(self, "half_widths", w)
        object.__setattr__(self, "n", int(self.n))

    @property
    def n_points(self) -> int:
        return self.n ** 4

    def points(self) -> np.ndarray:
        """The n⁴ check poses (n⁴, 4), h varying slowest."""
        c, w = np.asarray(self.centre), np.asarray(self.half_widths)
        axes = [np.linspace(c[k] - w[k], c[k] + w[k], self.n) for k in range(4)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 4)

    @classmethod
    def from_dict(cls, d: Mapping, path: str = "spec.envelope") -> "Envelope":
        d = _mapping(path, d, ("centre", "half_widths", "n"))
        for key in ("centre", "half_widths"):
            if key not in d:
                raise ValueError(f"{path}.{key}: required")
        try:
            return cls(centre=d["centre"], half_widths=d["half_widths"], n=d.get("n", 5))
        except ValueError as exc:
            raise _rebased(exc, "spec.envelope", path) from None

    def to_dict(self) -> dict:
        return {"centre": list(self.centre), "half_widths": list(self.half_widths), "n": self.n}


@dataclass(frozen=True)
class Limits:
    """Actuator limits, each optional (None = not limited): ``force_max`` on |F_i| (N), ``speed_max`` on
    |ṡ_i| (m/s), ``power_max`` on |F_i·ṡ_i| (W, per leg: what one drive delivers or absorbs)."""

    force_max: float | None = None
    speed_max: float | None = None
    power_max: float | None = None

    def __post_init__(self) -> None:
        self._validate("spec.limits")

    def _validate(self, path: str) -> None:
        for name, unit in LIMIT_UNITS.items():
            v = getattr(self, name)
            if v is None:
                continue
            v = _number(f"{path}.{name}", v)
            if v <= 0:
                raise ValueError(f"{path}.{name}: must be > 0 {unit}, got {v}")
            object.__setattr__(self, name, v)

    @classmethod
    def from_dict(cls, d: Mapping | None, path: str = "spec.limits") -> "Limits":
        if d is None:
            return cls()
        d = _mapping(path, d, tuple(LIMIT_UNITS))
        try:
            return cls(**dict(d))
        except ValueError as exc:
            raise _rebased(exc, "spec.limits", path) from None

    def to_dict(self) -> dict:
        return {name: getattr(self, name) for name in LIMIT_UNITS}


_TRAJECTORY_FIELDS = {"paper": ("kind",), "samples": ("kind", "t", "q"),
                      "sine": ("kind", "axis", "amplitude", "frequency", "centre", "duration")}


def trajectory_of(d: Mapping, path: str = "trajectory") -> tr.Trajectory:
    """The core trajectory a duty cycle's ``trajectory`` object describes: ``{"kind": "paper"}`` (eq. 98),
    ``{"kind": "samples", "t", "q"}`` (:func:`rpsp.trajectory.spline_trajectory`, as /dynamics/inverse takes
    it) or ``{"kind": "sine", "axis", "amplitude", "frequency", "centre", "duration"}``
    (:func:`rpsp.trajectory.sine_trajectory`)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{path}: must be an object with a 'kind', got {type(d).__name__}")
    kind = d.get("kind")
    if kind not in _TRAJECTORY_FIELDS:
        raise ValueError(f"{path}.kind: must be one of {list(_TRAJECTORY_FIELDS)}, got {kind!r}")
    fields = _TRAJECTORY_FIELDS[kind]
    _mapping(path, d, fields)
    missing = [k for k in fields if k not in d]
    if missing:
        raise ValueError(f"{path}.{missing[0]}: required for a {kind!r} trajectory")
    if kind == "paper":
        return tr.paper_trajectory()
    if kind == "sine":
        return tr.sine_trajectory(d["axis"], d["amplitude"], d["frequency"], d["centre"], d["duration"],
                                  name=path)
    try:
        return tr.spline_trajectory(d["t"], d["q"])
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        head = msg.split(":", 1)[0].strip()
        sub = head if head in ("t", "q") else "t"
        raise ValueError(f"{path}.{sub}: {msg.split(':', 1)[-1].strip()}") from None


@dataclass(frozen=True)
class DutyCycle:
    """A named motion the machine must play, sampled at ``n_samples`` uniformly spaced times over the
    trajectory's span (the samples /dynamics/inverse uses for that ``n_samples``)."""

    name: str
    trajectory: Mapping
    n_samples: int = DEFAULT_N_SAMPLES

    def __post_init__(self) -> None:
        self._validate("spec.duty_cycle")

    def _validate(self, path: str) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"{path}.name: must be a non-empty string, got {self.name!r}")
        if len(self.name) > MAX_NAME:
            raise ValueError(f"{path}.name: at most {MAX_NAME} characters, got {len(self.name)}")
        n = self.n_samples
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, numbers.Integral):
            raise ValueError(f"{path}.n_samples: must be an integer, got {n!r}")
        if not (2 <= int(n) <= tr.MAX_SAMPLES):
            raise ValueError(f"{path}.n_samples: must be in [2, {tr.MAX_SAMPLES}], got {n}")
        object.__setattr__(self, "n_samples", int(n))
        trajectory_of(self.trajectory, f"{path}.trajectory")  # validates; built again when played
        object.__setattr__(self, "trajectory", dict(self.trajectory))

    def build(self) -> tr.Trajectory:
        """The core :class:`rpsp.trajectory.Trajectory` of this duty cycle."""
        return trajectory_of(self.trajectory)

    @classmethod
    def from_dict(cls, d: Mapping, path: str = "spec.duty_cycle") -> "DutyCycle":
        d = _mapping(path, d, ("name", "trajectory", "n_samples"))
        for key in ("name", "trajectory"):
            if key not in d:
                raise ValueError(f"{path}.{key}: required")
        try:
            return cls(name=d["name"], trajectory=d["trajectory"], n_samples=d.get("n_samples", DEFAULT_N_SAMPLES))
        except ValueError as exc:
            raise _rebased(exc, "spec.duty_cycle", path) from None

    def to_dict(self) -> dict:
        traj = {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in self.trajectory.items()}
        return {"name": self.name, "trajectory": traj, "n_samples": self.n_samples}


@dataclass(frozen=True)
class Spec:
    """What a design must do: contain ``envelope`` (None: no envelope required), play every duty cycle
    without leaving the constraints or meeting a singularity, within ``limits``."""

    envelope: Envelope | None = None
    duty_cycles: tuple[DutyCycle, ...] = ()
    limits: Limits = field(default_factory=Limits)

    def __post_init__(self) -> None:
        if self.envelope is not None and not isinstance(self.envelope, Envelope):
            raise ValueError(f"spec.envelope: must be an Envelope or None, got {type(self.envelope).__name__}")
        if not isinstance(self.limits, Limits):
            raise ValueError(f"spec.limits: must be Limits, got {type(self.limits).__name__}")
        cycles = tuple(self.duty_cycles)
        if len(cycles) > MAX_DUTY_CYCLES:
            raise ValueError(f"spec.duty_cycles: at most {MAX_DUTY_CYCLES} duty cycles, got {len(cycles)}")
        seen: set[str] = set()
        for i, c in enumerate(cycles):
            if not isinstance(c, DutyCycle):
                raise ValueError(f"spec.duty_cycles[{i}]: must be a DutyCycle, got {type(c).__name__}")
            if c.name in seen:
                raise ValueError(f"spec.duty_cycles[{i}].name: {c.name!r} is used twice; names must be unique")
            seen.add(c.name)
        object.__setattr__(self, "duty_cycles", cycles)

    @classmethod
    def from_dict(cls, d: Mapping | None) -> "Spec":
        """A spec from its JSON form (every part optional; unknown fields are a ``ValueError``)."""
        if d is None:
            return cls()
        d = _mapping("spec", d, ("envelope", "duty_cycles", "limits"))
        env = d.get("envelope")
        cycles_raw = d.get("duty_cycles") or []
        if isinstance(cycles_raw, (str, bytes, Mapping)) or not isinstance(cycles_raw, (list, tuple)):
            raise ValueError(f"spec.duty_cycles: must be a list, got {type(cycles_raw).__name__}")
        if len(cycles_raw) > MAX_DUTY_CYCLES:
            raise ValueError(f"spec.duty_cycles: at most {MAX_DUTY_CYCLES} duty cycles, got {len(cycles_raw)}")
        cycles = tuple(DutyCycle.from_dict(c, f"spec.duty_cycles[{i}]") for i, c in enumerate(cycles_raw))
        return cls(envelope=None if env is None else Envelope.from_dict(env),
                   duty_cycles=cycles, limits=Limits.from_dict(d.get("limits")))

    def to_dict(self) -> dict:
        return {"envelope": None if self.envelope is None else self.envelope.to_dict(),
                "duty_cycles": [c.to_dict() for c in self.duty_cycles], "limits": self.limits.to_dict()}


# ---------------------------------------------------------------------------------------------------
# results


def _num(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _nums(x: Any) -> list:
    return [_num(v) for v in np.asarray(x, dtype=float).ravel()]


@dataclass
class EnvelopeCheck:
    """The envelope's n⁴ grid against the model's constraints.

    ``margin`` is the smallest normalised slack (:func:`rpsp.kinematics.constraint_slacks`: each constraint's
    distance to its limit over s_max − s_min, b_max − b_min, γ_max, kci_min or 1) of any constraint at any
    point: ≥ 0 exactly when ``contained``, negative otherwise (how far the worst point is past its limit).
    ``worst_pose`` is the point with that smallest slack, ``worst_constraints`` the constraints it violates
    (empty when contained) and ``binding_constraint`` the one whose slack is the margin. ``violations`` counts
    the points violating each constraint (names with none left out).
    """

    contained: bool
    n_points: int
    n_infeasible: int
    margin: float
    worst_pose: np.ndarray
    worst_constraints: list[str]
    binding_constraint: str
    violations: dict[str, int]

    def to_dict(self) -> dict:
        return {"contained": bool(self.contained), "n_points": int(self.n_points),
                "n_infeasible": int(self.n_infeasible), "margin": _num(self.margin),
                "worst_pose": _nums(self.worst_pose), "worst_constraints": list(self.worst_constraints),
                "binding_constraint": self.binding_constraint,
                "violations": {k: int(v) for k, v in self.violations.items()}}


@dataclass
class CycleCheck:
    """One duty cycle's sizing, from :func:`rpsp.dynamics.inverse_dynamics` at ``n_samples`` samples.

    Per leg i (arrays of 4): ``force_peak`` max |F_i| (N) and ``force_rms`` sqrt(mean F_i²) (N) over the
    samples that are not near-singular (KCI ≥ 1e-3: the samples of /dynamics/inverse's ``force_max_abs``, so
    max(force_peak) equals it; NaN when every sample is near-singular); ``speed_peak`` max |ṡ_i| (m/s) over
    every sample; ``leg_power_peak`` max |F_i·ṡ_i| (W, over the samples of the forces). Totals:
    ``power_peak``/``power_min`` max/min of the total input power Σ F_i·ṡ_i (W; /dynamics/inverse's
    ``power_max``/``power_min``); ``energy`` its net integral over the cycle (J, trapezoidal rule over the
    samples: the change of the machine's energy T + U, all a lossless machine needs with ideal
    regeneration) and ``energy_positive`` the integral of its positive part (J: what the supply delivers
    when braking power is wasted). ``kci_min`` the smallest KCI along the path; ``singular_times`` and
    ``singular_intervals`` the type-II singular instants and stretches (s); ``n_near_singular`` the samples
    with KCI < 1e-3; ``violations`` constraint name → [[t_from, t_to], ...] (s). ``exceeded`` names the
    limits exceeded (a limit whose quantity is NaN counts as exceeded), ``within_limits`` is it empty;
    ``meets_spec`` also needs no violation and no singular or near-singular sample, ``reasons`` say why not.
    """

    name: str
    n_samples: int
    duration: float
    force_peak: np.ndarray
    force_rms: np.ndarray
    speed_peak: np.ndarray
    leg_power_peak: np.ndarray
    power_peak: float
    power_min: float
    energy: float
    energy_positive: float
    kci_min: float
    singular_times: list[float]
    singular_intervals: list[list[float]]
    n_near_singular: int
    violations: dict[str, list[list[float]]]
    within_limits: bool
    exceeded: list[str]
    meets_spec: bool
    reasons: list[str]

    def to_dict(self) -> dict:
        return {"name": self.name, "n_samples": int(self.n_samples), "duration": _num(self.duration),
                "force_peak": _nums(self.force_peak), "force_rms": _nums(self.force_rms),
                "speed_peak": _nums(self.speed_peak), "leg_power_peak": _nums(self.leg_power_peak),
                "power_peak": _num(self.power_peak), "power_min": _num(self.power_min),
                "energy": _num(self.energy), "energy_positive": _num(self.energy_positive),
                "kci_min": _num(self.kci_min), "singular_times": _nums(self.singular_times),
                "singular_intervals": [_nums(iv) for iv in self.singular_intervals],
                "n_near_singular": int(self.n_near_singular),
                "violations": {k: [_nums(iv) for iv in v] for k, v in self.violations.items()},
                "within_limits": bool(self.within_limits), "exceeded": list(self.exceeded),
                "meets_spec": bool(self.meets_spec), "reasons": list(self.reasons)}


@dataclass
class DesignCheck:
    """One design against a spec: ``meets_spec`` when the envelope is contained and every duty cycle meets
    it; ``reasons`` (empty when it does) say what fails, each once."""

    meets_spec: bool
    reasons: list[str]
    envelope: EnvelopeCheck | None
    duty_cycles: list[CycleCheck]

    def to_dict(self) -> dict:
        return {"meets_spec": bool(self.meets_spec), "reasons": list(self.reasons),
                "envelope": None if self.envelope is None else self.envelope.to_dict(),
                "duty_cycles": [c.to_dict() for c in self.duty_cycles]}


# ---------------------------------------------------------------------------------------------------
# the checks


def check_envelope(model: Model, envelope: Envelope) -> EnvelopeCheck:
    """The envelope's n⁴ grid points against every constraint of ``model`` (eqs. 96c-g, KCI ≥ kci_min
    where the others hold), with the signed margin of :class:`EnvelopeCheck`."""
    q = envelope.points()
    data = pose_data(model, q)
    cons = evaluate_constraints(model, q, with_kci=True, data=data)
    slack = constraint_slacks(model, data.kin, cons)
    point = np.nanmin(slack, axis=1)  # slider_undefined is never NaN, so no row is all-NaN
    i = int(np.argmin(point))
    counts = cons.violated.sum(axis=0)
    return EnvelopeCheck(
        contained=bool(cons.feasible.all()), n_points=int(q.shape[0]), n_infeasible=int((~cons.feasible).sum()),
        margin=float(point[i]), worst_pose=q[i].copy(), worst_constraints=cons.names(i),
        binding_constraint=CONSTRAINT_NAMES[int(np.nanargmin(slack[i]))],
        violations={n: int(c) for n, c in zip(CONSTRAINT_NAMES, counts) if c})


def _fmt_t(intervals: list[list[float]]) -> str:
    parts = [f"{a:.4g}" if abs(b - a) < 1e-12 else f"{a:.4g}-{b:.4g}" for a, b in intervals[:3]]
    return ", ".join(parts) + (", ..." if len(intervals) > 3 else "")


def check_cycle(model: Model, cycle: DutyCycle, limits: Limits = Limits()) -> CycleCheck:
    """One duty cycle's sizing and verdict (:class:`CycleCheck`), from the inverse dynamics along it."""
    r = dynamics.inverse_dynamics(model, cycle.build(), n_samples=cycle.n_samples)
    ok = ~np.asarray(r.near_singular, dtype=bool)
    F = np.asarray(r.forces, dtype=float)
    P = np.asarray(r.powers, dtype=float)
    if ok.any():
        force_peak = np.max(np.abs(F[ok]), axis=0)
        force_rms = np.sqrt(np.mean(F[ok] ** 2, axis=0))
        leg_power_peak = np.max(np.abs(P[ok]), axis=0)
    else:
        force_peak = force_rms = leg_power_peak = np.full(4, np.nan)
    speed_peak = np.max(np.abs(np.asarray(r.stroke_rates, dtype=float)), axis=0)
    p = np.asarray(r.power_total, dtype=float)
    t = np.asarray(r.t, dtype=float)
    energy = float(np.trapezoid(p, t))
    energy_positive = float(np.trapezoid(np.maximum(p, 0.0), t))
    n_near = int((~ok).sum())
    label = f"duty cycle {cycle.name!r}"
    reasons: list[str] = []
    exceeded: list[str] = []
    measured = {"force_max": (force_peak, "peak |F_i|", "N"), "speed_max": (speed_peak, "peak |ds_i/dt|", "m/s"),
                "power_max": (leg_power_peak, "peak |F_i*ds_i/dt|", "W")}
    for name, (values, what, unit) in measured.items():
        lim = getattr(limits, name)
        if lim is None:
            continue
        if np.isnan(values).any():
            exceeded.append(name)
            reasons.append(f"{label}: {name} = {lim:g} {unit} cannot be shown to hold: {what} is undefined "
                           f"(every sample is near-singular)")
            continue
        leg = int(np.argmax(values))
        if values[leg] > lim:
            exceeded.append(name)
            reasons.append(f"{label}: {what} = {values[leg]:.6g} {unit} (leg {leg + 1}) exceeds "
                           f"{name} = {lim:g} {unit}")
    if r.violations:
        for cname, ivs in r.violations.items():
            reasons.append(f"{label}: leaves the constraint {cname} at t = {_fmt_t(ivs)} s")
    if r.singular_times:
        reasons.append(f"{label}: crosses a type-II singularity at t = "
                       f"{', '.join(f'{x:.6g}' for x in r.singular_times[:5])} s")
    if r.singular_intervals:
        reasons.append(f"{label}: stays on a type-II singularity over t = {_fmt_t(r.singular_intervals)} s")
    if n_near and not (r.singular_times or r.singular_intervals):
        reasons.append(f"{label}: {n_near} of {len(t)} samples are near-singular (KCI < "
                       f"{dynamics.NEAR_SINGULAR_KCI:g})")
    return CycleCheck(
        name=cycle.name, n_samples=int(len(t)), duration=float(t[-1] - t[0]), force_peak=force_peak,
        force_rms=force_rms, speed_peak=speed_peak, leg_power_peak=leg_power_peak,
        power_peak=float(r.power_max), power_min=float(r.power_min), energy=energy,
        energy_positive=energy_positive, kci_min=float(np.min(r.kci)),
        singular_times=[float(x) for x in r.singular_times],
        singular_intervals=[[float(a), float(b)] for a, b in r.singular_intervals], n_near_singular=n_near,
        violations={k: [[float(a), float(b)] for a, b in v] for k, v in (r.violations or {}).items()},
        within_limits=not exceeded, exceeded=exceeded, meets_spec=not reasons, reasons=reasons)


def check_design(model: Model, spec: Spec) -> DesignCheck:
    """``model`` against ``spec``: the envelope check, every duty cycle's sizing, one verdict with reasons.
    An impossible spec is an answer (``meets_spec`` False, the reasons), never an exception."""
    reasons: list[str] = []
    env = None
    if spec.envelope is not None:
        env = check_envelope(model, spec.envelope)
        if not env.contained:
            w = ", ".join(f"{x:.6g}" for x in env.worst_pose)
            reasons.append(f"envelope: {env.n_infeasible} of {env.n_points} points are outside the workspace "
                           f"(margin {env.margin:.4g}; worst [{w}] violates "
                           f"{', '.join(env.worst_constraints)})")
    cycles = [check_cycle(model, c, spec.limits) for c in spec.duty_cycles]
    for c in cycles:
        reasons.extend(c.reasons)
    return DesignCheck(meets_spec=not reasons, reasons=reasons, envelope=env, duty_cycles=cycles)
