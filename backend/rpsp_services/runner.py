"""The job runner: one code path for every job kind, whatever executes it.

:class:`JobRunner` owns the logic; an executor (:mod:`rpsp_services.executor`) decides *where* its steps
run: in this process (a thread per job, design evaluations in a process pool) or on Celery workers (one
task per job start and one per chunk). Every step is idempotent and re-entrant:

* ``run_job(id)``: marks the job running; an optimize job runs the optimiser loop right here, with every
  population evaluated through the cache (a redelivered task replays from the cache up to where the lost
  one stopped); a sweep or evaluate_batch job splits its designs into chunks and hands them to the
  executor.
* ``run_chunk(id, i)``: evaluates chunk ``i`` through the cache, stores its results in the job store, sets
  the progress; whoever completes the last chunk assembles the result (``finalize``).

Cancellation is a flag in the job store, read by the optimiser's ``should_stop`` and by every chunk.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import threading
import uuid

import numpy as np

from . import evaluation as ev
from .cache import Cache
from .errors import InvalidInput, ServiceError, ServiceUnavailable
from .jobs import CANCELLED, FAILED, SUCCEEDED, TERMINAL

log = logging.getLogger("rpsp_services.runner")

OBJECTIVES = ("inv_volume", "gamma_pt")
#: hypervolume reference point (1/V_T in 1/(m·rad³), Γ_pt) unless a job gives ``hv_ref``: beyond every
#: non-empty design of the default box (1/V_T ~ 7-100, Γ_pt ~ 1.5-13), fixed so fronts compare across jobs
DEFAULT_HV_REF = (200.0, 20.0)


class LeaseHeld(ServiceError):
    """Another live worker owns this optimize job (a duplicate delivery): retry later."""


def _base_design(spec: dict) -> dict:
    from rpsp.model import PRESETS

    preset = spec.get("preset") or "default"
    p = PRESETS.get(preset, PRESETS["default"])
    params = spec.get("params") or {}
    lo, hi = params.get("a_min", p["a_min"]), params.get("a_max", p["a_max"])
    a = p["a"]
    try:
        if not (float(lo) <= a <= float(hi)):  # params moved the a range: any design inside it
            a = 0.5 * (float(lo) + float(hi))
    except (TypeError, ValueError):
        pass  # the core names the bad a_min/a_max
    return {"a": a, "alpha": p["alpha"], "preset": preset, "params": params}


def job_bounds(spec: dict) -> dict:
    base = _base_design(spec)
    model = ev.build_model(base, ("body",))
    b = {"a": [float(model.a_min), float(model.a_max)], "alpha": [0.0, math.pi / 2]}
    b.update({k: [float(v[0]), float(v[1])] for k, v in (spec.get("bounds") or {}).items() if v is not None})
    return b


def sweep_designs(spec: dict) -> list[dict]:
    """The sweep's grid, a-major: ``n_a`` values of a times ``n_alpha`` values of alpha, bounds inclusive."""
    b = job_bounds(spec)
    base = _base_design(spec)
    a_vals = np.linspace(b["a"][0], b["a"][1], int(spec["n_a"]))
    al_vals = np.linspace(b["alpha"][0], b["alpha"][1], int(spec["n_alpha"]))
    return [dict(base, a=float(a), alpha=float(al)) for a in a_vals for al in al_vals]


def job_designs(spec: dict) -> list[dict]:
    if spec["kind"] == "sweep":
        return sweep_designs(spec)
    if spec["kind"] == "evaluate_batch":
        return [{"a": d["a"], "alpha": d["alpha"], "preset": d.get("preset") or "default",
                 "params": d.get("params") or {}} for d in spec["designs"]]
    raise ValueError(f"kind: {spec['kind']!r} has no design list")


def _objectives(v: dict) -> list[float] | None:
    """(inv_volume, gamma_pt) of a non-empty design, else None."""
    if v.get("empty"):
        return None
    f = [v.get(k) for k in OBJECTIVES]
    if any(x is None or not math.isfinite(x) for x in f):
        return None
    return [float(x) for x in f]


def pareto_of(rows: list[dict], ref=None) -> tuple[list[dict], float | None, list | None]:
    """Non-dominated rows (objectives minimised, empty workspaces excluded) and their hypervolume."""
    from rpsp.optimize import hypervolume, nondominated

    feas = [(r, f) for r in rows if (f := _objectives(r)) is not None]
    if not feas:
        return [], 0.0, None if ref is None else [float(x) for x in ref]
    F = np.array([f for _, f in feas])
    idx = np.asarray(nondominated(F), dtype=int)
    front = sorted((feas[i][0] for i in idx), key=lambda r: (r["inv_volume"], r["gamma_pt"]))
    hv = float(hypervolume(F[idx], ref)) if ref is not None else None
    pareto = [{"a": r["a"], "alpha": r["alpha"], "inv_volume": r["inv_volume"], "gamma_pt": r["gamma_pt"]}
              for r in front]
    return pareto, hv, None if ref is None else [float(x) for x in ref]


def hv_reference(spec: dict) -> np.ndarray:
    """The job's hypervolume reference point (``spec["hv_ref"]`` or :data:`DEFAULT_HV_REF`)."""
    return np.asarray(spec.get("hv_ref") or DEFAULT_HV_REF, dtype=float)


#: starts of one chunk after which it is failed instead of run again (each start beyond the first means its
#: worker was killed, the chunk hit the hard time limit, or a fault lost it): a poisoned chunk cannot
#: stall the queue by being redelivered forever
MAX_CHUNK_ATTEMPTS = 5


def _is_time_limit(exc: BaseException) -> bool:
    """Celery's SoftTimeLimitExceeded (matched by name: the services layer does not import Celery)."""
    return any(c.__name__ == "SoftTimeLimitExceeded" for c in type(exc).__mro__)


def _failed_row(d: dict, reason: str) -> dict:
    """The row of a design that could not be evaluated: no objectives (never on a front), the reason."""
    return {"a": float(d["a"]), "alpha": float(d["alpha"]), "inv_volume": None, "gamma_pt": None,
            "empty": None, "failed": True, "error": reason, "cached": False}


def _row(v: dict) -> dict:
    keep = ("a", "alpha", "inv_volume", "gamma_pt", "volume", "n_feasible", "kci_max", "empty",
            "empty_reason", "infeasibility", "cached")
    return {k: v.get(k) for k in keep if k in v}


class JobRunner:
    def __init__(self, store, cache: Cache, executor, settings) -> None:
        self.store = store
        self.cache = cache
        self.executor = executor
        self.settings = settings

    # ---- API side ----------------------------------------------------------------------------------
    def submit(self, spec: dict, client: str = "") -> dict:
        job = self.store.create(spec["kind"], spec, client=client, max_active=self.settings.max_jobs_per_client)
        try:
            self.executor.submit_job(self, job["id"])
        except ServiceUnavailable as exc:
            self.store.finish(job["id"], FAILED, f"could not be queued: {exc}")
            raise
        return job

    def cancel(self, job_id: str) -> dict:
        return self.store.request_cancel(job_id)

    # ---- execution side ----------------------------------------------------------------------------
    def run_job(self, job_id: str, owner: str | None = None) -> None:
        try:
            job = self.store.get(job_id)
            if job["status"] in TERMINAL:
                return
            spec = self.store.spec(job_id)
            if spec["kind"] == "optimize":
                self._run_optimize(job_id, spec, owner or f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex}")
            else:
                self._start_chunks(job_id, spec)
        except (LeaseHeld, ServiceUnavailable):
            raise
        except InvalidInput as exc:
            self.store.finish(job_id, FAILED, f"invalid input at {'.'.join(map(str, exc.loc))}: {exc.message}")
        except Exception as exc:  # a job must end failed, not hang in 'running'
            log.exception("job %s failed", job_id)
            self.store.finish(job_id, FAILED, f"{exc.__class__.__name__}: {exc}")

    def _start_chunks(self, job_id: str, spec: dict) -> None:
        designs = job_designs(spec)
        n = max(1, math.ceil(len(designs) / self.settings.chunk_size))
        self.store.set_n_chunks(job_id, n)
        if not self.store.mark_running(job_id, f"0/{n} chunks"):
            return
        if self.store.cancel_requested(job_id):
            self.store.finish(job_id, CANCELLED, "cancelled")
            return
        done = set(self.store.chunk_results(job_id))
        todo = [i for i in range(n) if i not in done]
        if not todo:
            self.finalize(job_id)
            return
        self.executor.submit_chunks(self, job_id, todo)

    def run_chunk(self, job_id: str, index: int) -> None:
        try:
            job = self.store.get(job_id)
            if job["status"] in TERMINAL:
                return
            if self.store.cancel_requested(job_id):
                self.store.finish(job_id, CANCELLED, "cancelled")
                return
            spec = self.store.spec(job_id)
            designs = job_designs(spec)
            size = self.settings.chunk_size
            n = self.store.n_chunks(job_id) or max(1, math.ceil(len(designs) / size))
            stored, n_done = self.store.chunk_state(job_id, index)
            if stored:  # a duplicate delivery (redelivered after a fault, or re-sent by the watchdog)
                if n_done >= n:
                    self.finalize(job_id)
                return
            part = designs[index * size:(index + 1) * size]
            attempt = self.store.chunk_attempt(job_id, index)
            if attempt > MAX_CHUNK_ATTEMPTS:  # it killed its worker (or hit the hard time limit) every time
                reason = (f"not evaluated: chunk {index} was started {attempt - 1} times and never finished "
                          "(its worker was killed or hit the hard time limit each time)")
                rows = [_failed_row(d, reason) for d in part]
            else:
                rows = self._evaluate_rows(part, spec.get("resolution", "standard"))
            n_done = self.store.set_chunk_result(job_id, index, rows)
            self.store.set_progress(job_id, n_done / n, f"{n_done}/{n} chunks")
            if n_done >= n:
                self.finalize(job_id)
        except ServiceUnavailable:
            raise
        except Exception as exc:
            log.exception("job %s chunk %s failed", job_id, index)
            self.store.finish(job_id, FAILED, f"chunk {index}: {exc.__class__.__name__}: {exc}")

    def _evaluate_rows(self, part: list[dict], resolution) -> list[dict]:
        """One row per design, each through the cache. A design whose evaluation raises gets a failed row
        with the reason (the job goes on); when the chunk's soft time limit fires, the design being
        evaluated and those after it get failed rows saying so. Outages (:class:`ServiceUnavailable`) and
        the worker's own shutdown propagate."""
        rows: list[dict] = []
        for j, d in enumerate(part):
            try:
                v = ev.evaluate_cached([d], resolution, self.cache, compute=self.executor.compute)[0]
                rows.append(_row(v))
            except ServiceUnavailable:
                raise
            except Exception as exc:
                if _is_time_limit(exc):
                    limit = getattr(self.settings, "chunk_soft_time_limit_s", None)
                    rows.append(_failed_row(d, f"evaluation exceeded the chunk time limit ({limit} s)"))
                    rows += [_failed_row(x, f"not evaluated: the chunk time limit ({limit} s) was spent on "
                                            f"the design before it") for x in part[j + 1:]]
                    break
                log.exception("design %s failed", {k: d.get(k) for k in ("a", "alpha")})
                rows.append(_failed_row(d, f"{exc.__class__.__name__}: {exc}"))
        return rows

    def finalize(self, job_id: str) -> None:
        if self.store.get(job_id)["status"] in TERMINAL:
            return
        if self.store.cancel_requested(job_id):
            self.store.finish(job_id, CANCELLED, "cancelled")
            return
        spec = self.store.spec(job_id)
        chunks = self.store.chunk_results(job_id)
        n = self.store.n_chunks(job_id)
        if len(chunks) < n:
            return
        rows = [r for i in range(n) for r in chunks[i]]
        failed = [r for r in rows if r.get("failed")]
        if rows and len(failed) == len(rows):
            self.store.finish(job_id, FAILED, f"every design failed; the first: {failed[0].get('error')}")
            return
        pareto, hv, ref = pareto_of(rows, hv_reference(spec))
        hits = sum(1 for r in rows if r.get("cached"))
        job = self.store.get(job_id)
        result = {"kind": spec["kind"], "pareto": pareto, "hypervolume": hv, "hv_ref": ref,
                  "evaluations": len(rows), "cache_hits": hits, "wall_s": _elapsed(job),
                  "resolution": spec.get("resolution", "standard")}
        if spec["kind"] == "sweep":
            result["grid"] = rows
            result["n_a"], result["n_alpha"] = int(spec["n_a"]), int(spec["n_alpha"])
        else:
            result["results"] = rows
        result["failed"] = len(failed)
        msg = f"{len(rows)} designs evaluated" + (f", {len(failed)} failed (see their rows)" if failed else "")
        self.store.finish(job_id, SUCCEEDED, msg, result=result)

    # ---- optimize ----------------------------------------------------------------------------------
    def _run_optimize(self, job_id: str, spec: dict, owner: str) -> None:
        from rpsp.optimize import DesignProblem, run_optimizer

        ttl = self.settings.lease_ttl_s
        if not self.store.acquire_lease(job_id, owner, ttl):
            raise LeaseHeld(job_id)
        stop_beat = threading.Event()

        def beat():
            while not stop_beat.wait(ttl / 3):
                try:
                    self.store.acquire_lease(job_id, owner, ttl)
                except Exception:  # Redis hiccup: the next beat retries
                    pass

        hb = threading.Thread(target=beat, name=f"lease-{job_id[:8]}", daemon=True)
        hb.start()
        try:
            if not self.store.mark_running(job_id, "optimising"):
                return
            base = _base_design(spec)
            resolution = spec.get("resolution", "standard")
            counts = {"hits": 0, "misses": 0}

            def evaluate_fn(pairs):
                designs = [dict(base, a=float(a), alpha=float(al)) for a, al in pairs]
                values = ev.evaluate_cached(designs, resolution, self.cache, compute=self.executor.compute)
                for v in values:
                    counts["hits" if v["cached"] else "misses"] += 1
                return values  # DesignProblem reads the cached dicts (Mapping) as it reads DesignEvaluation

            problem = make_problem(DesignProblem, base, resolution, job_bounds(spec), evaluate_fn,
                                   hv_ref=hv_reference(spec))

            def callback(fraction, value, info):
                it = info.get("iteration") if isinstance(info, dict) else None
                self.store.set_progress(job_id, float(fraction),
                                        f"iteration {it}/{info.get('iterations')}" if it is not None else None)

            def should_stop():
                return self.store.cancel_requested(job_id)

            res = run_optimizer(spec["algorithm"], problem, population=int(spec["population"]),
                                iterations=int(spec["iterations"]), seed=int(spec.get("seed", 0)),
                                callback=callback, should_stop=should_stop)
            if getattr(res, "cancelled", False) or self.store.cancel_requested(job_id):
                self.store.finish(job_id, CANCELLED, "cancelled")
                return
            result = optimize_result(res, problem, counts, spec)
            result["wall_s"] = _elapsed(self.store.get(job_id))
            self.store.finish(job_id, SUCCEEDED, f"{result['evaluations']} evaluations", result=result)
        finally:
            stop_beat.set()
            try:
                self.store.release_lease(job_id, owner)
            except Exception:
                pass


def make_problem(DesignProblem, base: dict, resolution, bounds: dict, evaluate_fn, hv_ref=None):
    return DesignProblem(preset=base["preset"], params=base["params"] or None, resolution=resolution,
                         bounds={k: tuple(v) for k, v in bounds.items()}, evaluate_fn=evaluate_fn,
                         hv_ref=None if hv_ref is None else tuple(float(x) for x in hv_ref))


def optimize_result(res, problem, counts: dict, spec: dict) -> dict:
    from rpsp.optimize import hypervolume

    X = np.asarray(res.X, dtype=float).reshape(-1, 2)
    F = np.asarray(res.F, dtype=float).reshape(len(X), -1)
    feas = np.asarray(res.feasible if getattr(res, "feasible", None) is not None else np.ones(len(X), bool))
    pareto = [{"a": float(x[0]), "alpha": float(x[1]), "inv_volume": float(f[0]), "gamma_pt": float(f[1])}
              for x, f, ok in zip(X, F, feas) if ok]
    pareto.sort(key=lambda r: (r["inv_volume"], r["gamma_pt"]))
    ref = getattr(problem, "hv_ref", None)
    hv = float(hypervolume(F[feas], ref)) if ref is not None and feas.any() else (0.0 if ref is not None else None)
    return {"kind": "optimize", "algorithm": spec["algorithm"], "pareto": pareto, "hypervolume": hv,
            "hv_ref": None if ref is None else [float(x) for x in np.asarray(ref).ravel()],
            "evaluations": int(res.evaluations), "iterations": int(getattr(res, "iterations", 0)),
            "cache_hits": counts["hits"], "cache_misses": counts["misses"],
            "history": [[int(e), None if h is None else float(h)] for e, h in getattr(res, "history", [])],
            "seed": int(spec.get("seed", 0)), "population": int(spec["population"]),
            "resolution": spec.get("resolution", "standard")}


def _elapsed(job: dict) -> float:
    from datetime import datetime

    try:
        start = datetime.fromisoformat(job["started_at"] or job["created_at"])
        from datetime import timezone

        return (datetime.now(timezone.utc) - start).total_seconds()
    except Exception:
        return 0.0
