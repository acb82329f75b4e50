"""Jobs: create (optimize, sweep, evaluate_batch, sample; 202 with the status and result URLs), list, status, cancel,
result."""

from __future__ import annotations

import json
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse
from pydantic import TypeAdapter
from rpsp_services import job_specs, result_pages

from ..deps import (ClientDep, ServicesDep, SettingsDep, check_max, check_resolution, check_spec_limits, default_resolution,
                    default_within, fitting_resolutions)
from ..schemas import (DesignRow, ErrorMessage, EvaluateBatchJob, JobCreated, JobList, JobRequest, JobResult, JobRows,
                       JobStatus,
                       OptimizeJob, SampleJob, SweepJob)

router = APIRouter(prefix="/jobs", tags=["jobs"])

NOT_FOUND = {404: {"model": ErrorMessage, "description": "No job with that id."}}


def _check_limits(job, settings) -> None:
    default_resolution(job, settings)
    check_resolution(settings, job.resolution)
    check_spec_limits(getattr(job, "spec", None), settings)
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


#: A result with more rows than this is streamed page by page (the API holds one page, not the whole result).
STREAM_ROWS = 2000
_ROW_LIST = TypeAdapter(list[DesignRow])
NOT_READY = {409: {"model": ErrorMessage, "description": "Not finished (or not succeeded)."}}


def _pages(services, job_id: str, meta: dict):
    n = -(-int(meta["total"]) // int(meta["page_size"]))
    return (services.store.result_page(job_id, i) for i in range(n))


@router.get("/{job_id}/result", response_model=JobResult, name="result", responses={**NOT_FOUND, **NOT_READY})
def get_result(job_id: str, services: ServicesDep,
               rows: Annotated[bool, Query(description="Include the rows (a sweep's grid, an evaluate_batch's "
                                                       "results); false: the summary only, with `rows` saying "
                                                       "how many (read them with GET /jobs/{id}/rows).")] = True):
    """The Pareto front (and, for a sweep, every design's objectives) of a finished job. Past 2,000 rows the
    response is streamed page by page, so a 40,000-design sweep never sits whole in the API's memory."""
    summary = services.store.result_summary(job_id)
    meta = result_pages.meta(summary)
    if not meta or not rows:
        return summary
    if int(meta["total"]) <= STREAM_ROWS:
        return result_pages.join(summary, _pages(services, job_id, meta))
    head = JobResult.model_validate(summary).model_dump(mode="json")

    def validated():  # each page through DesignRow, as the response model treats the rows of a small result
        for text in _pages(services, job_id, meta):
            yield _ROW_LIST.dump_json(_ROW_LIST.validate_json(text))

    return StreamingResponse(result_pages.stream_json(head, meta["key"], validated()),
                             media_type="application/json")


@router.get("/{job_id}/rows", response_model=JobRows, name="rows", responses={**NOT_FOUND, **NOT_READY})
def get_rows(job_id: str, services: ServicesDep,
             offset: Annotated[int, Query(ge=0, description="Index of the first row.")] = 0,
             limit: Annotated[int, Query(ge=1, le=result_pages.MAX_PAGE_LIMIT, description="Most rows.")] = 1000,
             format: Annotated[Literal["rows", "columns"], Query(description="rows: a list of DesignRow; "
                                                                             "columns: one list per field "
                                                                             "(compact).")] = "rows"):
    """A window of a finished sweep's grid or evaluate_batch's results, in the result's order; follow
    ``next_offset`` to read them all, one page in memory at a time."""
    summary = services.store.result_summary(job_id)
    meta = result_pages.meta(summary)
    if meta:
        key, total = meta["key"], int(meta["total"])
        window = result_pages.rows_window(meta, offset, limit,
                                          lambda i: json.loads(services.store.result_page(job_id, i)))
    else:  # no rows (optimize), or a result stored whole before results were paged
        key = next((k for k in result_pages.ROW_KEYS if isinstance(summary.get(k), list)), None)
        all_rows = summary.get(key, []) if key else []
        total, window = len(all_rows), all_rows[offset:offset + limit]
    window = _ROW_LIST.dump_python(_ROW_LIST.validate_python(window), mode="json")
    end = offset + len(window)
    out = {"key": key, "total": total, "offset": offset, "limit": limit,
           "next_offset": end if end < total else None}
    if format == "columns":
        out["columns"] = {name: [r[name] for r in window] for name in DesignRow.model_fields} if window else {}
    else:
        out["rows"] = window
    return out


@router.delete("/{job_id}", response_model=JobStatus, name="cancel",
               responses={**NOT_FOUND, 409: {"model": ErrorMessage, "description": "Already finished."}})
def cancel_job(job_id: str, services: ServicesDep):
    """Cancel a queued or running job (a running one stops at its next check)."""
    return services.runner.cancel(job_id)
