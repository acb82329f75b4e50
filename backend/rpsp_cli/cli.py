"""``rpsp``: serve the API (and the explorer), run a worker, evaluate/optimise/sweep designs and check one against a
specification from the shell, print the OpenAPI document, reproduce the report.

``evaluate``, ``check``, ``optimize`` and ``sweep`` call the core directly (no server), after validating their options
as the API validates the same request: its request models (``rpsp_api.schemas``), its limits
(``rpsp_services.Settings`` from the environment, checked by ``rpsp_api``'s own functions) and the services'
check with the core (``rpsp_services.job_specs``). ``sweep`` is the core's :func:`rpsp.objectives.sweep` on
the job's grid; its rows are the service's. Bad input of any command exits with code 2 and one line
on stderr, ``rpsp <command>: <option>: <reason>``. Progress bars (whole iterations, designs or report
stages) go to stderr, results to stdout (or ``--out FILE``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import threading
from typing import Any, Sequence

RESOLUTION_HELP = "workspace grid: coarse | standard | fine | N_HxN_PHI (e.g. 12x16)"


# ---- errors: one line on stderr, exit code 2 ---------------------------------------------------------
class UsageError(Exception):
    """Bad input: ``main`` prints ``rpsp <command>: <option>: <reason>`` (one line) and returns 2."""

    def __init__(self, option: str, reason: str) -> None:
        super().__init__(f"{option}: {reason}" if option else reason)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block): ``rpsp sweep: --n-a: invalid int value: 'x'``."""

    def error(self, message: str):
        message = re.sub(r"^argument ", "", message)
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


#: request field -> the option that sets it
OPTIONS = {"a": "--a", "alpha": "--alpha", "preset": "--preset", "params": "--params",
           "resolution": "--resolution", "algorithm": "--algorithm", "population": "--population",
           "iterations": "--iterations", "seed": "--seed", "n_a": "--n-a", "n_alpha": "--n-alpha",
           "processes": "--processes", "a_bounds": "--a-bounds", "alpha_bounds": "--alpha-bounds",
           "spec": "--spec"}
#: limits on a product of options
LIMIT_OPTIONS = {"max_evaluations": "--population x (--iterations + 1)", "max_sweep_designs": "--n-a x --n-alpha"}
_WRAPPERS = {"body", "design", "optimize", "sweep", "evaluate_batch"}


def _branch_tag(x: Any) -> bool:
    """A pydantic union-branch label in an error's loc ("constrained-float", "literal[...]", "ResolutionGrid")."""
    return isinstance(x, str) and (x == "[key]" or "[" in x or "-" in x or x in ("ResolutionGrid", "float", "int"))


def _pick(errors: Sequence[dict]) -> dict:
    """The error to show: a union reports one error per branch; keep the branch the input was meant for."""
    def mismatch(e):
        t = e.get("type", "")
        return t.endswith("_type") or (t == "literal_error" and not isinstance(e.get("input"), str))
    useful = [e for e in errors if not mismatch(e)]
    return (useful or list(errors))[0]


def input_error(errors: Sequence[dict]) -> UsageError:
    """The API's validation errors (pydantic's, the limit checks', the services' ``InvalidInput``) as one
    :class:`UsageError` naming the option: same message as the API's 422 ``detail``."""
    e = _pick(errors)
    loc = [x for x in e.get("loc", ()) if not _branch_tag(x)]
    while loc and loc[0] in _WRAPPERS:
        loc = loc[1:]
    msg = str(e.get("msg", "invalid value"))
    msg = msg.removeprefix("Value error, ")
    limit = (e.get("ctx") or {}).get("limit") if isinstance(e.get("ctx"), dict) else None
    field = str(loc[0]) if loc else ""
    if field == "bounds":  # Bounds' validator names the variable at the start of its message
        var = loc[1] if len(loc) > 1 else msg.split(":", 1)[0]
        field, loc = f"{var}_bounds", loc[2:]
        msg = msg.removeprefix(f"{var}: ")
    else:
        loc = loc[1:]
    option = LIMIT_OPTIONS.get(limit) or OPTIONS.get(field, field or "input")
    if field.endswith("_bounds"):
        loc = [("LO", "HI")[x] if x in (0, 1) else x for x in loc]
    sub = ".".join(str(x) for x in loc if not (field == "resolution" and x in ("n_h", "n_phi") and limit))
    if sub and not msg.startswith(f"{sub}:"):
        msg = f"{sub}: {msg}"
    msg = msg.removeprefix(f"{field}: ")
    if limit:
        msg += f" (environment variable RPSP_{str(limit).upper()})"
    elif e.get("type") not in (None, "value_error", "limit_exceeded") and "input" in e and "got" not in msg:
        msg += f" (got {e['input']!r})"
    return UsageError(option, msg)


def _validated(model, data: dict):
    """``model.model_validate(data)`` (an API request model) with its errors as a UsageError."""
    from pydantic import ValidationError

    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise input_error(exc.errors(include_url=False)) from None


def _checked(fn, *args):
    """Run one of the API's or the services' checks; their errors as a UsageError."""
    from fastapi.exceptions import RequestValidationError
    from rpsp_services.errors import InvalidInput

    try:
        return fn(*args)
    except RequestValidationError as exc:
        raise input_error(exc.errors()) from None
    except InvalidInput as exc:
        raise input_error([{"type": "value_error", "loc": exc.loc, "msg": exc.message}]) from None


def _settings(processes: int | None = None):
    """The service settings from the environment (the limits the API applies), with ``--processes``."""
    from pydantic import ValidationError
    from rpsp_services import Settings

    try:
        return Settings(**({} if processes is None else {"processes": processes}))
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        field = str((errors[0].get("loc") or ("",))[0])
        if field == "processes":
            raise input_error(errors) from None
        var = f"RPSP_{field.upper()}" if field else "the RPSP_* environment"  # a bad deployment setting
        raise UsageError(var, errors[0].get("msg", "invalid value").removeprefix("Value error, ")) from None


# ---- option types (argparse reports their errors) -------------------------------------------------------
def _resolution(text: str) -> Any:
    """A resolution name (validated with the request) or ``N_HxN_PHI`` -> ``{"n_h", "n_phi"}``."""
    if "x" not in text.lower():
        return text
    h, _, p = text.lower().partition("x")
    try:
        return {"n_h": int(h), "n_phi": int(p)}
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected coarse | standard | fine or N_HxN_PHI such as 12x16, "
                                         f"got {text!r}") from None


def _params(text: str) -> dict:
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object such as '{{\"kci_min\": 0.1}}', got {text!r}")
    return value


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid port {text!r} (an integer in [1, 65535])") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be in [1, 65535], got {port}")
    return port


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def _host(option: str, host: str) -> None:
    import socket

    try:
        socket.getaddrinfo(host, None)
    except (OSError, UnicodeError) as exc:
        raise UsageError(option, f"cannot resolve {host!r} ({exc})") from None


def _out_file(path: str | None) -> None:
    """``--out FILE`` must be writable before minutes of computing, not after."""
    if not path:
        return
    if os.path.isdir(path):
        raise UsageError("--out", f"{path!r} is a directory, expected a file name")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise UsageError("--out", f"directory {os.path.dirname(path)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError("--out", f"directory {os.path.dirname(path) or '.'!r} is not writable")


def _emit(obj: Any, out: str | None) -> None:
    text = json.dumps(obj, indent=2, allow_nan=False)
    if out:
        with open(out, "w") as fh:
            fh.write(text + "\n")
        print(f"wrote {out}", file=sys.stderr)
    else:
        print(text)


def _bar(total: int, desc: str, unit: str, **kw):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, unit=unit, dynamic_ncols=True, mininterval=0.2, **kw)


# ---- serve / worker / explorer -----------------------------------------------------------------------
def cmd_serve(args) -> int:
    from uvicorn.config import LOG_LEVELS

    if args.log_level not in LOG_LEVELS:
        raise UsageError("--log-level", f"must be one of {', '.join(LOG_LEVELS)}, got {args.log_level!r}")
    _host("--host", args.host)
    if not args.no_explorer:
        if args.explorer_host:
            _host("--explorer-host", args.explorer_host)
        if args.explorer_port == args.port:
            raise UsageError("--explorer-port", f"must differ from --port ({args.port}), or pass --no-explorer")
    settings = _settings()

    import uvicorn

    api_url = f"http://{args.host}:{args.port}"
    mode = "redis + celery" if settings.redis_url else "embedded (memory cache, in-process executor)"
    print(f"rpsp API:      {api_url}  (docs {api_url}/docs, mode: {mode})", file=sys.stderr)
    if not settings.redis_url and args.workers > 1:
        print("warning: embedded mode keeps jobs in each process's memory; use --workers 1 or set REDIS_URL",
              file=sys.stderr)
    if not args.no_explorer:
        try:
            from rpsp_explorer.app import run as run_explorer
        except ImportError as exc:
            print(f"explorer:      not started ({exc})", file=sys.stderr)
        else:
            ex_host = args.explorer_host or args.host
            print(f"rpsp explorer: http://{ex_host}:{args.explorer_port}", file=sys.stderr)
            threading.Thread(target=run_explorer, args=(api_url, ex_host, args.explorer_port),
                             name="rpsp-explorer", daemon=True).start()
    uvicorn.run("rpsp_api.main:create_app", factory=True, host=args.host, port=args.port,
                workers=args.workers, log_level=args.log_level)
    return 0


def cmd_worker(args) -> int:
    from celery.utils.log import mlevel

    try:
        mlevel(args.loglevel)
    except (KeyError, ValueError):
        raise UsageError("--loglevel", f"must be one of debug, info, warning, error, critical, got "
                                       f"{args.loglevel!r}") from None
    if not _settings().redis_url:
        raise UsageError("", "REDIS_URL is not set (a worker needs Redis as broker and job store)")
    from rpsp_worker.app import app

    argv = ["worker", f"--concurrency={args.concurrency}", f"--loglevel={args.loglevel}", "-P", args.pool]
    if args.hostname:
        argv.append(f"--hostname={args.hostname}")
    app.worker_main(argv)
    return 0


def _api_url(text: str) -> str:
    from urllib.parse import urlsplit

    try:
        u = urlsplit(text)
        u.port  # noqa: B018 (raises on a bad port)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not a URL ({exc}): {text!r}") from None
    if u.scheme not in ("http", "https") or not u.hostname:
        raise argparse.ArgumentTypeError(f"expected http://HOST:PORT or https://HOST:PORT, got {text!r}")
    return text.rstrip("/")


def cmd_explorer(args) -> int:
    _host("--host", args.host)
    try:
        from rpsp_explorer.app import run as run_explorer
    except ImportError as exc:
        raise UsageError("", f"the explorer is not installed ({exc})") from None
    print(f"rpsp explorer: http://{args.host}:{args.port} (API {args.api_url})", file=sys.stderr)
    run_explorer(args.api_url, args.host, args.port)
    return 0


# ---- core commands: validated as the API validates the same request ---------------------------------
def _design(args) -> dict:
    d = {"a": args.a, "alpha": args.alpha, "preset": args.preset}
    if args.params is not None:
        d["params"] = args.params
    return d


def _job(args, kind: str, **fields) -> dict:
    """Validate a job as ``POST /api/v1/jobs`` does: the request model, the server limits
    (``rpsp_services.Settings``, from the environment), then the services' check with the core."""
    from rpsp_api.routes.jobs import _check_limits
    from rpsp_api.schemas import OptimizeJob, SweepJob
    from rpsp_services.job_specs import validate_job_spec

    data = {"kind": kind, "resolution": args.resolution, "preset": args.preset, **fields}
    if args.params is not None:
        data["params"] = args.params
    job = _validated({"optimize": OptimizeJob, "sweep": SweepJob}[kind], data)
    settings = _settings(args.processes)
    _checked(_check_limits, job, settings)
    spec = job.model_dump(mode="json")
    _checked(validate_job_spec, spec)
    return spec


#: units of the rows ``rpsp evaluate`` prints (V_T in the default 4-D volume mode)
UNITS = {"a": "m", "alpha": "rad", "volume": "m·rad³ (V_T)", "inv_volume": "1/(m·rad³)",
         "gamma_pt": "W (Γ_pt, mean λ_pt over the feasible cells)", "n_feasible": "cells",
         "h_range": "m", "kci_max": "(dimensionless)", "infeasibility": "(dimensionless; 0 = not empty)",
         "wall_s": "s", "D": "(‖ν‖ of the twist [ḣ, ω] in λ_pt)", "lambda_max": "W (λ_pt)",
         "lambda_min": "W (λ_pt)", "max_residual": "(eq. 89 stationarity, relative)", "n_evaluated": "poses"}


def _show(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    if isinstance(v, dict) and set(v) == {"n_h", "n_phi"}:
        return f"{v['n_h']}x{v['n_phi']} (n_h x n_phi)"
    return "none" if v is None else str(v)


def cmd_evaluate(args) -> int:
    """``POST /api/v1/designs/evaluate`` without a server: same checks, the core's numbers."""
    from rpsp.objectives import evaluate_design
    from rpsp_api.deps import check_resolution
    from rpsp_api.schemas import EvaluateRequest
    from rpsp_services.jsonable import finite
    from rpsp_services.specs import build_model, resolve

    req = _validated(EvaluateRequest, {"design": _design(args), "resolution": args.resolution})
    _checked(check_resolution, _settings(), req.resolution)
    design = req.design.model_dump()
    resolution = req.resolution if isinstance(req.resolution, str) else req.resolution.model_dump()
    model = _checked(build_model, design)
    ev = evaluate_design(model, _checked(resolve, resolution))
    d = finite({"a": design["a"], "alpha": design["alpha"], "preset": design["preset"], **ev.to_dict()})
    if args.json:
        _emit(d, None)
    else:
        for k, v in d.items():
            unit = UNITS.get(k, "")
            print(f"{k:>14}: {_show(v)}" + (f" {unit}" if unit and v is not None else ""))
    return 0


def _json_file(path: str, option: str):
    """The JSON value in the file ``path`` given to ``option`` (a UsageError naming both when it cannot be read)."""
    try:
        with open(path) as fh:
            text = fh.read()
    except OSError as exc:
        raise UsageError(option, f"cannot read {path!r} ({exc.strerror or exc})") from None
    try:
        return json.loads(text)
    except ValueError as exc:
        raise UsageError(option, f"{path!r} is not valid JSON ({exc})") from None


def _spec_file(path: str, option: str = "--spec") -> dict:
    spec = _json_file(path, option)
    if not isinstance(spec, dict):
        raise UsageError(option, f"{path!r} must hold a JSON object (envelope, duty_cycles, limits), got "
                                 f"{type(spec).__name__}")
    return spec


def _legs(label: str, values: list, fmt: str = "{:>11.6g}") -> str:
    return f"  {label:<18}" + "".join("{:>11}".format("none") if v is None else fmt.format(v) for v in values)


def _print_check(design: dict, d: dict) -> None:
    print(f"design a = {design['a']:g} m, alpha = {design['alpha']:g} rad (preset {design['preset']}"
          + (f", params {json.dumps(design['params'])}" if design.get("params") else "") + ")")
    print(f"meets spec: {'yes' if d['meets_spec'] else 'no'}")
    for r in d["reasons"]:
        print(f"  - {r}")
    env = d["envelope"]
    if env is not None:
        state = "contained" if env["contained"] else "NOT contained"
        print(f"envelope: {state} ({env['n_points']} points, {env['n_infeasible']} infeasible), margin "
              f"{_show(env['margin'])} (binding {env['binding_constraint']} at {_show(env['worst_pose'])})")
    for c in d["duty_cycles"]:
        lim = "within limits" if c["within_limits"] else "exceeds " + ", ".join(c["exceeded"])
        print(f"duty cycle {c['name']!r} ({c['n_samples']} samples over {_show(c['duration'])} s): {lim}")
        print(f"  {'':<18}" + "".join(f"{f'leg {i + 1}':>11}" for i in range(4)))
        print(_legs("force peak (N)", c["force_peak"]))
        print(_legs("force RMS (N)", c["force_rms"]))
        print(_legs("speed peak (m/s)", c["speed_peak"]))
        print(_legs("power peak (W)", c["leg_power_peak"]))
        print(f"  total input power: peak {_show(c['power_peak'])} W, min {_show(c['power_min'])} W; energy per "
              f"cycle: net {_show(c['energy'])} J, positive part {_show(c['energy_positive'])} J")
        sing = _show(c["singular_times"]) + " s" if c["singular_times"] else "none"
        viol = ", ".join(c["violations"]) or "none"
        print(f"  KCI min {_show(c['kci_min'])}; singular instants: {sing}; near-singular samples: "
              f"{c['n_near_singular']}; constraint violations: {viol}")


def cmd_check(args) -> int:
    """``POST /api/v1/designs/check`` without a server: same checks (request model, n_samples limit, the
    core's spec validation), the core's numbers."""
    from rpsp_api.deps import check_max, default_within
    from rpsp_api.schemas import DesignCheckRequest, SampledTrajectory
    from rpsp_services import design_check
    from rpsp_services.errors import InvalidInput

    spec = _spec_file(args.spec)
    req = _validated(DesignCheckRequest, {"design": _design(args), "spec": spec})
    settings = _settings()
    for i, cycle in enumerate(req.spec.duty_cycles):
        default_within(cycle, "n_samples", settings.max_trajectory_samples)
        _checked(check_max, ("body", "spec", "duty_cycles", i, "n_samples"), "max_trajectory_samples",
                 cycle.n_samples, settings.max_trajectory_samples, "n_samples")
        if isinstance(cycle.trajectory, SampledTrajectory):
            _checked(check_max, ("body", "spec", "duty_cycles", i, "trajectory", "t"), "max_trajectory_samples",
                     len(cycle.trajectory.t), settings.max_trajectory_samples, "trajectory samples")
    design = req.design.model_dump()
    try:
        d = design_check.check_design(design, req.spec.model_dump(exclude_none=True))
    except InvalidInput as exc:
        if exc.loc[1:2] == ("spec",):  # the core's message starts with the field's path
            raise UsageError("--spec", exc.message) from None
        raise input_error([{"type": "value_error", "loc": exc.loc, "msg": exc.message}]) from None
    for k in ("cached", "key", "wall_s"):
        d.pop(k, None)
    if args.json:
        _emit(d, None)
    else:
        _print_check(design, d)
    return 0


def _n_variable_fields(args) -> dict:
    """The N-variable fields of an optimize job (docs/specs.md): ``--job FILE`` (a JSON object with any of
    variables, objectives, spec, final_resolution, hv_ref), then ``--variable NAME=LO:HI`` (repeatable),
    ``--objectives a,b,c``, ``--spec FILE`` and ``--final-resolution`` over it."""
    fields: dict = {}
    if args.job:
        extra = _json_file(args.job, "--job")
        if not isinstance(extra, dict):
            raise UsageError("--job", "must hold a JSON object (the optimize job's N-variable fields)")
        unknown = sorted(set(extra) - N_VARIABLE_FIELDS)
        if unknown:
            raise UsageError("--job", f"unknown field(s) {', '.join(unknown)}; it may hold "
                                      f"{', '.join(sorted(N_VARIABLE_FIELDS))}")
        fields.update(extra)
    for text in args.variable or []:
        name, sep, rng = text.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            if not (sep and sep2 and name.strip()):
                raise ValueError
            bounds = [float(lo), float(hi)]
        except ValueError:
            raise UsageError("--variable", f"{text!r} is not NAME=LO:HI (e.g. a=0.4:1.0)") from None
        fields.setdefault("variables", {})[name.strip()] = bounds
    if args.objectives:
        fields["objectives"] = [o.strip() for o in args.objectives.split(",") if o.strip()]
    if args.spec:
        fields["spec"] = _spec_file(args.spec)
    if args.final_resolution is not None:
        fields["final_resolution"] = args.final_resolution
    return fields


#: what ``rpsp optimize --job FILE`` may hold
N_VARIABLE_FIELDS = {"variables", "objectives", "spec", "final_resolution", "hv_ref"}


def cmd_optimize(args) -> int:
    """An optimize job (``POST /api/v1/jobs``, kind optimize) run here, with a bar over the iterations."""
    spec = _job(args, "optimize", algorithm=args.algorithm, population=args.population,
                iterations=args.iterations, seed=args.seed,
                **({"bounds": {k: v for k, v in (("a", args.a_bounds), ("alpha", args.alpha_bounds)) if v}}
                   if args.a_bounds or args.alpha_bounds else {}),
                **_n_variable_fields(args))
    _out_file(args.out)
    from rpsp.optimize import run_optimizer
    from rpsp_services.design_jobs import spec_optimize_result
    from rpsp_services.job_specs import DEFAULT_FINAL_RESOLUTION, is_spec_job, make_problem, make_spec_problem
    from rpsp_services.results import optimize_result

    spec_job = is_spec_job(spec)
    problem = (make_spec_problem(spec, processes=args.processes) if spec_job
               else make_problem(spec, processes=args.processes))
    bar = _bar(int(spec["iterations"]), spec["algorithm"], "it")

    def callback(fraction, hv, info):
        bar.set_postfix(evals=info.get("evaluations"), front=info.get("front_size"),
                        **({"hv": f"{hv:.4g}"} if hv is not None else {}), refresh=False)
        bar.update(int(info.get("iteration", 0)) - bar.n)

    try:
        try:
            res = run_optimizer(spec["algorithm"], problem, population=spec["population"],
                                iterations=spec["iterations"], seed=spec["seed"], callback=callback)
        finally:
            bar.close()
        if spec_job:  # the front again at the final resolution, as the job does
            final_res = spec.get("final_resolution") or DEFAULT_FINAL_RESOLUTION
            print(f"re-evaluating the front ({len(res.X)} designs) at {final_res}", file=sys.stderr)
            final_rows = problem.details(res.X, final_res) if len(res.X) else []
    finally:
        problem.close()
    counts = {"hits": 0, "misses": int(res.evaluations)}
    out = (spec_optimize_result(res, problem, counts, spec, final_rows) if spec_job
           else optimize_result(res, problem, counts, spec))
    out["wall_s"] = float(res.wall_s)
    _emit(out, args.out)
    return 0


def cmd_sweep(args) -> int:
    """A sweep job (``POST /api/v1/jobs``, kind sweep) run here by the core's sweep in a process pool, a bar
    over the designs. Every design is evaluated (no mirror copies), so each row is the design's own
    evaluation, as in the job's result."""
    spec = _job(args, "sweep", n_a=args.n_a, n_alpha=args.n_alpha)
    _out_file(args.out)
    from rpsp.objectives.design_sweep import MAX_SWEEP_DESIGNS, sweep
    from rpsp_services.evaluation import evaluation_dict
    from rpsp_services.job_specs import base_design, hv_reference, job_bounds
    from rpsp_services.results import design_row, pareto_of

    n = spec["n_a"] * spec["n_alpha"]
    if n > MAX_SWEEP_DESIGNS:  # RPSP_MAX_SWEEP_DESIGNS may allow more than the core's sweep does
        raise UsageError(LIMIT_OPTIONS["max_sweep_designs"], f"{n} designs exceed the core sweep's cap "
                                                             f"MAX_SWEEP_DESIGNS = {MAX_SWEEP_DESIGNS}")
    base, b = base_design(spec), job_bounds(spec)
    with _bar(n, "sweep", "design") as bar:
        res = sweep(spec["n_a"], spec["n_alpha"], spec["resolution"], preset=base["preset"],
                    params=base["params"] or None, bounds=(b["a"], b["alpha"]),
                    processes=min(args.processes or os.cpu_count() or 1, n),
                    progress=lambda fraction: bar.update(round(fraction * n) - bar.n))
    rows = [design_row({**evaluation_dict(ev), "a": float(res.a[k // spec["n_alpha"]]),
                        "alpha": float(res.alpha[k % spec["n_alpha"]])}) for k, ev in enumerate(res.evaluations)]
    pareto, hv, ref = pareto_of(rows, hv_reference(spec))
    _emit({"kind": "sweep", "n_a": spec["n_a"], "n_alpha": spec["n_alpha"], "resolution": spec["resolution"],
           "pareto": pareto, "hypervolume": hv, "hv_ref": ref, "evaluations": len(rows), "grid": rows}, args.out)
    return 0


def cmd_result(args) -> int:
    """A finished job's result from a running API, its rows read page by page (GET /jobs/{id}/rows): the
    summary as JSON, or the rows as CSV / JSON lines, written as they arrive (a 40,000-design sweep is never
    held whole)."""
    import csv

    from rpsp_explorer.client import ApiClient, ApiError

    _out_file(args.out)
    api = ApiClient(args.api_url)
    try:
        summary = api.job_result(args.job_id)
        fh = open(args.out, "w", newline="") if args.out else sys.stdout
        try:
            if args.format == "summary":
                fh.write(json.dumps(summary, indent=2, allow_nan=False) + "\n")
            else:
                n, writer = 0, None
                for rows in api.job_rows(args.job_id, page=args.page):
                    for r in rows:
                        if args.format == "jsonl":
                            fh.write(json.dumps(r, allow_nan=False) + "\n")
                            continue
                        if writer is None:
                            writer = csv.DictWriter(fh, fieldnames=list(r), extrasaction="ignore")
                            writer.writeheader()
                        writer.writerow({k: "" if v is None else json.dumps(v) if isinstance(v, (list, dict)) else v
                                         for k, v in r.items()})
                    n += len(rows)
                print(f"{n} rows of job {args.job_id}", file=sys.stderr)
        finally:
            if args.out:
                fh.close()
    except ApiError as exc:
        raise UsageError("job_id", str(exc)) from None
    finally:
        api.close()
    if args.out:
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def cmd_openapi(args) -> int:
    print(openapi_json())
    return 0


def openapi_json() -> str:
    from rpsp_api.main import create_app
    from rpsp_services import Settings

    settings = Settings().model_copy(update={"redis_url": None, "api_token": None, "cors_origins": ""})
    app = create_app(settings)
    try:
        return json.dumps(app.openapi(), indent=2, sort_keys=False)
    finally:
        app.state.services.close()


def cmd_reproduce(args) -> int:
    """The reproduction report; prints ``DIR/index.html`` when done. The bar counts the report's stages."""
    out = args.out
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError("--out", f"{out!r} is a file, expected a directory")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as exc:
        raise UsageError("--out", f"cannot create {out!r} ({exc.strerror or exc})") from None
    if not os.access(out, os.W_OK):
        raise UsageError("--out", f"directory {out!r} is not writable")
    from rpsp.report import STAGES, reproduce

    ends, acc = [], 0.0
    for _, share in STAGES:
        acc += share
        ends.append(acc)
    bar = _bar(len(STAGES), "reproduce", "stage",
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} stages [{elapsed}{postfix}]")

    def progress(fraction, message=""):
        if message:
            bar.set_postfix_str(str(message)[:40], refresh=False)
        bar.update(sum(1 for e in ends if float(fraction) >= e - 1e-9) - bar.n)

    try:
        result = reproduce(out, args.quick, progress)
    finally:
        bar.close()
    n_fig = len(result.get("figures", {}))
    print(f"report: {result['index']}  (with summary.md, results.json and {n_fig} figures)")
    return 0


# ---- parser ----------------------------------------------------------------------------------------
def _design_args(p) -> None:
    p.add_argument("--preset", default="default", help="parameter preset: default | paper")
    p.add_argument("--params", type=_params, default=None,
                   help='JSON object of parameter overrides, e.g. \'{"kci_min": 0.1}\'')


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="rpsp", description="4RPSP+PS design explorer: API, worker and tools. Bad input exits "
                                          "with code 2 and one line on stderr; the limits are the API's "
                                          "(RPSP_MAX_* environment variables).")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("serve", help="serve the REST API (and the explorer)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=_port, default=8000)
    p.add_argument("--explorer-port", type=_port, default=8080)
    p.add_argument("--explorer-host", default=None, help="explorer bind address (default: --host)")
    p.add_argument("--no-explorer", action="store_true", help="do not start the viser explorer")
    p.add_argument("--workers", type=_positive, default=1, help="uvicorn worker processes (Redis mode)")
    p.add_argument("--log-level", default="info", type=str.lower,
                   help="critical | error | warning | info | debug | trace")
    p.set_defaults(fn=cmd_serve)

    p = sub.add_parser("worker", help="run a Celery worker (needs REDIS_URL)")
    p.add_argument("--concurrency", type=_positive, default=max(1, os.cpu_count() or 1))
    p.add_argument("--loglevel", default="info", help="debug | info | warning | error | critical")
    p.add_argument("--pool", default="prefork", choices=["prefork", "solo", "threads"])
    p.add_argument("--hostname", default=None, help="worker node name (celery -n)")
    p.set_defaults(fn=cmd_worker)

    p = sub.add_parser("explorer", help="run the viser explorer against an API")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=_port, default=8080)
    p.add_argument("--api-url", type=_api_url, default="http://127.0.0.1:8000")
    p.set_defaults(fn=cmd_explorer)

    p = sub.add_parser("evaluate", help="one design's objectives (calls the core, no server)")
    p.add_argument("--a", type=float, required=True, help="base radius a (m)")
    p.add_argument("--alpha", type=float, required=True, help="P-joint half-angle alpha (rad)")
    p.add_argument("--resolution", type=_resolution, default="standard", help=RESOLUTION_HELP)
    p.add_argument("--json", action="store_true", help="print JSON")
    _design_args(p)
    p.set_defaults(fn=cmd_evaluate)

    p = sub.add_parser("check", help="one design against a spec: envelope, duty-cycle sizing, limits (calls the "
                                     "core, no server)")
    p.add_argument("--a", type=float, required=True, help="base radius a (m)")
    p.add_argument("--alpha", type=float, required=True, help="P-joint half-angle alpha (rad)")
    p.add_argument("--spec", required=True, help="JSON file: {envelope, duty_cycles, limits} (docs/specs.md)")
    p.add_argument("--json", action="store_true", help="print JSON (POST /api/v1/designs/check's answer)")
    _design_args(p)
    p.set_defaults(fn=cmd_check)

    p = sub.add_parser("optimize", help="a Pareto front by MOGEO, MOPSO, NSGA-II or NSGA-III, over (a, alpha) or N "
                                           "variables with a spec (progress on stderr)")
    p.add_argument("--algorithm", default="mogeo", help="mogeo | mopso | nsga2 | nsga3")
    p.add_argument("--population", type=int, default=20, help="at least 4 (at most RPSP_MAX_POPULATION)")
    p.add_argument("--iterations", type=int, default=20, help="at least 1 (at most RPSP_MAX_ITERATIONS)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resolution", type=_resolution, default="coarse", help=RESOLUTION_HELP)
    p.add_argument("--a-bounds", type=float, nargs=2, metavar=("LO", "HI"), help="bounds of a (m)")
    p.add_argument("--alpha-bounds", type=float, nargs=2, metavar=("LO", "HI"), help="bounds of alpha (rad)")
    p.add_argument("--processes", type=int, default=None, help="evaluate each population in N processes")
    p.add_argument("--variable", action="append", metavar="NAME=LO:HI",
                   help="an N-variable job's design variable and bounds (repeatable; e.g. a=0.4:1.0, "
                        "alpha=0.2:1.4, s_max=2.0:2.6; names in docs/optimisers.md)")
    p.add_argument("--objectives", default=None, help="comma-separated objective names (e.g. "
                   "inv_volume,gamma_pt,force_peak; docs/optimisers.md)")
    p.add_argument("--spec", default=None, help="JSON file: a specification {envelope, duty_cycles, limits}")
    p.add_argument("--final-resolution", type=_resolution, default=None,
                   help="re-evaluate the front at this resolution (N-variable jobs; default standard)")
    p.add_argument("--job", default=None, help="JSON file with the job's N-variable fields (variables, "
                   "objectives, spec, final_resolution, hv_ref) as POST /api/v1/jobs takes them")
    p.add_argument("--out", default=None, help="write the JSON result here (default stdout)")
    _design_args(p)
    p.set_defaults(fn=cmd_optimize)

    p = sub.add_parser("sweep", help="evaluate a grid of designs and its exact Pareto front (progress on stderr)")
    p.add_argument("--n-a", type=int, required=True, help="values of a (n_a x n_alpha at most "
                                                          "RPSP_MAX_SWEEP_DESIGNS)")
    p.add_argument("--n-alpha", type=int, required=True, help="values of alpha")
    p.add_argument("--resolution", type=_resolution, default="coarse", help=RESOLUTION_HELP)
    p.add_argument("--processes", type=int, default=None, help="worker processes (default: one per CPU)")
    p.add_argument("--out", default=None, help="write the JSON result here (default stdout)")
    _design_args(p)
    p.set_defaults(fn=cmd_sweep)

    p = sub.add_parser("result", help="a finished job's result from a running API, rows read page by page")
    p.add_argument("job_id", help="the job's id (POST /api/v1/jobs answered it)")
    p.add_argument("--api-url", type=_api_url, default="http://127.0.0.1:8000")
    p.add_argument("--format", default="csv", choices=["csv", "jsonl", "summary"],
                   help="csv / jsonl: the rows (a sweep's grid, a batch's results); summary: the front, "
                        "hypervolume and counts as JSON")
    p.add_argument("--page", type=_positive, default=1000, help="rows per request (at most 10000)")
    p.add_argument("--out", default=None, help="write here (default stdout)")
    p.set_defaults(fn=cmd_result)

    p = sub.add_parser("openapi", help="print the OpenAPI document")
    p.set_defaults(fn=cmd_openapi)

    p = sub.add_parser("reproduce", help="reproduce the report's figures and tables")
    p.add_argument("--out", required=True, help="output directory (index.html is written there)")
    p.add_argument("--quick", action="store_true", help="coarse grids, short runs")
    p.set_defaults(fn=cmd_reproduce)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except UsageError as exc:
        print(f"rpsp {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rpsp {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `rpsp evaluate ... | head`: the reader left; no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
