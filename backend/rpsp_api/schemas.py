"""Request and response models. Field constraints carry the physical limits and units (SI throughout).

Static bounds here are the physical ones (from the core's presets); the configurable request limits
(``Settings.max_*``) are checked in :mod:`rpsp_api.deps` and answered with a 422 naming the limit.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, Strict as StrictType, create_model, field_serializer,
                      model_serializer, model_validator)
from rpsp.design_space import OBJECTIVES, VARIABLE_NAMES
from rpsp.kinematics import CONSTRAINT_NAMES, PHI_Y_LIMIT
from rpsp.model import GAMMA_MAX_MIN, PARAMETERS, PRESETS
from rpsp.spec import DEFAULT_N_SAMPLES, ENVELOPE_N_MAX, MAX_DUTY_CYCLES, MAX_NAME
from rpsp.trajectory import SINE_AXES

A_MIN = float(PRESETS["default"]["a_min"])
A_MAX = float(PRESETS["default"]["a_max"])
HALF_PI = math.pi / 2

Finite = Annotated[float, Field(allow_inf_nan=False)]
#: a parameter value: a scalar, 3 numbers (d_sc, principal moments) or a 3x3 inertia matrix
ParamNumber = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
Vec3 = Annotated[list[ParamNumber], Field(min_length=3, max_length=3)]
ParamName = Literal[tuple(n for n in PARAMETERS if n not in ("a", "alpha"))]  # type: ignore[valid-type]

def _integral(v):
    """A JSON number with no fractional part is an integer (JSON Schema's ``integer``): 40.0 -> 40; bools and
    strings are left for the strict check to refuse."""
    return int(v) if isinstance(v, float) and v.is_integer() and abs(v) < 2**53 else v


#: a request's integer: strict (no "40", no true), but 40.0 is 40, as JSON Schema has it
Int = Annotated[int, BeforeValidator(_integral)]

H = Annotated[float, StrictType(), Field(allow_inf_nan=False, ge=0.01, le=10.0, description="heave h (m), >= 1 cm")]
Angle = Annotated[float, StrictType(), Field(allow_inf_nan=False, ge=-10.0, le=10.0, description="angle (rad)")]
#: |phi_y| below the core's PHI_Y_LIMIT (just under π/2): eq. 4's Euler angles are singular at π/2
AngleY = Annotated[float, StrictType(), Field(allow_inf_nan=False, gt=-PHI_Y_LIMIT, lt=PHI_Y_LIMIT,
                                               description="phi_y (rad), |phi_y| < π/2 (the core's limit "
                                                           "PHI_Y_LIMIT, just under it)")]
#: a JSON array of 4 numbers (lax only in taking an array for the tuple; each number is strict)
Pose = Annotated[tuple[H, Angle, AngleY, Angle], Field(strict=False, description="[h (m), phi_x, phi_y, phi_z (rad)], "
                                                      "R = Rz·Ry·Rx", examples=[[1.9, 0.05, -0.02, 0.1]])]


def _param_type(name: str):
    """The JSON type of one model parameter, with every bound of it alone that the core checks (pairs such
    as s_min < s_max, a positive-definite inertia and the rigid-body triangle inequality are checked by the
    core: a 422 naming the parameter)."""
    info = PARAMETERS[name]
    if info.kind == "vector3":
        return Vec3
    lo = {"gt": 0.0} if info.positive else {"ge": 0.0} if info.nonnegative else {"ge": -1e6}
    if info.kind == "inertia":
        moment = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1e6)]
        row = Annotated[list[ParamNumber], Field(min_length=3, max_length=3)]
        return Union[Annotated[list[moment], Field(min_length=3, max_length=3,
                                                    description="principal moments (kg·m²)")],
                     Annotated[list[row], Field(min_length=3, max_length=3,
                                                description="symmetric positive-definite 3×3 matrix (kg·m²)")]]
    hi = {"le": math.pi / 2} if name == "gamma_max" else {"lt": 1.0} if name == "kci_min" else {"le": 1e6}
    if name == "gamma_max":
        lo = {"ge": GAMMA_MAX_MIN}
    return Annotated[float, Field(allow_inf_nan=False, **lo, **hi)]


#: overrides of the model parameters by name, each with its unit and shape (GET /api/v1/designs/parameters)
Params = create_model(
    "Params", __config__=ConfigDict(extra="forbid", strict=True, json_schema_extra={"description": (
        "Overrides of model parameters by name (SI units), each bounded on its own here; the core also checks "
        "the pairs: s_min < s_max, b_min < b_max, a_min < a_max with a in [a_min, a_max], l_cyl and l_pis "
        "<= s_max, and every inertia symmetric positive definite with principal moments meeting the "
        "triangle inequality (a 422 naming the parameter).")}),
    **{n: (_param_type(n) | None, Field(None, description=f"{PARAMETERS[n].description} ({PARAMETERS[n].unit})"))
       for n in PARAMETERS if n not in ("a", "alpha")})


def _params_dict(p) -> dict | None:
    """The overrides a client gave, as the core takes them (names left out are the preset's)."""
    return None if p is None else p.model_dump(exclude_none=True)


class Strict(BaseModel):
    """Requests: unknown fields are errors; no lax coercion (``false`` or ``"1"`` is not a number)."""

    model_config = ConfigDict(extra="forbid", strict=True)


#: the error bars of an evaluated design, one description wherever a response carries them
VolumeError = Annotated[float | None, Field(description="Estimated error of V_T: one standard deviation, "
                                                        "absolute (m·rad³); null when empty.")]
GammaPtError = Annotated[float | None, Field(description="Estimated error of Γ_pt: one standard deviation, "
                                                         "absolute (W); null when empty.")]
VolumeRelError = Annotated[float | None, Field(description="volume_error / V_T (1, one standard deviation).")]
GammaPtRelError = Annotated[float | None, Field(description="gamma_pt_error / Γ_pt (1, one standard "
                                                            "deviation).")]


class Response(BaseModel):
    """Responses: every field is declared (``additionalProperties: false`` in the document), so a field
    added to a result without a declaration fails validation and the contract tests."""

    model_config = ConfigDict(extra="forbid")


class GridShape(Response):
    n_h: int = Field(..., description="Grid points along h.")
    n_phi: int = Field(..., description="Grid points along each Euler angle.")


# ---- designs ----------------------------------------------------------------------------------------
class Design(Strict):
    a: float = Field(..., ge=A_MIN, le=A_MAX, allow_inf_nan=False,
                     description=f"Base radius a (m): distance from O to each R joint, in [{A_MIN}, {A_MAX}].",
                     examples=[0.83])
    alpha: float = Field(..., ge=0.0, le=HALF_PI, allow_inf_nan=False,
                         description="Half-angle alpha (rad) between the P-joint axes of legs 1 and 2, in [0, pi/2].",
                         examples=[0.46])
    preset: Literal["default", "paper"] = Field(
        "default", description="Parameter set: 'paper' (Appendix A, eqs. 96, kci_min 0.3) or 'default' (kci_min 0.05).")
    params: Params | None = Field(  # type: ignore[valid-type]
        None, description="Overrides of other parameters by name (SI units; see GET /api/v1/designs/parameters).",
        examples=[{"kci_min": 0.1, "m_sc": 14.0}])

    @field_serializer("params")
    def _ser_params(self, p):
        return _params_dict(p)

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={
        "examples": [{"a": 0.83, "alpha": 0.46, "preset": "default", "params": {"kci_min": 0.1}}]})


class ResolutionGrid(Strict):
    n_h: Int = Field(..., ge=2, le=1024, description="Grid points along h.", examples=[12])
    n_phi: Int = Field(..., ge=2, le=1024, description="Grid points along each Euler angle.", examples=[12])


Resolution = Union[Literal["coarse", "standard", "fine"], ResolutionGrid]
RESOLUTION_FIELD = Field("standard", description="Workspace grid: a named resolution or {n_h, n_phi}.",
                         examples=["coarse"])


class EvaluateRequest(Strict):
    design: Design
    resolution: Resolution = RESOLUTION_FIELD


class Evaluation(Response):
    a: float = Field(..., description="Base radius a (m).")
    alpha: float = Field(..., description="Half-angle alpha (rad).")
    volume: float | None = Field(None, description="Workspace volume V_T (m·rad³).")
    inv_volume: float | None = Field(None, description="1/V_T (1/(m·rad³); objective 1, minimised); null when "
                                                       "the workspace is empty.")
    gamma_pt: float | None = Field(None, description="Mean power index Γ_pt over the workspace (W; objective "
                                                     "2, minimised); null when the workspace is empty.")
    n_feasible: int = Field(..., description="Feasible grid points.")
    h_range: list[float | None] | None = Field(None, description="[h_min, h_max] of the workspace (m).")
    kci_max: float | None = Field(None, description="Largest KCI (1) on the grid over the poses meeting every "
                                                    "other constraint.")
    empty: bool = Field(..., description="True when no grid point is feasible.")
    empty_reason: str | None = Field(None, description="Why the workspace is empty (the constraint that "
                                                       "empties it), when it is.")
    infeasibility: float | None = Field(..., description="0 for a non-empty workspace; > 0, growing with the "
                                                         "distance from feasibility, for an empty one (what "
                                                         "optimisers push down); null when not finite.")
    resolution: GridShape = Field(..., description="The grid the numbers were computed on.")
    convention: str = Field(..., description="Angular-velocity convention of λ_pt ('twist': ‖ω‖ of the "
                                             "platform's angular velocity).")
    characteristic_length: float = Field(..., description="D of eq. 62 (m): the length that weighs the "
                                                          "platform's linear against its angular speed in λ_pt.")
    volume_mode: str = Field(..., description="'4d' (V_T integrated over h and the angles) or 'literal' "
                                              "(eq. 92 summed over h slices).")
    lambda_max: float | None = Field(None, description="Largest λ_pt over the workspace (W).")
    lambda_min: float | None = Field(None, description="Smallest λ_pt over the workspace (W).")
    max_residual: float | None = Field(None, description="Largest stationarity residual of the λ_pt "
                                                         "maximiser (W), a convergence check.")
    n_evaluated: int = Field(..., description="Poses evaluated (lattice cells and sub-points).")
    notes: list[str] = Field(..., description="Remarks of the core on this evaluation (e.g. a grown box).")
    volume_error: VolumeError = None
    gamma_pt_error: GammaPtError = None
    volume_rel_error: VolumeRelError = None
    gamma_pt_rel_error: GammaPtRelError = None
    tolerance: float | None = Field(None, description="A named resolution's promise (1): 2σ relative errors of "
                                                      "V_T and Γ_pt at most this (coarse 0.03, standard 0.01, "
                                                      "fine 0.003); null for an explicit grid.")
    tolerance_met: bool | None = Field(None, description="Whether the tolerance was met (the grid refined up to "
                                                         "its cost cap where needed; `resolution` is the grid "
                                                         "used); null for an explicit grid or an empty result.")
    requested_resolution: str | GridShape | None = Field(None, description="The resolution asked for: a preset "
                                                                          "name or the explicit grid.")
    key: str = Field(..., description="Cache key of this evaluation (design, resolution, model version).")
    cached: bool = Field(..., description="True when served from the cache.")
    compute_wall_s: float | None = Field(None, description="Time the core took to compute it (s), when it "
                                                           "was computed (also for a cache hit).")
    wall_s: float = Field(..., description="Time this request took (s).")


class WorkspaceSliceRequest(Strict):
    design: Design
    h: float = Field(..., gt=0, le=10.0, allow_inf_nan=False,
                     description="Heave h (m) of the slice; every feasible orientation at this h is returned "
                             "(none below the reachable heaves).", examples=[1.95])
    n_phi: Int = Field(24, ge=4, le=96,
                       description="Angle cells per axis: Δφ = 2·gamma_max/n_phi (rad) for φx, φy over "
                                   "±gamma_max and for φz over the whole feasible φz range (at most max_n_phi).",
                       examples=[16])


class WorkspaceSlice(Response):
    h: float = Field(..., description="Heave of the slice (m).")
    points: list[list[float]] = Field(..., description="Feasible orientations [phi_x, phi_y, phi_z] (rad): "
                                                       "cell centres of the workspace lattice.")
    lambda_pt: list[float | None] = Field(..., description="Power index λ_pt (W) at each point (‖ν‖ = 1, twist).")
    volume_rad3: float = Field(..., description="Orientation volume of the slice (rad³): points × Δφ³.")
    n_phi: int = Field(..., description="Angle cells per axis over 2·gamma_max.")
    dphi: float = Field(..., description="Cell size Δφ (rad).")
    n_feasible: int = Field(..., description="Number of points.")
    n_grid: int = Field(..., description="Lattice cells evaluated in the final box (n_phi² × φz cells).")
    phi_z_range: list[float] | None = Field(None, description="[first, last] φz cell centre of that box (rad); "
                                                              "null when nothing is feasible.")
    kci_max: float | None = Field(None, description="Largest KCI over the cells meeting every other constraint.")
    n_evaluated: int = Field(..., description="Lattice cells evaluated, every grown box included.")
    characteristic_length: float = Field(..., description="D of eq. 62 (m) used for λ_pt.")
    convention: str = Field(..., description="Angular-velocity convention of λ_pt ('twist').")
    notes: list[str] = Field(..., description="Remarks of the core on this slice.")
    key: str = Field(..., description="Cache key of this slice.")
    cached: bool = Field(..., description="True when served from the cache.")
    compute_wall_s: float | None = Field(None, description="Time the core took to compute it (s).")
    wall_s: float = Field(..., description="Time this request took (s).")


class ParameterInfo(Response):
    unit: str = Field(..., description="SI unit of the value ('1' for a ratio).")
    description: str = Field(..., description="What the parameter is.")
    kind: str = Field(..., description="Shape of the value: 'scalar', 'vector3' or 'inertia' (3 principal "
                                       "moments or a 3×3 matrix).")


def _value_type(name: str):
    kind = PARAMETERS[name].kind
    if kind == "vector3":
        return list[float]
    if kind == "inertia":
        return Union[list[float], list[list[float]]]
    return float


#: every model parameter by name: unit, description, shape
ParameterTable = create_model(
    "ParameterTable", __base__=Response,
    **{n: (ParameterInfo, Field(..., description=PARAMETERS[n].description)) for n in PARAMETERS})
#: one preset's value of every parameter (SI units; inertias as principal moments or a 3×3 matrix)
PresetValues = create_model(
    "PresetValues", __base__=Response,
    **{n: (_value_type(n), Field(..., description=f"{PARAMETERS[n].unit}")) for n in PARAMETERS})
Presets = create_model("Presets", __base__=Response,
                       **{name: (PresetValues, Field(..., description=f"The '{name}' preset.")) for name in PRESETS})


class ParametersResponse(Response):
    parameters: ParameterTable = Field(..., description="Every model parameter by name.")  # type: ignore
    presets: Presets = Field(..., description="The presets' parameter values (SI).")  # type: ignore


# ---- kinematics ---------------------------------------------------------------------------------------
class InverseKinematicsRequest(Strict):
    design: Design
    poses: list[Pose] = Field(..., min_length=1, description="Poses q = [h, phi_x, phi_y, phi_z] (at most max_poses).")


class InverseKinematicsResponse(Response):
    strokes: list[list[float | None]] = Field(..., description="Actuator strokes s_i (m), one row per pose.")
    slider_offsets: list[list[float | None]] = Field(..., description="Slider offsets b_i (m); null where undefined.")
    kci: list[float | None] = Field(..., description="Kinematic conditioning index (1).")
    feasible: list[bool] = Field(..., description="True where the pose meets every constraint (eqs. 96c-g, KCI).")
    violations: list[list[str]] = Field(..., description="Names of the violated constraints per pose.")


# ---- dynamics -----------------------------------------------------------------------------------------
class PaperTrajectory(Strict):
    kind: Literal["paper"] = Field(..., description="Eq. 98 over 0..2π s.", json_schema_extra={"default": "paper"})


class SampledTrajectory(Strict):
    kind: Literal["samples"] = Field(..., description="Your own samples; the service differentiates a smooth (C²) "
                                                      "interpolant of them.", json_schema_extra={"default": "samples"})
    t: list[Finite] = Field(..., min_length=4, description="Strictly increasing sample times (s).")
    q: list[Pose] = Field(..., min_length=4, description="Poses at the sample times.")

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.t) != len(self.q):
            raise ValueError(f"t and q must have the same length, got {len(self.t)} and {len(self.q)}")
        if any(b <= a for a, b in zip(self.t, self.t[1:])):
            raise ValueError("t must be strictly increasing")
        return self


Trajectory = Annotated[Union[PaperTrajectory, SampledTrajectory], Field(discriminator="kind")]


class InverseDynamicsRequest(Strict):
    design: Design
    trajectory: Trajectory
    n_samples: Int = Field(201, ge=4, description="Output samples (at most max_trajectory_samples).")


Intervals = list[list[float | None]]


class _Sparse(Response):
    """A map with declared keys: the keys whose value is null are left out of the answer."""

    @model_serializer(mode="wrap")
    def _drop_nulls(self, handler):
        return {k: v for k, v in handler(self).items() if v is not None}


#: constraint name -> the [t_from, t_to] intervals (s) where it is violated; names with no violation are absent
Violations = create_model(
    "Violations", __base__=_Sparse,
    **{n: (Intervals | None, Field(None, description=f"Intervals [[t_from, t_to], ...] (s) where {n} is "
                                                     "violated."))
       for n in CONSTRAINT_NAMES})


class InverseDynamicsResponse(Response):
    t: list[float | None] = Field(..., description="Sample times (s).")
    q: list[list[float | None]] = Field(..., description="Poses [h (m), phi_x, phi_y, phi_z (rad)] at t.")
    strokes: list[list[float | None]] = Field(..., description="Actuator strokes s_i (m) at t.")
    stroke_rates: list[list[float | None]] = Field(..., description="Stroke rates ṡ_i (m/s) at t.")
    forces: list[list[float | None]] = Field(..., description="Actuator forces F_i (N); null where singular.")
    powers: list[list[float | None]] = Field(..., description="Leg input powers F_i·ṡ_i (W).")
    power_total: list[float | None] = Field(..., description="Total input power Σ F_i·ṡ_i (W).")
    power_max: float | None = Field(..., description="Largest total input power over the samples (W).")
    power_min: float | None = Field(..., description="Smallest total input power over the samples (W; "
                                                     "negative = regenerating).")
    kci: list[float | None] = Field(..., description="Kinematic conditioning index (1) at t.")
    near_singular: list[bool] = Field(..., description="True at the samples with KCI < 1e-3 (forces there "
                                                       "are dominated by the singularity).")
    singular_times: list[float | None] = Field(..., description="Instants of a type-II singularity (s).")
    singular_intervals: list[list[float | None]] = Field(
        default_factory=list, description="Time intervals [[t_from, t_to], ...] (s) over which the trajectory "
                                          "stays on a type-II singularity (det J_fwd zero to rounding).")
    force_max_abs: float | None = Field(
        None, description="Largest |actuator force| (N) over the samples that are not near-singular "
                          "(KCI >= 1e-3); null when every sample is (see force_max_abs_reason).")
    force_max_abs_reason: str | None = Field(None, description="Why force_max_abs is null.")
    violations: Violations = Field(  # type: ignore[valid-type]
        ..., description="Constraint name -> time intervals [[t_from, t_to], ...] (s) where it is violated.")


class ForwardDynamicsRequest(Strict):
    design: Design
    trajectory: Trajectory
    t_end: float = Field(1.0, ge=1e-3, allow_inf_nan=False,
                         description="Simulated span (s) from the trajectory's start, at least 1 ms, at most "
                                     "max_t_end.")
    n_samples: Int = Field(200, ge=4, description="Output samples (at most max_trajectory_samples).")


class ForwardDynamicsResponse(Response):
    t: list[float | None] = Field(..., description="Sample times (s); they stop at the last accepted step "
                                                   "when success is false.")
    q: list[list[float | None]] = Field(..., description="Simulated poses [h (m), phi_x, phi_y, phi_z (rad)].")
    q_reference: list[list[float | None]] = Field(..., description="The trajectory's poses at t (m, rad).")
    deviation: list[float | None] = Field(..., description="max over coordinates of |q - q_reference| at each "
                                                           "sample (m or rad).")
    max_deviation: float | None = Field(..., description="max |q - q_reference| over samples and coordinates "
                                                         "(m or rad).")
    success: bool = Field(..., description="False when the integration did not reach t_end (see reason).")
    message: str = Field(..., description="The integrator's own message.")
    reason: str | None = Field(None, description="Why success is false, e.g. non-finite forces at a singular "
                                                 "pose, with the time (s).")
    warning: str | None = Field(None, description="Set when the motion crosses or stays on a type-II "
                                                  "singularity: the replay is not physically meaningful past "
                                                  "the time (s) it names.")
    singular_times: list[float | None] = Field(
        default_factory=list, description="Instants (s) where the simulated motion crosses a type-II "
                                          "singularity (det J_fwd changes sign).")
    singular_intervals: list[list[float | None]] = Field(
        default_factory=list, description="Time intervals [[t_from, t_to], ...] (s) over which the simulated "
                                          "motion stays on a type-II singularity.")
    force_peak: float | None = Field(None, description="Largest |actuator force| (N) fed to the integrator; "
                                                       "null when none was finite.")
    force_peak_t: float | None = Field(None, description="Time (s) at which force_peak was fed.")


# ---- jobs -------------------------------------------------------------------------------------------
Pair = Annotated[list[Finite], Field(min_length=2, max_length=2)]


class Bounds(Strict):
    a: Pair | None = Field(None, description="[lo, hi] of a (m).", examples=[[0.6, 1.2]])
    alpha: Pair | None = Field(None, description="[lo, hi] of alpha (rad).", examples=[[0.1, 1.4]])

    @model_validator(mode="after")
    def _ordered(self):
        for name in ("a", "alpha"):
            v = getattr(self, name)
            if v is not None and not v[0] < v[1]:
                raise ValueError(f"{name}: bounds must satisfy lo < hi, got {list(v)}")
        if self.a is not None and (self.a[0] < A_MIN or self.a[1] > A_MAX):
            raise ValueError(f"a: bounds must lie in [{A_MIN}, {A_MAX}] m")
        if self.alpha is not None and (self.alpha[0] < 0 or self.alpha[1] > HALF_PI):
            raise ValueError("alpha: bounds must lie in [0, pi/2] rad")
        return self


HV_REF_FIELD = Field(None, description="Hypervolume reference point [1/V_T, Γ_pt] (default [200, 20]).",
                     examples=[[200.0, 20.0]])
PositiveFinite = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class _JobCommon(Strict):
    resolution: Resolution = RESOLUTION_FIELD
    hv_ref: Annotated[list[PositiveFinite], Field(min_length=2, max_length=2)] | None = HV_REF_FIELD
    preset: Literal["default", "paper"] = "default"
    params: Params | None = None  # type: ignore[valid-type]
    bounds: Bounds | None = None

    @field_serializer("params")
    def _ser_params(self, p):
        return _params_dict(p)


#: a design variable's [lo, hi]: numbers as a parameter override takes them (|x| <= 1e6)
ParamPair = Annotated[list[ParamNumber], Field(min_length=2, max_length=2)]
#: a design variable's name: any scalar model parameter but a_min/a_max (rpsp.design_space.VARIABLE_NAMES)
VariableName = Literal[VARIABLE_NAMES]  # type: ignore[valid-type]
ObjectiveName = Literal[tuple(OBJECTIVES)]  # type: ignore[valid-type]
_OBJECTIVES_DOC = "; ".join(f"{o.name} ({o.unit}, {'maximised' if o.direction == 'max' else 'minimised'}): "
                            f"{o.description}" for o in OBJECTIVES.values())
VARIABLES_FIELD = Field(
    None, description="N-variable job: design variables and their [lo, hi] bounds (SI units), any of "
                      f"{', '.join(VARIABLE_NAMES)}; each inside its physical range (a in [a_min, a_max], alpha "
                      "in [0, π/2], gamma_max in [0.05, π/2], kci_min in [0, 1), lengths and masses > 0). A "
                      "combination the model refuses (s_min >= s_max, ...) is an infeasible design with its "
                      "reason. Parameters that are not variables keep the job's preset/params values. Default "
                      "(when objectives or spec are given): a and alpha over the job's bounds.",
    examples=[{"a": [0.6, 1.2], "alpha": [0.2, 1.2], "s_max": [2.1, 2.5], "s_min": [1.6, 1.9]}])
OBJECTIVES_FIELD = Field(None, min_length=2, max_length=6,
                         description=f"N-variable job: k >= 2 objectives by name. {_OBJECTIVES_DOC}. Default "
                                     "['inv_volume', 'gamma_pt'].", examples=[["inv_volume", "gamma_pt", "force_peak"]])
SPEC_FIELD = Field(None, description="N-variable job: the specification (envelope, duty_cycles, limits; as "
                                     "POST /api/v1/designs/check takes it). Its constraints: the envelope "
                                     "contained, every duty cycle within the limits and its constraints; the "
                                     "workspace non-empty. force_peak/power_peak need duty_cycles, margin an "
                                     "envelope.",
                   examples=[{"envelope": {"centre": [1.95, 0.0, 0.0, 0.7854], "half_widths": [0.05, 0.03, 0.03, 0.05],
                                           "n": 3}}])
HV_REF_K_FIELD = Field(None, description="Hypervolume reference point, one value per objective in its own unit "
                                         "and sense, each > 0 (a maximised objective's designs count above "
                                         "it). Default "
                                         "[200, 20] for (1/V_T, Γ_pt); an N-variable job's default: 200 for "
                                         "inv_volume, 20 for gamma_pt, 0 for margin, the widest stroke range "
                                         "the variables allow, the spec's force_max/power_max; none (null "
                                         "hypervolume) when an objective has no default.")


class OptimizeJob(_JobCommon):
    kind: Literal["optimize"] = Field(..., json_schema_extra={"default": "optimize"})
    algorithm: Literal["mogeo", "mopso", "nsga2", "nsga3"] = Field(
        "mogeo", description="The optimiser; nsga3 (pymoo's NSGA-III, Das-Dennis directions) is meant for 3 "
                             "or more objectives.")
    population: Int = Field(20, ge=4, description="Population size (at most max_population).")
    iterations: Int = Field(20, ge=1, description="Iterations (at most max_iterations; population x "
                                                  "iterations at most max_evaluations).")
    seed: Int = Field(0, ge=0, le=2**32 - 1)
    hv_ref: Annotated[list[PositiveFinite], Field(min_length=2, max_length=6)] | None = HV_REF_K_FIELD
    variables: dict[VariableName, ParamPair] | None = VARIABLES_FIELD
    objectives: list[ObjectiveName] | None = OBJECTIVES_FIELD
    spec: DesignSpec | None = SPEC_FIELD

    @field_serializer("spec")
    def _ser_spec(self, spec):
        return None if spec is None else spec.model_dump(mode="json", exclude_none=True)
    final_resolution: Resolution | None = Field(
        None, description="N-variable job: the workspace grid at which the final front is evaluated again "
                          "(default 'standard', or the finest named one under the server's limits); rows carry "
                          "both (objectives at this one, objectives_search at resolution). Giving it makes the "
                          "job an N-variable job.", examples=["standard"])


class SampleJob(_JobCommon):
    """A reference set over N design variables: n scrambled-Sobol or Latin-hypercube points (seeded), every
    one evaluated (objectives, constraints) and their non-dominated feasible set."""

    kind: Literal["sample"] = Field(..., json_schema_extra={"default": "sample"})
    n: Int = Field(..., ge=1, description="Points (at most max_sweep_designs); Sobol's balance needs a power of 2.")
    method: Literal["sobol", "lhs"] = Field("sobol", description="scipy.stats.qmc Sobol (scrambled) or "
                                                                 "LatinHypercube.")
    seed: Int = Field(0, ge=0, le=2**32 - 1)
    hv_ref: Annotated[list[PositiveFinite], Field(min_length=2, max_length=6)] | None = HV_REF_K_FIELD
    variables: dict[VariableName, ParamPair] | None = VARIABLES_FIELD
    objectives: list[ObjectiveName] | None = OBJECTIVES_FIELD
    spec: DesignSpec | None = SPEC_FIELD

    @field_serializer("spec")
    def _ser_spec(self, spec):
        return None if spec is None else spec.model_dump(mode="json", exclude_none=True)


class SweepJob(_JobCommon):
    kind: Literal["sweep"] = Field(..., json_schema_extra={"default": "sweep"})
    n_a: Int = Field(..., ge=1, description="Grid values of a (n_a x n_alpha at most max_sweep_designs).")
    n_alpha: Int = Field(..., ge=1, description="Grid values of alpha.")


class EvaluateBatchJob(Strict):
    kind: Literal["evaluate_batch"] = Field(..., json_schema_extra={"default": "evaluate_batch"})
    designs: list[Design] = Field(..., min_length=1, description="At most max_batch_designs designs.")
    resolution: Resolution = RESOLUTION_FIELD
    hv_ref: Annotated[list[PositiveFinite], Field(min_length=2, max_length=2)] | None = HV_REF_FIELD


JobRequest = Annotated[Union[OptimizeJob, SweepJob, EvaluateBatchJob, SampleJob], Field(discriminator="kind")]


class JobCreated(Response):
    id: str = Field(..., description="The job's id.")
    status_url: str = Field(..., description="Path of the job's status (GET).")
    result_url: str = Field(..., description="Path of the job's result (GET; 409 until it has succeeded).")


class JobStatus(Response):
    id: str = Field(..., description="The job's id.")
    kind: Literal["optimize", "sweep", "evaluate_batch", "sample"] = Field(..., description="The job's kind.")
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"] = Field(
        ..., description="queued -> running -> succeeded | failed | cancelled (terminal states are final).")
    progress: float = Field(..., ge=0, le=1, description="Fraction done (iterations or chunks); never decreases.")
    message: str = Field(..., description="What the job is doing, or why it failed.")
    created_at: str = Field(..., description="ISO 8601, UTC.")
    started_at: str | None = Field(..., description="ISO 8601, UTC; null while queued.")
    finished_at: str | None = Field(..., description="ISO 8601, UTC; null until terminal.")
    cancel_requested: bool = Field(False, description="True once DELETE asked for cancellation.")


class JobSummary(Response):
    id: str
    kind: Literal["optimize", "sweep", "evaluate_batch", "sample"]
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: float = Field(..., ge=0, le=1)
    created_at: str = Field(..., description="ISO 8601, UTC.")
    started_at: str | None = None
    finished_at: str | None = None
    algorithm: str | None = Field(None, description="The optimiser of an optimize job.")


class JobList(Response):
    jobs: list[JobSummary] = Field(..., description="Newest first.")


class ParetoPoint(Response):
    a: float = Field(..., description="Base radius a (m).")
    alpha: float = Field(..., description="Half-angle alpha (rad).")
    inv_volume: float = Field(..., description="1/V_T (1/(m·rad³)); an N-variable job's at final_resolution "
                                               "(the search's when the workspace is empty there).")
    gamma_pt: float = Field(..., description="Γ_pt (W); as inv_volume.")
    volume_error: VolumeError = None
    gamma_pt_error: GammaPtError = None
    tolerance_met: bool | None = Field(None, description="Whether the resolution's tolerance was met (see "
                                                         "Evaluation); null for an explicit grid.")
    variables: dict[str, float] | None = Field(None, description="N-variable job: the design's variable values.")
    objectives: dict[str, float | None] | None = Field(
        None, description="N-variable job: the objectives at final_resolution (own unit and sense; null when "
                          "the design has none there).")
    objectives_search: dict[str, float | None] | None = Field(
        None, description="N-variable job: the objectives as the search evaluated them (at resolution).")
    feasible: bool | None = Field(None, description="N-variable job: every constraint met at final_resolution "
                                                    "(non-empty workspace, the spec).")
    feasible_search: bool | None = Field(None, description="N-variable job: feasible at the search's resolution "
                                                           "(every front design is).")
    reasons: list[str] | None = Field(None, description="N-variable job: why the design is not feasible at "
                                                        "final_resolution (empty when it is).")
    meets_spec: bool | None = Field(None, description="N-variable job with a spec: the check's verdict.")


class SpecRow(Response):
    """One design of an N-variable job (a sample point, or a closest design when none is feasible)."""

    variables: dict[str, float] | None = Field(None, description="The design's variable values.")
    a: float = Field(..., description="Base radius a (m).")
    alpha: float = Field(..., description="Half-angle alpha (rad).")
    objectives: dict[str, float | None] | None = Field(None, description="The objectives (null: none).")
    feasible: bool | None = Field(None, description="Every constraint met.")
    reasons: list[str] | None = Field(None, description="Why it is not feasible.")
    meets_spec: bool | None = Field(None, description="The spec check's verdict (null without a spec or when "
                                                      "the model is invalid).")
    inv_volume: float | None = Field(None, description="1/V_T (1/(m·rad³)); null when empty.")
    gamma_pt: float | None = Field(None, description="Γ_pt (W); null when empty.")
    volume: float | None = Field(None, description="V_T (m·rad³).")
    n_feasible: int | None = Field(None, description="Feasible grid points.")
    kci_max: float | None = Field(None, description="Largest KCI (1).")
    empty: bool | None = Field(None, description="True when the workspace is empty.")
    empty_reason: str | None = Field(None, description="Why the workspace is empty.")
    infeasibility: float | None = Field(None, description="0 when non-empty; > 0 for an empty workspace.")
    volume_error: VolumeError = None
    gamma_pt_error: GammaPtError = None
    volume_rel_error: VolumeRelError = None
    gamma_pt_rel_error: GammaPtRelError = None
    tolerance: float | None = Field(None, description="The named resolution's promise (1): 2σ relative errors "
                                                      "of V_T and Γ_pt at most this; null for an explicit grid.")
    tolerance_met: bool | None = Field(None, description="Whether the tolerance was met (refined up to the "
                                                         "cost cap where needed); null for an explicit grid or "
                                                         "an empty result.")
    cached: bool | None = Field(None, description="True when the evaluation came from the cache.")
    failed: bool = Field(False, description="True when this design could not be evaluated (see error).")
    error: str | None = Field(None, description="Why the evaluation failed.")


class DesignRow(Response):
    """One design of a sweep grid or an evaluate_batch: its objectives, or why it has none."""

    a: float = Field(..., description="Base radius a (m).")
    alpha: float = Field(..., description="Half-angle alpha (rad).")
    inv_volume: float | None = Field(None, description="1/V_T (1/(m·rad³)); null when empty or failed.")
    gamma_pt: float | None = Field(None, description="Γ_pt (W); null when empty or failed.")
    volume: float | None = Field(None, description="V_T (m·rad³).")
    n_feasible: int | None = Field(None, description="Feasible grid points.")
    kci_max: float | None = Field(None, description="Largest KCI (1).")
    empty: bool | None = Field(None, description="True when the workspace is empty; null when the evaluation "
                                                 "failed.")
    empty_reason: str | None = Field(None, description="Why the workspace is empty.")
    infeasibility: float | None = Field(None, description="0 when non-empty; > 0 for an empty workspace.")
    volume_error: VolumeError = None
    gamma_pt_error: GammaPtError = None
    volume_rel_error: VolumeRelError = None
    gamma_pt_rel_error: GammaPtRelError = None
    tolerance: float | None = Field(None, description="The named resolution's promise (1): 2σ relative errors "
                                                      "of V_T and Γ_pt at most this; null for an explicit grid.")
    tolerance_met: bool | None = Field(None, description="Whether the tolerance was met (refined up to the "
                                                         "cost cap where needed); null for an explicit grid or "
                                                         "an empty result.")
    cached: bool = Field(..., description="True when the evaluation came from the cache.")
    failed: bool = Field(False, description="True when this design could not be evaluated (see error); the "
                                            "job goes on without it.")
    error: str | None = Field(None, description="Why the evaluation failed (an exception, the chunk time "
                                                "limit, a chunk that kept killing its worker).")


class ResultRows(Response):
    key: Literal["grid", "results"] = Field(..., description="The result's row list: a sweep's grid or an "
                                                            "evaluate_batch's results.")
    total: int = Field(..., description="Rows in all.")
    page_size: int = Field(..., description="Rows per stored page.")


class JobRows(Response):
    """A window of a finished job's rows, as rows or as columns (one list per field)."""

    key: Literal["grid", "results"] | None = Field(..., description="The row list read (null: the job has none, "
                                                                    "e.g. an optimize job).")
    total: int = Field(..., description="Rows in all.")
    offset: int = Field(..., description="Index of the first row returned.")
    limit: int = Field(..., description="Most rows asked for.")
    next_offset: int | None = Field(..., description="The offset of the next window; null after the last row.")
    rows: list[DesignRow] | None = Field(None, description="format=rows: the rows, in the result's order.")
    columns: dict[str, list[Any]] | None = Field(None, description="format=columns: each DesignRow field's values "
                                                                   "over the window, in row order.")


class JobResult(Response):
    """The result of a finished job. Every kind: kind, pareto, hypervolume, hv_ref, evaluations, cache_hits,
    wall_s, resolution. A sweep adds grid, n_a, n_alpha, failed; an evaluate_batch adds results, failed; an
    optimize adds algorithm, history, iterations, cache_misses, seed, population; an N-variable optimize adds
    final_resolution, hypervolume_search, variable_names, objective_names/units/directions (and closest,
    reasons when no design is feasible); a sample adds samples, method, n, seed, failed and the names."""

    kind: Literal["optimize", "sweep", "evaluate_batch", "sample"] = Field(..., description="The job's kind.")
    pareto: list[ParetoPoint] = Field(..., description="Non-dominated designs (both objectives minimised), "
                                                       "sorted by inv_volume.")
    hypervolume: float | None = Field(..., description="Hypervolume of the front w.r.t. hv_ref "
                                                       "(1/(m·rad³)·W).")
    hv_ref: list[float] | None = Field(None, description="Reference point [1/V_T, Γ_pt] of the hypervolume "
                                                         "(the job's hv_ref, default [200, 20]).")
    evaluations: int = Field(..., description="Design evaluations the job made (cache hits included).")
    cache_hits: int = Field(..., description="Evaluations served from the cache.")
    wall_s: float = Field(..., description="Time from the job's start to its end (s).")
    resolution: Resolution = Field(..., description="The workspace grid of the evaluations.")
    grid: list[DesignRow] | None = Field(None, description="Sweep: every design of the n_a × n_alpha grid, "
                                                           "a-major (empty and failed ones included).")
    n_a: int | None = Field(None, description="Sweep: grid values of a.")
    n_alpha: int | None = Field(None, description="Sweep: grid values of alpha.")
    results: list[DesignRow] | None = Field(None, description="evaluate_batch: one row per design, in "
                                                              "request order.")
    failed: int | None = Field(None, description="Sweep/evaluate_batch: designs that could not be evaluated.")
    rows: ResultRows | None = Field(None, description="Sweep/evaluate_batch: where the rows (grid/results) are "
                                                     "stored: their count and page size; read them in pages with "
                                                     "GET /jobs/{id}/rows (or here whole, streamed past "
                                                     "2,000 rows).")
    algorithm: Literal["mogeo", "mopso", "nsga2", "nsga3"] | None = Field(None, description="Optimize: the optimiser.")
    history: list[list[float | None]] | None = Field(
        None, description="Optimize: [evaluations, hypervolume] after each iteration.")
    iterations: int | None = Field(None, description="Optimize: iterations run.")
    cache_misses: int | None = Field(None, description="Optimize: evaluations computed.")
    seed: int | None = Field(None, description="Optimize: the random seed.")
    population: int | None = Field(None, description="Optimize: the population size.")
    final_resolution: Resolution | None = Field(None, description="N-variable optimize: the grid of the final "
                                                                  "front's evaluation (its rows' objectives).")
    hypervolume_search: float | None = Field(None, description="N-variable job: the front's hypervolume at the "
                                                               "search's resolution (hypervolume: at "
                                                               "final_resolution, its feasible designs).")
    variable_names: list[str] | None = Field(None, description="N-variable job: the variables, in x order.")
    objective_names: list[str] | None = Field(None, description="N-variable job: the objectives, in hv_ref order.")
    objective_units: list[str] | None = Field(None, description="N-variable job: their units.")
    objective_directions: list[Literal["min", "max"]] | None = Field(None, description="N-variable job: "
                                                                                       "minimised or maximised.")
    closest: list[SpecRow] | None = Field(None, description="N-variable job with no feasible design: the "
                                                            "least-violating designs found, with reasons.")
    reasons: list[str] | None = Field(None, description="N-variable job with no feasible design: why (the "
                                                        "closest designs' reasons, each once).")
    samples: list[SpecRow] | None = Field(None, description="Sample: every point, in sample order.")
    method: Literal["sobol", "lhs"] | None = Field(None, description="Sample: the sampling method.")
    n: int | None = Field(None, description="Sample: the points asked for.")


# ---- misc -------------------------------------------------------------------------------------------
class Health(Response):
    status: Literal["ok", "unavailable"] = Field(..., description="'ok' when the service and its backing "
                                                                  "services answer.")
    cache: Literal["memory", "redis"] = Field(..., description="Where evaluations are cached.")
    executor: Literal["inprocess", "celery"] = Field(..., description="Where jobs run.")
    detail: str | None = Field(None, description="What is unavailable, when something is.")


class ErrorMessage(Response):
    detail: str = Field(..., description="What went wrong.")


# ---- design to a specification (POST /api/v1/designs/check) -------------------------------------------
# Mirrors rpsp.spec (Envelope, Limits, DutyCycle, Spec and the check results); the core checks what a field
# cannot state alone (the envelope's lowest heave > 0, |phi_y| < pi/2 over it, a sine's poses): a 422 naming
# the field either way.

HalfWidth = Annotated[float, StrictType(), Field(allow_inf_nan=False, ge=0.0, le=10.0,
                                                  description="half-width (m for h, rad for the angles), >= 0")]


class SineTrajectory(Strict):
    kind: Literal["sine"] = Field(..., description="A single-axis test motion q(t) = centre + amplitude·sin(2πf·t) "
                                                   "on one axis, the others held at the centre, 0 <= t <= "
                                                   "duration.", json_schema_extra={"default": "sine"})
    axis: Literal[SINE_AXES] = Field(..., description="The axis that moves: h, phi_x, phi_y or phi_z.")  # type: ignore[valid-type]
    amplitude: float = Field(..., ge=0.0, le=10.0, allow_inf_nan=False,
                             description="Amplitude (m for h, rad for an angle), >= 0; on h it must be below the "
                                         "centre's h, on phi_y below PHI_Y_LIMIT - |centre phi_y| (the motion stays "
                                         "at h > 0, |phi_y| < π/2).", examples=[0.05])
    frequency: float = Field(..., gt=0.0, le=1000.0, allow_inf_nan=False, description="Frequency f (Hz), > 0.",
                             examples=[0.5])
    centre: Pose = Field(..., description="The pose the motion oscillates about [h (m), phi_x, phi_y, phi_z (rad)].")
    duration: float = Field(..., gt=0.0, le=1e5, allow_inf_nan=False, description="Length of the motion (s), > 0.",
                            examples=[4.0])


DutyTrajectory = Annotated[Union[PaperTrajectory, SampledTrajectory, SineTrajectory], Field(discriminator="kind")]


class DutyCycle(Strict):
    name: str = Field(..., min_length=1, max_length=MAX_NAME, description="A name for the motion (unique in the "
                                                                           "spec).", examples=["heave"])
    trajectory: DutyTrajectory = Field(..., description="The motion: the paper's eq. 98, your samples (as "
                                                        "/dynamics/inverse takes them) or a sine.")
    n_samples: Int = Field(DEFAULT_N_SAMPLES, ge=4, description="Samples over the motion's span (the samples "
                                                                "/dynamics/inverse uses for this n_samples; at "
                                                                "most max_trajectory_samples).")


class Envelope(Strict):
    centre: Pose = Field(..., description="Centre of the required box of poses [h (m), phi_x, phi_y, phi_z (rad)].")
    half_widths: tuple[HalfWidth, HalfWidth, HalfWidth, HalfWidth] = Field(
        ..., strict=False, description="Half-widths [dh (m), dphi_x, dphi_y, dphi_z (rad)], each >= 0; the box must keep "
                    "h > 0 (centre[0] - half_widths[0] > 0) and |phi_y| < π/2 (|centre[2]| + half_widths[2] "
                    "below the core's PHI_Y_LIMIT).",
        examples=[[0.1, 0.05, 0.05, 0.1]])
    n: Int = Field(5, ge=2, le=ENVELOPE_N_MAX, description="Check points per axis: the n⁴ points of linspace(centre "
                                                            "- half_widths, centre + half_widths, n) (ends included).")


class ActuatorLimits(Strict):
    force_max: float | None = Field(None, gt=0.0, le=1e9, allow_inf_nan=False,
                                    description="Largest |actuator force| F_i (N); null: not limited.")
    speed_max: float | None = Field(None, gt=0.0, le=1e6, allow_inf_nan=False,
                                    description="Largest |stroke rate| ds_i/dt (m/s); null: not limited.")
    power_max: float | None = Field(None, gt=0.0, le=1e12, allow_inf_nan=False,
                                    description="Largest |F_i·ds_i/dt| of one leg (W, delivered or absorbed); "
                                                "null: not limited.")


class DesignSpec(Strict):
    """What a design must do (every part optional)."""

    envelope: Envelope | None = Field(None, description="A box of poses that must lie in the workspace.")
    duty_cycles: list[DutyCycle] = Field(default_factory=list, max_length=MAX_DUTY_CYCLES,
                                         description="Motions the design must play within the constraints and "
                                                     "limits, with no singularity.")
    limits: ActuatorLimits | None = Field(None, description="Actuator limits the duty cycles must respect.")


class DesignCheckRequest(Strict):
    design: Design = Field(..., description="The design; the payload (m_sc, I_sc, d_sc) goes in its params.")
    spec: DesignSpec = Field(default_factory=DesignSpec, description="The specification.")


class EnvelopeCheck(Response):
    contained: bool = Field(..., description="Every check point meets every constraint (eqs. 96c-g).")
    n_points: int = Field(..., description="Check points (n⁴).")
    n_infeasible: int = Field(..., description="Check points violating at least one constraint.")
    margin: float | None = Field(..., description="Smallest normalised slack of any constraint at any point (1): "
                                                  ">= 0 exactly when contained, negative otherwise (docs/specs.md).")
    worst_pose: list[float | None] = Field(..., description="The check point with the smallest slack [h, phi_x, "
                                                            "phi_y, phi_z].")
    worst_constraints: list[str] = Field(..., description="Constraints the worst point violates (empty when "
                                                          "contained).")
    binding_constraint: str = Field(..., description="The constraint whose slack is the margin.")
    violations: dict[str, int] = Field(..., description="Constraint name -> check points violating it.")


class CycleCheck(Response):
    name: str = Field(..., description="The duty cycle's name.")
    n_samples: int = Field(..., description="Samples evaluated.")
    duration: float | None = Field(..., description="Span of the motion (s).")
    force_peak: list[float | None] = Field(..., description="Per leg, max |F_i| (N) over the samples that are not "
                                                            "near-singular (KCI >= 1e-3); null when every one is.")
    force_rms: list[float | None] = Field(..., description="Per leg, sqrt(mean F_i²) (N) over those samples.")
    speed_peak: list[float | None] = Field(..., description="Per leg, max |ds_i/dt| (m/s).")
    leg_power_peak: list[float | None] = Field(..., description="Per leg, max |F_i·ds_i/dt| (W).")
    power_peak: float | None = Field(..., description="Max of the total input power Σ F_i·ds_i/dt (W).")
    power_min: float | None = Field(..., description="Min of the total input power (W; negative = regenerating).")
    energy: float | None = Field(..., description="Net integral of the total input power over the cycle (J).")
    energy_positive: float | None = Field(..., description="Integral of the positive part of the total input "
                                                           "power (J): what a supply delivers without regeneration.")
    kci_min: float | None = Field(..., description="Smallest KCI along the motion (1).")
    singular_times: list[float | None] = Field(..., description="Type-II singular instants (s).")
    singular_intervals: list[list[float | None]] = Field(..., description="Stretches [[t_from, t_to], ...] (s) on "
                                                                          "a type-II singularity.")
    n_near_singular: int = Field(..., description="Samples with KCI < 1e-3.")
    violations: Violations = Field(  # type: ignore[valid-type]
        ..., description="Constraint name -> time intervals [[t_from, t_to], ...] (s) where it is violated.")
    within_limits: bool = Field(..., description="No actuator limit exceeded.")
    exceeded: list[Literal["force_max", "speed_max", "power_max"]] = Field(..., description="The limits exceeded.")
    meets_spec: bool = Field(..., description="Within the limits, no constraint violated, no (near-)singular "
                                              "sample.")
    reasons: list[str] = Field(..., description="Why this duty cycle does not meet the spec.")


class DesignCheck(Response):
    meets_spec: bool = Field(..., description="The envelope is contained and every duty cycle meets the spec.")
    reasons: list[str] = Field(..., description="What fails (empty when the design meets the spec).")
    envelope: EnvelopeCheck | None = Field(..., description="The envelope check; null when the spec has none.")
    duty_cycles: list[CycleCheck] = Field(..., description="Each duty cycle's sizing, in the spec's order.")
    cached: bool = Field(..., description="Served from the cache.")
    key: str = Field(..., description="Cache key of this check.")
    wall_s: float = Field(..., description="Time this request took on the server (s).")
