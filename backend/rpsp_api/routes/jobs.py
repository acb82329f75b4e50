"""Jobs: create (optimize, sweep, evaluate_batch, sample; 202 with the status and result URLs), list, status, cancel,
result."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from rpsp_services import job_specs

from ..deps import (ClientDep, ServicesDep, SettingsDep, check_max, check_resolution, default_resolution,
                    default_within, fitting_resolutions)
from ..schemas import (ErrorMessage, EvaluateBatchJob, JobCreated, JobList, JobRequest, JobResult, JobStatus,
                       OptimizeJob, SampleJob, SampledTrajectory, SweepJob)

router = APIRouter(prefix="/jobs", tags=["jobs"])

NOT_FOUND = {404: {"model": ErrorMessage, "description": "No job with that id."}}


def _check_spec_limits(job, settings) -> None:
    """An N-variable job's duty cycles within max_trajectory_samples (as POST /designs/check)."""
    spec = getattr(job, "spec", None)
    for i, cycle in enumerate(spec.duty_cycles if spec is not None else []):
        default_within(cycle, "n_samples", settings.max_trajectory_samples)
        check_max(("body", "spec", "duty_cycles", i, "n_samples"), "max_trajectory_samples", cycle.n_samples,
                  settings.max_trajectory_samples, "n_samples")
        if isinstance(cycle.trajectory, SampledTrajectory):
            check_max(("body", "spec", "duty_cycles", i, "trajectory", "t"), "max_trajectory_samples",
                      len(cycle.trajectory.t), settings.max_trajectory_samples, "trajectory samples")


def _check_limits(job, settings) -> None:
    default_resolution(job, settings)
    check_resolution(settings, job.resolution)
    _check_spec_limits(job, settings)
    if isinstance(job, OptimizeJob):
        default_within(job, "population", min(settings.max_population, settings.max_evaluations // 2))
        default_within(job, "iterations", min(settings.max_iterations,
                                              settings.max_evaluations // max(1, job.population) - 1))
        check_max(("body", "population"), "max_population", job.population, settings.max_population, "population")
        check_max(("body", "iterations"), "max_iterations", job.iterations, settings.max_iterations, "iterations")
        check_max(("body", "iterations"), "max_evaluations", job.population * (job.iterations + 1),
                  settings.max_evaluations, "population x (iterations + 1) evaluations")
        if job_specs.is_spec_job(job.model_dump(include=set(job_specs.SPEC_FIELDS))):
            if job.final_resolution is None:  # 'standard', or the finest named one within the limits (the
                fit = fitting_resolutions(settings)  # search's own when none fits)
                job.final_resolution = (job_specs.DEFAULT_FINAL_RESOLUTION if job_specs.DEFAULT_FINAL_RESOLUTION in fit
                                        else fit[-1] if fit else job.resolution)
            check_resolution(settings, job.final_resolution, ("body", "final_resolution"))
    elif isinstance(job, SampleJob):
        check_max(("body", "n"), "max_sweep_designs", job.n, settings.max_sweep_designs, "sample points")
    elif isinstance(job, SweepJob):
        check_max(("body", "n_alpha"), "max_sweep_designs", job.n_a * job.n_alpha, settings.max_sweep_designs,
                  "n_a x n_alpha designs")
    elif isinstance(job, EvaluateBatchJob):
        check_max(("body", "designs"), "max_batch_designs", len(job.designs), settings.max_batch_designs,
                  "number of designs")


@router.post("", status_code=202, response_model=JobCreated, name="create",
             responses={429: {"model": ErrorMessage, "description": "Too many queued or running jobs "
                                                                    "for this client (max_jobs_per_client)."}})
def create_job(job: JobRequest, request: Request, services: ServicesDep, settings: SettingsDep, client: ClientDep):
    """Start an optimize, sweep, evaluate_batch or sample job; poll its status_url."""
    _check_limits(job, settings)
    spec = job.model_dump(mode="json")
    job_specs.validate_job_spec(spec)  # bad params/bounds/resolution -> 422 now, not a failed job later
    rec = services.runner.submit(spec, client=client)
    base = str(request.url_for("status", job_id=rec["id"]).path)
    return {"id": rec["id"], "status_url": base, "result_url": base + "/result"}


@router.get("", response_model=JobList, name="list")
def list_jobs(services: ServicesDep,
              limit: Annotated[int, Query(ge=1, le=500, description="Most jobs to list.")] = 50):
    """The jobs known to the job store (id, kind, status, progress, created_at, ...), newest first."""
    return {"jobs": services.store.list(limit)}


@router.get("/{job_id}", response_model=JobStatus, responses=NOT_FOUND, name="status")
def get_job(job_id: str, services: ServicesDep):
    """Status and progress (0..1) of a job."""
    return services.store.get(job_id)


@router.get("/{job_id}/result", response_model=JobResult, name="result",
            responses={**NOT_FOUND, 409: {"model": ErrorMessage, "description": "Not finished (or not succeeded)."}})
def get_result(job_id: str, services: ServicesDep):
    """The Pareto front (and, for a sweep, every design's objectives) of a finished job."""
    return services.store.result(job_id)


@router.delete("/{job_id}", response_model=JobStatus, name="cancel",
               responses={**NOT_FOUND, 409: {"model": ErrorMessage, "description": "Already finished."}})
def cancel_job(job_id: str, services: ServicesDep):
    """Cancel a queued or running job (a running one stops at its next check)."""
    return services.runner.cancel(job_id)
