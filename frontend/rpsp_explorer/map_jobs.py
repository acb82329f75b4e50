"""The design map's computation, one per map for every browser of an explorer (:meth:`Shared.design_map`).

A map is of a :class:`MapSpec` (two design variables, their bounds, the preset and parameters, the
evaluation resolution). Its :class:`MapComputation` runs sweep jobs through the API, coarse grid first and
then finer ones (``levels``: n × n points each, 5, 9, 17, 33 by default — each grid of 2n − 1 points per
variable holds the points of the one before bit for bit, so the API's cache answers those: a 5 × 5 sweep
after the 33 × 33 one had 25 cache hits of 25), and tells its listeners (the sessions showing it) of its
progress and of each finished grid. A second browser asking for the same map gets the same computation:
no second job.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from rpsp.model import PRESETS

from .client import TERMINAL, ApiClient, ApiError, design
from .design_map import MapGrid
from .state import log

#: n of the n × n sweeps of a map, coarse first (``RPSP_EXPLORER_MAP_LEVELS``, e.g. ``5,9``, overrides):
#: the 5 × 5 job took 3.8 s at load 11 (tests/frontend/test_explorer_map.py, 2026-12-18), and its 25 designs
#: are reused by the 9 × 9 one.
DEFAULT_LEVELS = (5, 9, 17, 33)
#: How often a running map job's status is read (s).
POLL_S = 0.5


def levels_from_env(default: tuple[int, ...] = DEFAULT_LEVELS) -> tuple[int, ...]:
    """The map's levels from ``RPSP_EXPLORER_MAP_LEVELS`` (comma-separated n ≥ 1), else ``default``."""
    raw = os.environ.get("RPSP_EXPLORER_MAP_LEVELS", "").strip()
    if not raw:
        return tuple(default)
    try:
        out = tuple(int(x) for x in raw.split(",") if x.strip())
    except ValueError as exc:
        raise ValueError(f"RPSP_EXPLORER_MAP_LEVELS: comma-separated integers, got {raw!r}") from exc
    if not out or any(n < 1 for n in out):
        raise ValueError(f"RPSP_EXPLORER_MAP_LEVELS: integers >= 1, got {raw!r}")
    return out


@dataclass(frozen=True)
class MapSpec:
    """What a map is of (its key in :class:`~rpsp_explorer.shared.Shared`): the variables across (x) and up
    (y) with their bounds, the preset and parameter overrides (sorted (name, value) pairs), the resolution,
    and ``at``: the values of a and α when one of them is not mapped (sorted pairs; the map of two variables
    of an N-variable job holds every other variable at the selected design's value, a and α here, the others
    in ``params``).

    The (a, α) map is a sweep job; any other pair is an ``evaluate_batch`` job of the n × n grid (the API's
    sweep varies a and α only), its designs x-major as a sweep's."""

    x: str = "a"
    y: str = "alpha"
    x_bounds: tuple[float, float] = (PRESETS["default"]["a_min"], PRESETS["default"]["a_max"])
    y_bounds: tuple[float, float] = (0.0, math.pi / 2)
    preset: str = "default"
    params: tuple[tuple[str, float], ...] = ()
    resolution: str = "coarse"
    at: tuple[tuple[str, float], ...] = ()

    @classmethod
    def of(cls, preset: str = "default", params: dict | None = None, resolution: str = "coarse") -> MapSpec:
        """The (a, α) map of a preset (its a range, α over [0, π/2]) with parameter overrides."""
        p = PRESETS[preset]
        return cls(x_bounds=(float(p["a_min"]), float(p["a_max"])), preset=preset,
                   params=tuple(sorted((k, float(v)) for k, v in (params or {}).items())), resolution=resolution)

    @classmethod
    def of_variables(cls, x: str, y: str, bounds: dict, design: dict, preset: str = "default",
                     resolution: str = "coarse") -> MapSpec:
        """The map of variables ``x`` and ``y`` over their ``bounds`` ({name: (lo, hi)}, an N-variable job's),
        every other variable and parameter at ``design``'s value ({a, alpha, **parameter overrides}: the
        selected design's)."""
        if x == y:
            raise ValueError(f"map: x and y must be two different variables, got {x!r} twice")
        for n in (x, y):
            if n not in bounds:
                raise ValueError(f"map: no bounds for variable {n!r} (the job varies {', '.join(bounds)})")
            lo, hi = (float(v) for v in bounds[n])
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"map: bounds of {n!r} must be finite with lo < hi, got [{lo}, {hi}]")
        at = tuple(sorted((k, float(design[k])) for k in ("a", "alpha") if k not in (x, y)))
        params = tuple(sorted((k, float(v)) for k, v in design.items() if k not in ("a", "alpha", x, y)))
        return cls(x=x, y=y, x_bounds=tuple(float(v) for v in bounds[x]),  # type: ignore[arg-type]
                   y_bounds=tuple(float(v) for v in bounds[y]), preset=preset, params=params,  # type: ignore[arg-type]
                   resolution=resolution, at=at)

    @property
    def is_sweep(self) -> bool:
        return (self.x, self.y) == ("a", "alpha")

    def values(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The n values of x and of y (``np.linspace`` over the bounds, as the API's sweep grid: a grid of
        2n − 1 values holds those of n)."""
        return np.linspace(*self.x_bounds, int(n)), np.linspace(*self.y_bounds, int(n))

    def designs(self, n: int) -> list[dict]:
        """The API's designs of the n × n grid, x-major (the evaluate_batch job's, in its rows' order)."""
        xs, ys = self.values(n)
        return [design(a, al, self.preset, params) for xv in xs for yv in ys
                for a, al, params in [self.design_of(xv, yv)]]

    def design_of(self, xv: float, yv: float) -> tuple[float, float, dict[str, float]]:
        """(a, α, parameter overrides) of the map's point (x = xv, y = yv): the design a click selects."""
        v = {**dict(self.at), self.x: float(xv), self.y: float(yv)}
        params = {**dict(self.params), **{k: x for k, x in v.items() if k not in ("a", "alpha")}}
        return float(v["a"]), float(v["alpha"]), params

    def job_spec(self, n: int) -> dict:
        """The API's job of the n × n grid of this map: a sweep for (a, α), else an evaluate_batch."""
        if not self.is_sweep:
            return {"kind": "evaluate_batch", "designs": self.designs(n), "resolution": self.resolution}
        spec: dict[str, Any] = {"kind": "sweep", "n_a": int(n), "n_alpha": int(n), "resolution": self.resolution,
                                "preset": self.preset,
                                "bounds": {"a": list(self.x_bounds), "alpha": list(self.y_bounds)}}
        if self.params:
            spec["params"] = dict(self.params)
        return spec

    def columns(self, n: int, cols: dict[str, list]) -> dict[str, list]:
        """The rows' columns of the n × n job with x and y added (an evaluate_batch row names a and α only):
        the values this map sent, in the job's order."""
        if self.is_sweep:
            return cols
        xs, ys = self.values(n)
        out = dict(cols)
        out[self.x] = [float(v) for v in np.repeat(xs, len(ys))]
        out[self.y] = [float(v) for v in np.tile(ys, len(xs))]
        return out

    def label(self) -> str:
        extra = "".join(f", {k} = {v:g}" for k, v in (*self.at, *self.params))
        return f"({self.x}, {self.y}), preset {self.preset}{extra}, {self.resolution}"


class MapComputation:
    """The sweeps of one map, coarse to fine, in a thread of their own; ``grid`` is the finest finished one.

    Listeners (``fn(computation)``) are called from that thread on every status change and finished grid.
    ``on_job(job_id, spec)`` is told of every job submitted (the explorer's job list).
    """

    def __init__(self, api: ApiClient, spec: MapSpec, levels: tuple[int, ...] = DEFAULT_LEVELS,
                 on_job: Callable[[str, dict], None] | None = None):
        self.api, self.spec, self.levels, self.on_job = api, spec, tuple(levels), on_job
        self.lock = threading.Lock()
        self._listeners: list[Callable[[MapComputation], None]] = []
        self.grid: MapGrid | None = None
        self.running: dict | None = None  # {n, job_id, progress, status}
        self.job_ids: list[str] = []
        self.error: str | None = None
        self.done = False
        self.started_at: float | None = None
        #: per finished level: {n, job_id, job_s (submit → rows read), since_start_s}
        self.timings: list[dict] = []
        self._thread: threading.Thread | None = None

    # ---- listeners -------------------------------------------------------------------------------------
    def subscribe(self, fn: Callable[[MapComputation], None]) -> None:
        with self.lock:
            if fn not in self._listeners:
                self._listeners.append(fn)

    def unsubscribe(self, fn: Callable[[MapComputation], None]) -> None:
        with self.lock:
            if fn in self._listeners:
                self._listeners.remove(fn)

    def _notify(self) -> None:
        with self.lock:
            fns = list(self._listeners)
        for fn in fns:
            try:
                fn(self)
            except Exception:  # noqa: BLE001 - one session's failure must not stop the map for the others
                log.exception("design map: a listener failed")

    # ---- running ---------------------------------------------------------------------------------------
    @property
    def failed(self) -> bool:
        return self.error is not None

    def start(self) -> None:
        with self.lock:
            if self._thread is not None:
                return
            self.started_at = time.time()
            self._thread = threading.Thread(target=self._run, daemon=True, name="explorer-design-map")
            self._thread.start()

    def _run(self) -> None:
        try:
            for n in self.levels:
                self._level(n)
            self.done = True
        except Exception as exc:  # noqa: BLE001 - shown to every browser showing the map
            self.error = str(exc) if isinstance(exc, ApiError) else f"{type(exc).__name__}: {exc}"
            log.warning("design map %s: %s", self.spec.label(), self.error)
        finally:
            self.running = None
            self._notify()

    def _level(self, n: int) -> None:
        t0 = time.time()
        spec = self.spec.job_spec(n)
        job = self.api.submit_job(spec)
        job_id = job["id"]
        self.job_ids.append(job_id)
        if self.on_job is not None:
            self.on_job(job_id, spec)
        self.running = {"n": n, "job_id": job_id, "progress": 0.0, "status": "queued"}
        self._notify()
        while True:
            st = self.api.job(job_id)
            if (st.get("progress"), st.get("status")) != (self.running["progress"], self.running["status"]):
                self.running = {"n": n, "job_id": job_id, "progress": float(st.get("progress") or 0.0),
                                "status": st.get("status")}
                self._notify()
            if st.get("status") in TERMINAL:
                break
            time.sleep(POLL_S)
        if st["status"] != "succeeded":
            raise ApiError(f"map {spec['kind']} {n}x{n} ({job_id[:8]}) {st['status']}: {st.get('message', '')}")
        cols: dict[str, list] = {}
        for page in self.api.job_rows(job_id, page=5000, columns=True):
            for f, vals in page.items():
                cols.setdefault(f, []).extend(vals)
        cols = self.spec.columns(n, cols)
        grid = MapGrid.from_columns(cols, self.spec.x, self.spec.y, resolution=self.spec.resolution, job_id=job_id)
        with self.lock:
            self.grid = grid
        self.timings.append({"n": n, "job_id": job_id, "job_s": time.time() - t0,
                             "since_start_s": time.time() - (self.started_at or t0)})
        self._notify()

    def describe(self) -> str:
        """One line of where the map is: the shown grid, the refinement running, or the error."""
        g = self.grid
        shown = f"{g.shape[0]}×{g.shape[1]} shown" if g is not None else "no grid yet"
        if self.error:
            return f"{shown}; **failed**: {self.error}"
        r = self.running
        if r is not None:
            verb = "computing" if g is None else "refining to"
            return f"{shown}; {verb} {r['n']}×{r['n']}: {r['status']} {100 * r['progress']:.0f} %"
        if self.done:
            return f"{shown} (finest of {', '.join(f'{n}×{n}' for n in self.levels)})"
        return f"{shown}; starting"
