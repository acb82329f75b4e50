"""A job result's rows (a sweep's ``grid``, an evaluate_batch's ``results``) stored in pages beside a small
summary, so that a 40,000-design result is never one giant value: the job stores write pages, the API pages
or streams them (bounded memory), clients read them page by page.

A stored result is ``(summary, pages)``: the summary is the result without its row list, plus
``rows = {"key": "grid" | "results", "total": n, "page_size": PAGE_ROWS}``; each page is the JSON text of
up to ``PAGE_ROWS`` consecutive rows. Results without a row list (optimize) have no pages and no ``rows``.
"""

from __future__ import annotations

import json
from typing import Any, Callable, Iterable, Iterator

#: Rows per stored page (a page of coarse sweep rows is ~0.3 MB of JSON).
PAGE_ROWS = 1000
#: The row lists a result may carry.
ROW_KEYS = ("grid", "results")
#: Most rows one request of ``GET /jobs/{id}/rows`` returns.
MAX_PAGE_LIMIT = 10_000


def _dumps(x: Any) -> str:
    return json.dumps(x, allow_nan=False, separators=(",", ":"))


def split(result: dict) -> tuple[dict, list[str]]:
    """(summary, pages of JSON text) of a result; the summary says where the rows went."""
    key = next((k for k in ROW_KEYS if isinstance(result.get(k), list)), None)
    if key is None:
        return dict(result), []
    rows = result[key]
    summary = {k: v for k, v in result.items() if k != key}
    summary["rows"] = {"key": key, "total": len(rows), "page_size": PAGE_ROWS}
    return summary, [_dumps(rows[i:i + PAGE_ROWS]) for i in range(0, len(rows), PAGE_ROWS)]


def meta(summary: dict) -> dict | None:
    """The summary's ``rows`` record (key, total, page_size), or None for a result without paged rows (an
    optimize result, or one stored whole before results were paged, whatever its own fields are)."""
    m = summary.get("rows")
    return m if isinstance(m, dict) and m.get("key") in ROW_KEYS and "total" in m and "page_size" in m else None


def join(summary: dict, pages: Iterable[str | bytes]) -> dict:
    """The whole result again (today's shape: the rows under their key; ``rows`` kept as the summary says)."""
    meta_ = meta(summary)
    if meta_ is None:
        return dict(summary)
    out = dict(summary)
    out[meta_["key"]] = [r for p in pages for r in json.loads(p)]
    return out


def page_span(meta: dict, offset: int, limit: int) -> range:
    """Indices of the stored pages that hold rows [offset, offset + limit)."""
    size = int(meta["page_size"])
    end = min(int(meta["total"]), offset + limit)
    if end <= offset:
        return range(0)
    return range(offset // size, (end - 1) // size + 1)


def rows_window(meta: dict, offset: int, limit: int, page: Callable[[int], list]) -> list:
    """Rows [offset, offset + limit) read through ``page(index) -> rows`` (only the pages needed)."""
    size = int(meta["page_size"])
    out: list = []
    for i in page_span(meta, offset, limit):
        rows = page(i)
        lo = max(0, offset - i * size)
        hi = min(len(rows), offset + limit - i * size)
        out.extend(rows[lo:hi])
    return out


def stream_json(head: dict, key: str, pages: Iterator[bytes]) -> Iterator[bytes]:
    """The JSON text of ``{**head, key: [rows...]}`` as chunks: ``pages`` yields each page's rows already
    encoded as a JSON array; no more than one page is held at a time."""
    body = _dumps({k: v for k, v in head.items() if k != key})
    yield (body[:-1] + ("," if len(body) > 2 else "") + json.dumps(key) + ":[").encode()
    first = True
    for p in pages:
        inner = p.strip()[1:-1].strip()
        if not inner:
            continue
        yield (b"" if first else b",") + inner
        first = False
    yield b"]}"
