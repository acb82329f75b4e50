"""Grid resolutions for the workspace integrals (V_T, Γ_pt)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

#: Caps on a resolution: grid points along h, along each angle, and the nominal 4-D grid n_h·n_phi³.
MAX_N_H = 64
MAX_N_PHI = 96
MAX_GRID_POINTS = 30_000_000
MIN_N = 2


@dataclass(frozen=True)
class Resolution:
    """Grid points along h (over the nominal heave range) and along each Euler angle (over 2·gamma_max).

    The lattice spacing is Δh = (s_max − s_min·cos γ_max)/n_h and Δφ = 2γ_max/n_phi for all three angles;
    φz uses the same spacing over whatever range the feasible set needs (found and checked per design).
    """

    n_h: int
    n_phi: int

    def to_dict(self) -> dict[str, int]:
        return {"n_h": self.n_h, "n_phi": self.n_phi}


#: Presets chosen from the convergence study (benchmarks/convergence_table.py, docs/objectives.md; reference:
#: the mean of the 48×64, 48×72 and 56×80 grids): ``standard`` is within 0.93 % of it in V_T and Γ_pt for
#: every Table I design (1.40 % over 29 designs with ten random ones), ``fine`` within 0.35 % (0.62 %). 24×32
#: was the first ``standard``: it aliases with the thin high-λ_pt fins of (0.5, π/4) (Γ_pt −2.63 %) and
#: missed 2 % on a random design (2.37 %).
RESOLUTIONS: dict[str, Resolution] = {
    "coarse": Resolution(12, 16),
    "standard": Resolution(24, 36),
    "fine": Resolution(40, 56),
}


#: What a named resolution promises: the estimated relative error of V_T and of Γ_pt at two standard deviations
#: (2·volume_error/V_T, 2·gamma_pt_error/Γ_pt) at most this. A preset whose own grid misses it refines along
#: its ladder (REFINEMENT) and reports ``tolerance_met=False`` with the reached errors when even the ladder's
#: last grid (its cost cap) misses it. Explicit ``{"n_h", "n_phi"}`` grids are never refined.
TOLERANCES: dict[str, float] = {"coarse": 0.03, "standard": 0.01, "fine": 0.003}
#: Grids a preset may refine to, in order; the last is its cost cap (about 8×, 4× and 3× the preset's own
#: cost for typical designs: cells grow as n_h·n_phi³, boundary work as n_h·n_phi²).
REFINEMENT: dict[str, tuple[Resolution, ...]] = {
    "coarse": (Resolution(16, 24), Resolution(24, 36)),
    "standard": (Resolution(32, 48), Resolution(40, 56)),
    "fine": (Resolution(48, 72), Resolution(56, 80)),
}


def _int(name: str, v: Any, hi: int) -> int:
    if isinstance(v, bool):
        raise ValueError(f"resolution.{name}: must be an integer, got {v!r}")
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"resolution.{name}: must be an integer, got {v!r}") from None
    if not math.isfinite(f) or f != int(f):
        raise ValueError(f"resolution.{name}: must be an integer, got {v!r}")
    i = int(f)
    if not (MIN_N <= i <= hi):
        raise ValueError(f"resolution.{name}: must be in [{MIN_N}, {hi}], got {i}")
    return i


def resolve_resolution(r: str | Resolution | Mapping[str, Any]) -> Resolution:
    """A :class:`Resolution` from a preset name, a ``{"n_h": .., "n_phi": ..}`` dict or a Resolution.

    Caps: n_h ≤ MAX_N_H (64), n_phi ≤ MAX_N_PHI (96), n_h·n_phi³ ≤ MAX_GRID_POINTS (3e7); beyond them, or
    for an unknown name, ``ValueError`` naming the limit.
    """
    if isinstance(r, str):
        if r not in RESOLUTIONS:
            raise ValueError(f"resolution: unknown preset {r!r}; choose one of {sorted(RESOLUTIONS)} "
                             f"or give {{'n_h': int, 'n_phi': int}}")
        return RESOLUTIONS[r]
    if isinstance(r, Resolution):
        d = r.to_dict()
    elif isinstance(r, Mapping):
        unknown = sorted(set(r) - {"n_h", "n_phi"})
        if unknown or "n_h" not in r or "n_phi" not in r:
            raise ValueError(f"resolution: a dict needs exactly the keys 'n_h' and 'n_phi', got {sorted(r)}")
        d = dict(r)
    else:
        raise ValueError(f"resolution: must be a preset name, a dict or a Resolution, got {type(r).__name__}")
    n_h = _int("n_h", d["n_h"], MAX_N_H)
    n_phi = _int("n_phi", d["n_phi"], MAX_N_PHI)
    if n_h * n_phi ** 3 > MAX_GRID_POINTS:
        raise ValueError(f"resolution: n_h·n_phi³ = {n_h * n_phi ** 3} exceeds the cap MAX_GRID_POINTS = "
                         f"{MAX_GRID_POINTS}")
    return Resolution(n_h, n_phi)
