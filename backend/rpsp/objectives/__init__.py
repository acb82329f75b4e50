"""Design objectives of the 4RPSP+PS: workspace volume V_T and global power transmission index Γ_pt.

See docs/objectives.md for the definitions, the lattice and the resolution presets.
"""

from .evaluate import (CONVENTIONS, OBJECTIVES_VERSION, SLICE_N_PHI_MAX, SLICE_N_PHI_MIN, VOLUME_MODES,
                       DesignEvaluation, design_cache_key, evaluate_design, lambda_pt, lambda_slice,
                       orientation_slice, power_maximum, slice_cache_key)
from .power import PowerMaximum, maximise_power, stationarity_residual
from .resolution import (MAX_GRID_POINTS, MAX_N_H, MAX_N_PHI, REFINEMENT, RESOLUTIONS, TOLERANCES, Resolution,
                         resolve_resolution)
from .workspace import Lattice, SliceSet, Workspace, feasible_set, feasible_slice
from .design_sweep import SweepResult, sweep

__all__ = [
    "CONVENTIONS", "VOLUME_MODES", "OBJECTIVES_VERSION", "DesignEvaluation", "design_cache_key",
    "evaluate_design", "lambda_pt", "power_maximum", "lambda_slice", "orientation_slice", "slice_cache_key", "SLICE_N_PHI_MIN",
    "SLICE_N_PHI_MAX", "PowerMaximum", "maximise_power",
    "stationarity_residual", "RESOLUTIONS", "TOLERANCES", "REFINEMENT", "Resolution", "resolve_resolution",
    "MAX_N_H", "MAX_N_PHI",
    "MAX_GRID_POINTS", "Lattice", "Workspace", "feasible_set",
    "SliceSet", "feasible_slice", "sweep", "SweepResult",
]

