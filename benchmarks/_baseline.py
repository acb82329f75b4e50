"""Before/after in one run: a benchmark's measuring code run against another commit's core.

``worktree(ref)`` checks the commit out once into a detached git worktree in the temporary directory;
``measure_in(tree, script, args)`` runs ``script --json`` (this tree's measuring code) with that tree's
packages first on PYTHONPATH and returns its JSON. The benchmarks alternate the two trees round by round
and keep each figure's best, so that both see the same machine load; the ratio is the figure to quote.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("backend", "worker", "frontend")


def worktree(ref: str) -> tuple[str, Path]:
    """(commit sha, path) of a detached worktree of ``ref`` (created on first use, then reused)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{ref}^{{commit}}"], check=True,
                         capture_output=True, text=True).stdout.strip()
    path = Path(tempfile.gettempdir()) / f"rpsp_baseline_{sha[:12]}"
    if not (path / "backend" / "rpsp").is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), sha], check=True,
                       capture_output=True, text=True)
    return sha, path


def measure_in(tree: Path, script: Path, args: list[str]) -> dict:
    """``script --json *args`` with ``tree``'s packages first on the path (this process's CPU affinity and
    environment otherwise); its last stdout line parsed as JSON."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(tree / d) for d in PACKAGE_DIRS)
    run = subprocess.run([sys.executable, str(script), "--json", *args], env=env, capture_output=True, text=True,
                         check=False)
    if run.returncode != 0:
        raise RuntimeError(f"{script.name} in {tree} failed:\n{run.stderr[-3000:]}")
    out = json.loads(run.stdout.strip().splitlines()[-1])
    import_path = out.get("rpsp_path", "")
    if not import_path.startswith(str(tree)):
        raise RuntimeError(f"{script.name} imported rpsp from {import_path}, not from {tree}")
    return out


def alternate(script: Path, args: list[str], ref: str, rounds: int, after_ref: str | None = None
              ) -> tuple[str, str, list[dict], list[dict]]:
    """(baseline sha, "after" label, baseline results, "after" results): ``rounds`` alternating runs of
    each tree; "after" is this working tree, or the commit ``after_ref`` (e.g. HEAD, to leave out other
    uncommitted work in the tree)."""
    sha, old = worktree(ref)
    if after_ref is None:
        label, new = "this working tree", ROOT
    else:
        sha2, new = worktree(after_ref)
        label = f"commit {sha2[:10]}"
    before, after = [], []
    for _ in range(rounds):
        before.append(measure_in(old, script, args))
        after.append(measure_in(new, script, args))
    return sha, label, before, after
