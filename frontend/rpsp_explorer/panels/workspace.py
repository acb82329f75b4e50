"""The Workspace tab: "Compute slice" draws the feasible orientations (φx, φy, φz) at one heave from ``POST
/designs/workspace`` as the scene's point cloud coloured by λ_pt; "Evaluate design (V_T, Γ_pt)" re-evaluates
the selected design."""

from __future__ import annotations

import numpy as np

from .common import Panel


class WorkspacePanel(Panel):
    """The slice's heave and grid, and what the last slice showed."""

    def build(self) -> None:
        g = self.gui
        self.num_ws_h = g.add_number("Slice at h (m)", 1.95, min=0.5, max=3.5, step=0.01)
        # the endpoint takes 4 to 96 cells per angle (at most the API's max_n_phi)
        self.num_ws_n = g.add_number("Grid per angle", 9, min=4, max=21, step=1)
        g.add_button("Compute slice").on_click(lambda _: self.run(self.compute_slice))
        g.add_button("Evaluate design (V_T, Γ_pt)").on_click(
            lambda _: self.run(self.session.panels.design.evaluate_selected, True))
        self.md_ws = g.add_markdown("The cloud beside the machine shows feasible (φx, φy, φz) at the chosen h.")

    def compute_slice(self) -> None:
        h, n = float(self.num_ws_h.value), int(self.num_ws_n.value)
        zc = float(self.session.panels.pose.sl_pz.value)  # the cloud is drawn centred on the pose's φz
        sl = self.api.workspace_slice(self.state.design(), h, n)
        pts = np.asarray(sl["points"], float).reshape(-1, 3)
        lam = np.asarray([np.nan if v is None else v for v in sl.get("lambda_pt") or [0.0] * len(pts)], float)
        lo = np.nanmin(lam) if np.isfinite(lam).any() else 0.0
        span = np.nanmax(lam) - lo if np.isfinite(lam).any() else 0.0
        val = (lam - lo) / span if span > 0 else np.zeros(len(lam))
        dphi = float(sl.get("dphi") or 0.0)
        zr = sl.get("phi_z_range")
        if zr:
            where = (f"{int(sl.get('n_grid') or 0)} grid poses (φx, φy ∈ ±{dphi * int(sl.get('n_phi', n)) / 2:.3f} "
                     f"rad, φz over its whole feasible range {zr[0]:.3f} … {zr[1]:.3f} rad, Δφ = {dphi:.3f} rad")
        else:
            where = f"{int(sl.get('n_evaluated') or 0)} probed grid poses (Δφ = {dphi:.3f} rad"
        cached = " (cached)" if sl.get("cached") else ""
        note = (f"{len(pts)} feasible of {where}), orientation volume "
                f"{float(sl.get('volume_rad3') or 0.0):.4g} rad³, from POST /designs/workspace{cached}; "
                "coloured by λ_pt (blue low → red high)")
        with self.client.atomic():
            self.session.cloud.set_points(pts - [0.0, 0.0, zc], np.nan_to_num(val),
                                          f"feasible orientations at h = {h:.3f} m (φz − {zc:.3f})")
        base = self.session.panels.design.md_design.content
        self.md_ws.content = f"**Slice at h = {h:.3f} m**: {note}\n\n{base}"
