"""Downloads of what the explorer shows, as CSV and JSON bytes, and sending them to one browser.

Generic: :func:`csv_bytes` writes rows (dicts) as CSV, nested values flattened (:func:`flatten`: ``{"h":
[1, 2]}`` → columns ``h.1``, ``h.2``; ``{"x": {"y": 1}}`` → ``x.y``); :func:`json_bytes` writes any JSON
value (NaN and ±inf as null). :func:`send` hands the bytes to the browser through viser's
``client.send_file_download``. The explorer's own exports: :func:`front_export` (the shown front) and
:func:`design_export` (the selected design's evaluation and, when it was checked, its sizing against a
spec: one row per duty cycle).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from typing import Any, Iterable, Sequence

import numpy as np


def _plain(v: Any) -> Any:
    """A JSON-ready value: numpy scalars and arrays as Python numbers and lists, NaN/±inf as None."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def flatten(row: dict, prefix: str = "") -> dict:
    """One level of columns from a nested row: dicts by ``parent.child``, lists by ``name.1``, ``name.2``…
    (1-based: the legs are numbered 1-4)."""
    out: dict = {}
    for k, v in row.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, (list, tuple, np.ndarray)):
            for i, x in enumerate(v, 1):
                if isinstance(x, (dict, list, tuple, np.ndarray)):
                    out.update(flatten({str(i): x}, key + "."))
                else:
                    out[f"{key}.{i}"] = x
        else:
            out[key] = v
    return out


def csv_bytes(rows: Iterable[dict], columns: Sequence[str] | None = None) -> bytes:
    """Rows as UTF-8 CSV with a header line: ``columns`` (default: every flattened key, in order of first
    appearance). Missing values, None and non-finite numbers are empty cells; floats keep 17 significant
    digits (``repr``), so the file reads back to the same numbers."""
    flat = [flatten(_plain(r)) for r in rows]
    if columns is None:
        seen: dict[str, None] = {}
        for r in flat:
            seen.update(dict.fromkeys(r))
        columns = list(seen)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in flat:
        w.writerow(["" if r.get(c) is None else repr(r[c]) if isinstance(r[c], float) else r[c]
                    for c in columns])
    return buf.getvalue().encode("utf-8")


def json_bytes(obj: Any) -> bytes:
    """``obj`` as indented UTF-8 JSON (numpy values converted, NaN and ±inf as null)."""
    return (json.dumps(_plain(obj), indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def file_stem(*parts: Any) -> str:
    """A safe file name stem from its parts: ``front_optimize-mogeo_1a2b3c4d``."""
    s = "_".join(str(p) for p in parts if p not in (None, ""))
    return re.sub(r"[^A-Za-z0-9._-]+", "-", s).strip("-_.") or "export"


def send(client, filename: str, data: bytes) -> None:
    """Offer ``data`` to the browser as a download named ``filename`` (MIME type from its extension)."""
    client.send_file_download(filename, data, save_immediately=True)


#: The columns of a front's CSV first (then any other key its rows carry).
FRONT_COLUMNS = ("a", "alpha", "inv_volume", "volume", "gamma_pt")


def front_export(front: list[dict], job: dict | None, title: str | None, fmt: str) -> tuple[str, bytes]:
    """(file name, bytes) of the shown front: CSV (one row per design) or JSON ``{"job", "title", "points"}``."""
    if not front:
        raise ValueError("no front is shown: nothing to download")
    job = job or {}
    stem = file_stem("front", job.get("kind"), job.get("algorithm"), (job.get("id") or "")[:8])
    if fmt == "csv":
        keys = list(dict.fromkeys(k for p in front for k in flatten(_plain(p))))
        cols = [c for c in FRONT_COLUMNS if c in keys] + [k for k in keys if k not in FRONT_COLUMNS]
        return f"{stem}.csv", csv_bytes(front, cols)
    if fmt == "json":
        return f"{stem}.json", json_bytes({"job": job.get("id"), "kind": job.get("kind"),
                                          "algorithm": job.get("algorithm"), "title": title, "points": front})
    raise ValueError(f"format: {fmt!r} is not csv or json")


def design_export(design: dict, evaluation: dict | None, check: dict | None, fmt: str) -> tuple[str, bytes]:
    """(file name, bytes) of a design's numbers: its evaluation (``POST /designs/evaluate``) and, when given,
    its check against a spec (``POST /designs/check``: verdict, envelope and the sizing per duty cycle and
    per leg). CSV: one row per duty cycle (the design, the evaluation and the verdict repeated on each), or one
    row without a check. JSON: ``{"design", "evaluation", "check"}`` as the API answered."""
    if evaluation is None and check is None:
        raise ValueError("the design is not evaluated yet: nothing to download")
    stem = file_stem("design", f"a{design.get('a'):.4g}", f"alpha{design.get('alpha'):.4g}")
    if fmt == "json":
        return f"{stem}.json", json_bytes({"design": design, "evaluation": evaluation,
                                          "check": check.get("result") if check else None,
                                          "spec": check.get("spec") if check else None})
    if fmt != "csv":
        raise ValueError(f"format: {fmt!r} is not csv or json")
    base = {"a": design.get("a"), "alpha": design.get("alpha")}
    if evaluation:
        base.update({f"evaluate.{k}": v for k, v in flatten(_plain(evaluation)).items()})
    res = (check or {}).get("result")
    if not res:
        return f"{stem}.csv", csv_bytes([base])
    verdict = {f"check.{k}": v for k, v in flatten(_plain({k: v for k, v in res.items()
                                                          if k != "duty_cycles"})).items()}
    cycles = res.get("duty_cycles") or [{}]
    rows = [dict(base, **verdict, **{f"cycle.{k}": v for k, v in flatten(_plain(c)).items()}) for c in cycles]
    return f"{stem}.csv", csv_bytes(rows)


def map_export(grid, fmt: str) -> tuple[str, bytes]:
    """(file name, bytes) of a design map's grid (:class:`~rpsp_explorer.design_map.MapGrid`): CSV with one
    row per cell (its indices i, j, its x and y values, then the API's row), or JSON ``{"x", "y", "xs",
    "ys", "resolution", "job", "rows"}`` with ``rows[i][j]`` the API's row of cell (xs[i], ys[j])."""
    if grid is None:
        raise ValueError("no design map is shown: nothing to download")
    stem = file_stem("map", grid.x, grid.y, f"{len(grid.xs)}x{len(grid.ys)}", grid.resolution, grid.job_id[:8])
    if fmt == "json":
        return f"{stem}.json", json_bytes({"x": grid.x, "y": grid.y, "xs": grid.xs, "ys": grid.ys,
                                          "resolution": grid.resolution, "job": grid.job_id, "rows": grid.rows})
    if fmt != "csv":
        raise ValueError(f"format: {fmt!r} is not csv or json")
    rows = [{"i": i, "j": j, grid.x: float(grid.xs[i]), grid.y: float(grid.ys[j]),
             **{k: v for k, v in (grid.rows[i][j] or {}).items() if k not in (grid.x, grid.y)}}
            for i in range(len(grid.xs)) for j in range(len(grid.ys))]
    return f"{stem}.csv", csv_bytes(rows)
