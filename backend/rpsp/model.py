"""The 4RPSP+PS model: design variables, every other parameter, presets and validation.

A :class:`Model` is immutable; algorithms never change it (the Pinocchio model/data split: scratch lives in
the arrays the functions return). Build one with :func:`make_model`.

Units: metres, radians, kilograms, seconds; inertias in kg·m² about each body's own mass centre, expressed
in the body's local frame (docs/model.md, "Bodies").  The numbers are the paper's Appendix A and eqs. 96;
preset ``default`` relaxes the KCI threshold of eq. 96g from 0.3 to 0.05 because with 0.3 every design of
Table I has an empty workspace (docs/model.md, "Presets" and "What the paper's numerical example becomes").
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

#: Smallest spherical-joint range accepted (rad, 2.9°). The workspace lattice's angle cell is
#: 2·gamma_max/n_phi while the φz range it must cover is ±(π/2 + gamma_max), so the cells to probe grow as
#: 1/gamma_max: gamma_max = 5e-324 (found by schemathesis) divided by zero, and 1e-3 rad at `coarse` made a
#: 77-million-cell probe that held 9 GB for minutes. At 0.05 rad `coarse` probes 1.6 million cells.
GAMMA_MAX_MIN = 0.05

#: Bumped whenever a formula changes a number; part of every cache key.
MODEL_VERSION = "1"


@dataclass(frozen=True)
class ParamInfo:
    unit: str
    description: str
    kind: str = "scalar"  # "scalar" | "vector3" | "inertia"
    nonnegative: bool = True
    positive: bool = False


PARAMETERS: dict[str, ParamInfo] = {
    "a": ParamInfo("m", "radius of the base circle: distance from O to each R joint A_i (design variable)", positive=True),
    "alpha": ParamInfo("rad", "half-angle between the passive P-joint axes of legs 1 and 2 (design variable), in [0, pi/2]"),
    "l_pl": ParamInfo("m", "length of the passive PS leg (uniform bar)", positive=True),
    "l_cyl": ParamInfo("m", "distance from A_i to the cylinder's mass centre"),
    "l_pis": ParamInfo("m", "distance from B_i to the piston's mass centre"),
    "m_pl": ParamInfo("kg", "mass of the passive PS leg"),
    "m_mp": ParamInfo("kg", "mass of the moving platform"),
    "m_sc": ParamInfo("kg", "mass of the simulator cabin"),
    "m_cyl": ParamInfo("kg", "mass of one cylinder"),
    "m_pis": ParamInfo("kg", "mass of one piston"),
    "m_bl": ParamInfo("kg", "mass of one sliding block"),
    "d_sc": ParamInfo("m", "cabin mass centre relative to C, in the platform frame", kind="vector3", nonnegative=False),
    "I_mp": ParamInfo("kg*m^2", "platform inertia about its mass centre C, platform frame", kind="inertia"),
    "I_sc": ParamInfo("kg*m^2", "cabin inertia about its mass centre, platform frame", kind="inertia"),
    "I_cyl": ParamInfo("kg*m^2", "cylinder inertia about its mass centre, leg frame [e_i, f_i x e_i, f_i]", kind="inertia"),
    "I_pis": ParamInfo("kg*m^2", "piston inertia about its mass centre, leg frame", kind="inertia"),
    "I_bl": ParamInfo("kg*m^2", "block inertia about its mass centre, block frame [r_i, k_mp x r_i, k_mp]", kind="inertia"),
    "g": ParamInfo("m/s^2", "gravitational acceleration (along -z)"),
    "s_min": ParamInfo("m", "minimum actuator stroke s_i (eq. 96c)", positive=True),
    "s_max": ParamInfo("m", "maximum actuator stroke s_i (eq. 96c)", positive=True),
    "gamma_max": ParamInfo("rad", "maximum spherical-joint angle (eqs. 96d-e)", positive=True),
    "b_min": ParamInfo("m", "minimum slider offset b_i (eq. 96f)"),
    "b_max": ParamInfo("m", "maximum slider offset b_i (eq. 96f)", positive=True),
    "kci_min": ParamInfo("1", "minimum kinematic conditioning index sigma_min/sigma_max of J_PM (eq. 96g); 0 disables the filter"),
    "a_min": ParamInfo("m", "lower bound of the design variable a (eq. 96a)", positive=True),
    "a_max": ParamInfo("m", "upper bound of the design variable a (eq. 96a)", positive=True),
}

_APPENDIX_A: dict[str, Any] = {
    "a": 0.5,
    "alpha": math.pi / 4,
    "l_pl": 1.5,
    "l_cyl": 0.55,
    "l_pis": 0.5,
    "m_pl": 1.5,
    "m_mp": 3.5,
    "m_sc": 14.0,
    "m_cyl": 1.75,
    "m_pis": 1.65,
    "m_bl": 0.25,
    "d_sc": (0.0, 0.0, 1.1),
    "I_mp": (1.82, 1.82, 1.65),
    "I_sc": (10.82, 7.33, 8.54),
    "I_cyl": (0.89, 0.89, 0.24),
    "I_pis": (0.79, 0.79, 0.33),
    "I_bl": (0.33, 0.23, 0.27),
    "g": 9.81,
    "s_min": 1.8,
    "s_max": 2.2,
    "gamma_max": math.radians(40.0),
    "b_min": 0.0,
    "b_max": 1.1,
    "kci_min": 0.3,
    "a_min": 0.45,
    "a_max": 1.5,
}

#: Named parameter sets. ``paper`` is Appendix A and eqs. 96 literally; ``default`` differs only in
#: ``kci_min`` (0.05 instead of 0.3: with 0.3 every Table I design has an empty workspace).
PRESETS: dict[str, dict[str, Any]] = {
    "paper": dict(_APPENDIX_A),
    "default": {**_APPENDIX_A, "kci_min": 0.05},
}

#: The reference non-optimal design and the four optimal designs of Table I: (a [m], alpha [rad]).
TABLE_I_DESIGNS: dict[str, tuple[float, float]] = {
    "mogeo_1": (0.83, 0.46),
    "mogeo_2": (0.96, 0.69),
    "mopso_1": (0.84, 0.45),
    "mopso_2": (0.99, 0.70),
    "non_optimal": (0.5, math.pi / 4),
}


def _as_inertia(name: str, value: Any) -> np.ndarray:
    arr = _numeric_array(name, value)
    if arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3):
        raise ValueError(f"{name}: an inertia must be 3 principal moments or a 3x3 matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {arr.tolist()}")
    if not np.allclose(arr, arr.T, atol=1e-12 * max(1.0, float(np.abs(arr).max()))):
        raise ValueError(f"{name}: an inertia matrix must be symmetric")
    eig = np.linalg.eigvalsh(arr)
    if eig.min() <= 0:
        raise ValueError(f"{name}: an inertia matrix must be positive definite (smallest eigenvalue {eig.min():.3g})")
    # Triangle inequality of principal moments (a physical rigid body).
    if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
        raise ValueError(f"{name}: principal moments {eig.tolist()} violate the triangle inequality of a rigid body")
    return arr


@dataclass(frozen=True, eq=False)
class Model:
    """Every parameter of one 4RPSP+PS machine. Build with :func:`make_model`; never mutate."""

    a: float
    alpha: float
    l_pl: float
    l_cyl: float
    l_pis: float
    m_pl: float
    m_mp: float
    m_sc: float
    m_cyl: float
    m_pis: float
    m_bl: float
    d_sc: np.ndarray
    I_mp: np.ndarray
    I_sc: np.ndarray
    I_cyl: np.ndarray
    I_pis: np.ndarray
    I_bl: np.ndarray
    g: float
    s_min: float
    s_max: float
    gamma_max: float
    b_min: float
    b_max: float
    kci_min: float
    a_min: float
    a_max: float
    preset: str = "default"

    # ---- derived geometry (cheap, computed on access) -------------------------------------------
    @property
    def e(self) -> np.ndarray:
        """R-joint axes e_i, shape (4, 3) (eq. 3)."""
        return _E_AXES

    @property
    def A(self) -> np.ndarray:
        """R-joint centres A_i = a·e_i, shape (4, 3)."""
        return self.a * _E_AXES

    @property
    def r_mp(self) -> np.ndarray:
        """Passive P-joint axes in the platform frame, shape (4, 3) (eq. 2)."""
        c, s = math.cos(self.alpha), math.sin(self.alpha)
        r1 = np.array([c, -s, 0.0])
        r2 = np.array([c, s, 0.0])
        return np.stack([r1, r2, -r1, -r2])

    @property
    def total_mass(self) -> float:
        return self.m_pl + self.m_mp + self.m_sc + 4 * (self.m_cyl + self.m_pis + self.m_bl)

    # ---- serialisation -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            out[f.name] = v
        return out

    def overrides(self) -> dict[str, Any]:
        """Parameters that differ from this model's preset (JSON-ready)."""
        base = make_model(self.a, self.alpha, preset=self.preset).to_dict()
        mine = self.to_dict()
        return {k: v for k, v in mine.items() if k not in ("a", "alpha", "preset") and v != base[k]}

    def cache_key(self) -> str:
        """Stable hash of every parameter and the model version (independent of the preset's name).

        Exact, not rounded: JSON writes each float as its shortest round-tripping repr, so two models share
        a key only when every parameter is the same double (a = 0.7 + 0.1 and a = 0.8 give two keys), and a
        cached result is always the one these very parameters produce."""
        d = self.to_dict()
        d.pop("preset")
        payload = json.dumps({"v": MODEL_VERSION, "p": d}, sort_keys=True, separators=(",", ":"),
                             default=lambda x: float(x))
        return hashlib.sha256(payload.encode()).hexdigest()[:32]

    def with_params(self, **params: Any) -> "Model":
        """A copy with some parameters (or ``a``/``alpha``) replaced, validated like :func:`make_model`."""
        unknown = sorted(set(params) - set(PARAMETERS))
        if unknown:
            raise ValueError(f"params: unknown parameter name(s) {unknown}")
        a = params.pop("a", self.a)
        alpha = params.pop("alpha", self.alpha)
        d = {k: v for k, v in self.to_dict().items() if k not in ("a", "alpha", "preset")}
        d.update(params)
        return _build(a, alpha, self.preset, d)

    def __repr__(self) -> str:
        return f"Model(a={self.a!r}, alpha={self.alpha!r}, preset={self.preset!r})"


_E_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_E_AXES.setflags(write=False)


def block_group_inertia(model: Model) -> np.ndarray:
    """Σ_i F_i·Ī_bl·F_iᵀ (kg·m², platform frame), F_i = [r_mp,i, k×r_mp,i, k] (eq. 37): the four blocks turn
    rigidly with the platform, so their rotational inertia is one constant platform-frame matrix."""
    r = model.r_mp
    k = np.broadcast_to(np.array([0.0, 0.0, 1.0]), r.shape)
    F = np.stack([r, np.cross(k, r), k], -1)
    return np.einsum("iab,bc,idc->ad", F, model.I_bl, F)


def _is_real(value: Any) -> bool:
    """A real number: int, float, numpy integer/floating scalar or 0-d array; not bool, str or anything else."""
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _all_real(raw: Any) -> bool:
    if isinstance(raw, np.ndarray) and raw.ndim > 0:
        return raw.dtype.kind in "iuf"
    if isinstance(raw, (list, tuple)):
        return all(_all_real(v) for v in raw)
    return _is_real(raw)


def _numeric_array(name: str, raw: Any) -> np.ndarray:
    """``raw`` as a float array, refusing bools, strings and other non-numbers anywhere inside it."""
    if not _all_real(raw):
        raise ValueError(f"{name}: must be numbers (int or float, not bool or str), got {raw!r}")
    try:
        return np.asarray(raw, dtype=float)
    except ValueError:  # a ragged nesting
        raise ValueError(f"{name}: must be 3 numbers or a 3x3 matrix, got {raw!r}") from None


def _check_scalar(name: str, value: Any) -> float:
    if not _is_real(value):
        raise ValueError(f"{name}: must be a number (int or float, not bool or str), got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")
    info = PARAMETERS[name]
    unit = "" if info.unit == "1" else f" {info.unit}"  # a dimensionless quantity prints no unit
    if info.positive and v <= 0:
        raise ValueError(f"{name}: must be > 0{unit}, got {v}")
    if info.nonnegative and v < 0:
        raise ValueError(f"{name}: must be >= 0{unit}, got {v}")
    return v


def _build(a: Any, alpha: Any, preset: str, params: Mapping[str, Any]) -> Model:
    values: dict[str, Any] = {}
    for name, raw in params.items():
        info = PARAMETERS[name]
        if info.kind == "inertia":
            values[name] = _as_inertia(name, raw)
        elif info.kind == "vector3":
            arr = _numeric_array(name, raw)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: must be 3 finite numbers, got {raw!r}")
            values[name] = arr
        else:
            values[name] = _check_scalar(name, raw)
    a = _check_scalar("a", a)
    alpha = _check_scalar("alpha", alpha)
    if not (0.0 <= alpha <= math.pi / 2):
        raise ValueError(f"alpha: must be in [0, pi/2] rad, got {alpha}")
    if values["a_min"] >= values["a_max"]:
        raise ValueError(f"a_min: must be < a_max, got {values['a_min']} >= {values['a_max']}")
    if not (values["a_min"] <= a <= values["a_max"]):
        raise ValueError(f"a: must be in [a_min, a_max] = [{values['a_min']}, {values['a_max']}] m, got {a}")
    if values["s_min"] >= values["s_max"]:
        raise ValueError(f"s_min: must be < s_max, got {values['s_min']} >= {values['s_max']}")
    if values["b_min"] >= values["b_max"]:
        raise ValueError(f"b_min: must be < b_max, got {values['b_min']} >= {values['b_max']}")
    if values["gamma_max"] > math.pi / 2:
        raise ValueError(f"gamma_max: must be <= pi/2 rad, got {values['gamma_max']}")
    if values["gamma_max"] < GAMMA_MAX_MIN:
        raise ValueError(f"gamma_max: must be >= {GAMMA_MAX_MIN} rad (a joint that cannot turn leaves no "
                         f"workspace to grid), got {values['gamma_max']}")
    if values["kci_min"] >= 1.0:
        raise ValueError(f"kci_min: must be < 1 (KCI is at most 1), got {values['kci_min']}")
    if values["l_cyl"] > values["s_max"] or values["l_pis"] > values["s_max"]:
        raise ValueError("l_cyl/l_pis: a mass-centre offset longer than the longest stroke is unphysical")
    for arr in values.values():
        if isinstance(arr, np.ndarray):
            arr.setflags(write=False)
    return Model(a=a, alpha=alpha, preset=preset, **values)


def make_model(a: float | None = None, alpha: float | None = None, preset: str = "default",
               params: Mapping[str, Any] | None = None) -> Model:
    """Build a validated, immutable :class:`Model`.

    Parameters
    ----------
    a, alpha : design variables (m, rad); ``None`` takes the preset's (the non-optimal design 0.5, pi/4).
    preset : ``"default"`` (kci_min = 0.05) or ``"paper"`` (Appendix A and eqs. 96 literally).
    params : overrides of any other parameter by name (see :data:`PARAMETERS`).

    Raises
    ------
    ValueError naming the parameter and the reason (unknown name, NaN/inf, negative length or mass,
    non-positive-definite inertia, alpha outside [0, pi/2], a outside [a_min, a_max], ...).
    """
    if preset not in PRESETS:
        raise ValueError(f"preset: unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    params = dict(params or {})
    unknown = sorted(set(params) - set(PARAMETERS))
    if unknown:
        raise ValueError(f"params: unknown parameter name(s) {unknown}; known: {sorted(PARAMETERS)}")
    if "a" in params or "alpha" in params:
        raise ValueError("params: 'a' and 'alpha' are design variables; pass them as a= and alpha=")
    base = dict(PRESETS[preset])
    a = base.pop("a") if a is None else a
    alpha = base.pop("alpha") if alpha is None else alpha
    base.pop("a", None)
    base.pop("alpha", None)
    base.update(params)
    return _build(a, alpha, preset, base)
