"""Request and response models. Field constraints carry the physical limits and units (SI throughout).

Static bounds here are the physical ones (from the core's presets); the configurable request limits
(``Settings.max_*``) are checked in :mod:`rpsp_api.deps` and answered with a 422 naming the limit.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator
from rpsp.model import PARAMETERS, PRESETS

A_MIN = float(PRESETS["default"]["a_min"])
A_MAX = float(PRESETS["default"]["a_max"])
HALF_PI = math.pi / 2

Finite = Annotated[float, Field(allow_inf_nan=False)]
#: a parameter value: a scalar, 3 numbers (d_sc, principal moments) or a 3x3 inertia matrix
ParamNumber = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
Vec3 = Annotated[list[ParamNumber], Field(min_length=3, max_length=3)]
ParamValue = Union[ParamNumber, Vec3, Annotated[list[Vec3], Field(min_length=3, max_length=3)]]
ParamName = Literal[tuple(n for n in PARAMETERS if n not in ("a", "alpha"))]  # type: ignore[valid-type]

PoseValue = Annotated[float, Field(allow_inf_nan=False, ge=-10.0, le=10.0, description="m (h) or rad (angles)")]
Pose = Annotated[list[PoseValue], Field(min_length=4, max_length=4,
                                         description="[h (m), phi_x, phi_y, phi_z (rad)], R = Rz·Ry·Rx",
                                         examples=[[1.9, 0.05, -0.02, 0.1]])]


class Strict(BaseModel):
    """Unknown fields are errors; no lax coercion (``false`` or ``"1"`` is not a number)."""

    model_config = ConfigDict(extra="forbid", strict=True)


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
    params: dict[ParamName, ParamValue] | None = Field(
        None, description="Overrides of other parameters by name (SI units; see GET /api/v1/designs/parameters).",
        examples=[{"kci_min": 0.1, "m_sc": 14.0}])

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={
        "examples": [{"a": 0.83, "alpha": 0.46, "preset": "default", "params": {"kci_min": 0.1}}]})


class ResolutionGrid(Strict):
    n_h: int = Field(..., ge=2, le=1024, description="Grid points along h.", examples=[12])
    n_phi: int = Field(..., ge=2, le=1024, description="Grid points along each Euler angle.", examples=[12])


Resolution = Union[Literal["coarse", "standard", "fine"], ResolutionGrid]
RESOLUTION_FIELD = Field("standard", description="Workspace grid: a named resolution or {n_h, n_phi}.",
                         examples=["coarse"])


class EvaluateRequest(Strict):
    design: Design
    resolution: Resolution = RESOLUTION_FIELD


class Evaluation(BaseModel):
    model_config = ConfigDict(extra="allow")
    a: float = Field(..., description="m")
    alpha: float = Field(..., description="rad")
    volume: float | None = Field(None, description="Workspace volume V_T (m·rad³).")
    inv_volume: float | None = Field(None, description="1/V_T (objective 1, minimised).")
    gamma_pt: float | None = Field(None, description="Mean power index Γ_pt over the workspace (objective 2).")
    n_feasible: int = Field(..., description="Feasible grid points.")
    h_range: list[float | None] | None = Field(None, description="[h_min, h_max] of the workspace (m).")
    kci_max: float | None = Field(None, description="Largest KCI on the grid.")
    empty: bool
    empty_reason: str | None = None
    cached: bool = Field(..., description="True when served from the cache.")
    wall_s: float = Field(..., description="Time this request took (s).")


class WorkspaceSliceRequest(Strict):
    design: Design
    h: float = Field(..., gt=0, le=10.0, allow_inf_nan=False,
                     description="Heave h (m) of the slice; every feasible orientation at this h is returned "
                             "(none below the reachable heaves).", examples=[1.95])
    n_phi: int = Field(24, ge=4, le=96,
                       description="Angle cells per axis: Δφ = 2·gamma_max/n_phi (rad) for φx, φy over "
                                   "±gamma_max and for φz over the whole feasible φz range (at most max_n_phi).",
                       examples=[16])


class WorkspaceSlice(BaseModel):
    model_config = ConfigDict(extra="allow")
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
    cached: bool = Field(..., description="True when served from the cache.")
    wall_s: float = Field(..., description="Time this request took (s).")


class ParameterInfo(BaseModel):
    unit: str
    description: str
    kind: str


class ParametersResponse(BaseModel):
    parameters: dict[str, ParameterInfo]
    presets: dict[str, dict[str, Any]]


# ---- kinematics ---------------------------------------------------------------------------------------
class InverseKinematicsRequest(Strict):
    design: Design
    poses: list[Pose] = Field(..., min_length=1, description="Poses q = [h, phi_x, phi_y, phi_z] (at most max_poses).")


class InverseKinematicsResponse(BaseModel):
    strokes: list[list[float | None]] = Field(..., description="Actuator strokes s_i (m), one row per pose.")
    slider_offsets: list[list[float | None]] = Field(..., description="Slider offsets b_i (m); null where undefined.")
    kci: list[float | None] = Field(..., description="Kinematic conditioning index (1).")
    feasible: list[bool]
    violations: list[list[str]] = Field(..., description="Names of the violated constraints per pose.")


# ---- dynamics -----------------------------------------------------------------------------------------
class PaperTrajectory(Strict):
    kind: Literal["paper"] = Field(..., description="Eq. 98 over 0..2π s.")


class SampledTrajectory(Strict):
    kind: Literal["samples"]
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
    n_samples: int = Field(201, ge=4, description="Output samples (at most max_trajectory_samples).")


class InverseDynamicsResponse(BaseModel):
    model_config = ConfigDict(extra="allow")
    t: list[float | None] = Field(..., description="s")
    q: list[list[float | None]]
    stroke_rates: list[list[float | None]] = Field(..., description="m/s")
    forces: list[list[float | None]] = Field(..., description="Actuator forces (N); null where singular.")
    powers: list[list[float | None]] = Field(..., description="W")
    power_total: list[float | None] = Field(..., description="W")
    power_max: float | None
    power_min: float | None
    singular_times: list[float | None] = Field(..., description="Instants of a type-II singularity (s).")
    singular_intervals: list[list[float | None]] = Field(
        default_factory=list, description="Time intervals [[t_from, t_to], ...] (s) over which the trajectory "
                                          "stays on a type-II singularity (det J_fwd zero to rounding).")
    force_max_abs: float | None = Field(
        None, description="Largest |actuator force| (N) over the samples that are not near-singular "
                          "(KCI >= 1e-3); null when every sample is (see force_max_abs_reason).")
    force_max_abs_reason: str | None = Field(None, description="Why force_max_abs is null.")
    violations: dict[str, list[list[float | None]]] = Field(
        ..., description="Constraint name -> time intervals [[t_from, t_to], ...] (s) where it is violated.")


class ForwardDynamicsRequest(Strict):
    design: Design
    trajectory: Trajectory
    t_end: float = Field(1.0, gt=0, allow_inf_nan=False,
                         description="Simulated span (s) from the trajectory's start, at most max_t_end.")
    n_samples: int = Field(200, ge=4, description="Output samples (at most max_trajectory_samples).")


class ForwardDynamicsResponse(BaseModel):
    model_config = ConfigDict(extra="allow")
    t: list[float | None] = Field(..., description="Sample times (s); they stop at the last accepted step "
                                                   "when success is false.")
    q: list[list[float | None]] = Field(..., description="Simulated poses [h (m), phi_x, phi_y, phi_z (rad)].")
    q_reference: list[list[float | None]] = Field(..., description="The trajectory's poses at t (m, rad).")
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
    params: dict[ParamName, ParamValue] | None = None
    bounds: Bounds | None = None


class OptimizeJob(_JobCommon):
    kind: Literal["optimize"]
    algorithm: Literal["mogeo", "mopso", "nsga2"] = "mogeo"
    population: int = Field(20, ge=4, description="Population size (at most max_population).")
    iterations: int = Field(20, ge=1, description="Iterations (at most max_iterations; population x "
                                                  "iterations at most max_evaluations).")
    seed: int = Field(0, ge=0, le=2**32 - 1)


class SweepJob(_JobCommon):
    kind: Literal["sweep"]
    n_a: int = Field(..., ge=1, description="Grid values of a (n_a x n_alpha at most max_sweep_designs).")
    n_alpha: int = Field(..., ge=1, description="Grid values of alpha.")


class EvaluateBatchJob(Strict):
    kind: Literal["evaluate_batch"]
    designs: list[Design] = Field(..., min_length=1, description="At most max_batch_designs designs.")
    resolution: Resolution = RESOLUTION_FIELD
    hv_ref: Annotated[list[PositiveFinite], Field(min_length=2, max_length=2)] | None = HV_REF_FIELD


JobRequest = Annotated[Union[OptimizeJob, SweepJob, EvaluateBatchJob], Field(discriminator="kind")]


class JobCreated(BaseModel):
    id: str
    status_url: str
    result_url: str


class JobStatus(BaseModel):
    id: str
    kind: Literal["optimize", "sweep", "evaluate_batch"]
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: float = Field(..., ge=0, le=1)
    message: str
    created_at: str
    started_at: str | None
    finished_at: str | None
    cancel_requested: bool = False


class JobSummary(BaseModel):
    id: str
    kind: Literal["optimize", "sweep", "evaluate_batch"]
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: float = Field(..., ge=0, le=1)
    created_at: str = Field(..., description="ISO 8601, UTC.")
    started_at: str | None = None
    finished_at: str | None = None
    algorithm: str | None = Field(None, description="The optimiser of an optimize job.")


class JobList(BaseModel):
    jobs: list[JobSummary] = Field(..., description="Newest first.")


class ParetoPoint(BaseModel):
    a: float
    alpha: float
    inv_volume: float
    gamma_pt: float


class JobResult(BaseModel):
    model_config = ConfigDict(extra="allow")
    kind: str
    pareto: list[ParetoPoint]
    hypervolume: float | None
    evaluations: int
    wall_s: float
    grid: list[dict[str, Any]] | None = None


# ---- misc -------------------------------------------------------------------------------------------
class Health(BaseModel):
    status: Literal["ok", "unavailable"]
    cache: Literal["memory", "redis"]
    executor: Literal["inprocess", "celery"]
    detail: str | None = None


class ErrorMessage(BaseModel):
    detail: str
