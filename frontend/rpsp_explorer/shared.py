"""What every browser of one explorer shares (:class:`Shared`): the API client, a cache of evaluations and
of job results, and the jobs started from any page or listed by the API."""

from __future__ import annotations

import threading
import time
from typing import Any

import viser

from .client import TERMINAL, ApiClient, ApiError
from .map_jobs import MapComputation, MapSpec, levels_from_env


class Shared:
    """What all browsers of one explorer share: the API client, evaluations and the jobs list."""

    def __init__(self, api: ApiClient, server: viser.ViserServer):
        self.api, self.server = api, server
        self.lock = threading.Lock()
        self._evals: dict[str, dict] = {}
        self._results: dict[str, dict] = {}
        #: job id -> {id, kind, algorithm, label, spec, status, order}
        self.jobs: dict[str, dict] = {}
        #: the design maps (one computation per MapSpec for every browser) and their sweeps' n, coarse first
        self._maps: dict = {}
        self.map_levels = levels_from_env()

    # ---- evaluations (the API caches too; this saves the round trip for Table I on every connect) -------
    def evaluate(self, design: dict, resolution: Any) -> dict:
        key = repr((sorted(design.items(), key=lambda kv: kv[0]), resolution))
        with self.lock:
            hit = self._evals.get(key)
        if hit is not None:
            return hit
        ev = self.api.evaluate(design, resolution)
        with self.lock:
            self._evals[key] = ev
        return ev

    # ---- the design map ---------------------------------------------------------------------------------
    def design_map(self, spec: MapSpec) -> MapComputation:
        """The map of ``spec``: the running or finished computation every browser shares, started now if
        there is none (or the last one failed)."""
        with self.lock:
            m = self._maps.get(spec)
            new = m is None or m.failed
            if new:
                m = self._maps[spec] = MapComputation(self.api, spec, self.map_levels, on_job=self.register_job)
        if new:
            m.start()
        return m

    # ---- jobs ------------------------------------------------------------------------------------------
    def _label(self, job: dict) -> str:
        spec = job.get("spec") or {}
        what = job.get("algorithm") or spec.get("algorithm") or ""
        if job.get("kind") == "sweep" and spec:
            what = f"{spec.get('n_a')}x{spec.get('n_alpha')}"
        return f"{job['kind']} {what} [{job['id'][:8]}]".replace("  ", " ")

    def register_job(self, job_id: str, spec: dict, status: str = "queued", owner: str | None = None) -> None:
        """Remember a job; ``owner`` is the session (browser) that started it, if one of ours did."""
        with self.lock:
            if job_id not in self.jobs:
                job = {"id": job_id, "kind": spec.get("kind"), "algorithm": spec.get("algorithm"), "spec": spec,
                       "status": status, "order": time.time(), "owner": owner}
                job["label"] = self._label(job)
                self.jobs[job_id] = job
            elif owner is not None:
                self.jobs[job_id]["owner"] = owner

    def mark_finished(self, job_id: str, status: dict) -> None:
        with self.lock:
            if job_id in self.jobs:
                self.jobs[job_id]["status"] = status.get("status")

    def discover_jobs(self) -> None:
        """Add the jobs the API lists (if it lists them), e.g. ones started from the CLI."""
        try:
            listed = self.api.list_jobs()
        except ApiError:
            listed = None
        for j in listed or []:
            if not isinstance(j, dict) or "id" not in j or j.get("kind") not in ("optimize", "sweep"):
                continue
            self.register_job(j["id"], {"kind": j.get("kind"), "algorithm": j.get("algorithm")},
                              status=j.get("status", "queued"))
            with self.lock:
                self.jobs[j["id"]]["status"] = j.get("status", self.jobs[j["id"]]["status"])
                if j.get("created_at"):
                    self.jobs[j["id"]]["order"] = str(j["created_at"])

    def finished_jobs(self, where=None) -> list[dict]:
        """Succeeded jobs that ``where(job)`` keeps (default: optimise and sweep jobs), oldest first
        (refreshing the status of unfinished ones)."""
        with self.lock:
            pending = [j["id"] for j in self.jobs.values() if j["status"] not in TERMINAL]
        for jid in pending:
            try:
                st = self.api.job(jid)
                self.mark_finished(jid, st)
            except ApiError:
                pass
        with self.lock:
            keep = where or (lambda j: j["kind"] in ("optimize", "sweep"))
            done = [j for j in self.jobs.values() if j["status"] == "succeeded" and keep(j)]
        return sorted(done, key=lambda j: str(j["order"]))

    def front_size(self, job_id: str) -> int:
        """How many designs the job's front has (0 when its result cannot be read)."""
        try:
            res = self.result(job_id)
        except ApiError:
            return 0
        return sum(1 for p in res.get("pareto") or [] if p.get("inv_volume") is not None)

    def default_front_job(self, owner: str | None) -> dict | None:
        """The job whose front a page shows by default: the newest succeeded job of ``owner`` (the page's own)
        with a non-empty front, else the newest non-empty one of anyone; None when every front is empty."""
        jobs = self.finished_jobs()[::-1]  # newest first
        mine = [j for j in jobs if owner is not None and j.get("owner") == owner]
        others = [j for j in jobs if j not in mine]
        for j in mine + others:
            if self.front_size(j["id"]) > 0:
                return j
        return None

    def job_info(self, job_id: str) -> dict:
        with self.lock:
            return dict(self.jobs.get(job_id, {}))

    def result(self, job_id: str) -> dict:
        with self.lock:
            hit = self._results.get(job_id)
        if hit is None:
            hit = self.api.job_result(job_id)
            with self.lock:
                self._results[job_id] = hit
        return hit

    def latest_sweep_front(self) -> list[dict] | None:
        sweeps = [j for j in self.finished_jobs() if j["kind"] == "sweep"]
        if not sweeps:
            return None
        try:
            return [p for p in self.result(sweeps[-1]["id"]).get("pareto", []) if p.get("inv_volume") is not None]
        except ApiError:
            return None
