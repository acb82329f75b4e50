"""The Jobs tab: an optimise (mogeo, mopso, nsga2) or sweep job's settings, "Run job" (``POST /jobs``),
"Cancel job" (``DELETE /jobs/{id}``) and a progress bar fed by polling ``GET /jobs/{id}``; the front of a
job that succeeds is shown."""

from __future__ import annotations

import math
from typing import Any

from .common import OneJobPanel


class JobsPanel(OneJobPanel):
    """At most one running job per page (``job_id``), polled on the session's timer."""

    def build(self) -> None:
        g = self.gui
        self.dd_algo = g.add_dropdown("Algorithm", ["mogeo", "mopso", "nsga2", "sweep"], initial_value="mogeo")
        self.num_pop = g.add_number("Population", 8, min=2, max=500, step=1)
        self.num_iter = g.add_number("Iterations", 3, min=0, max=1000, step=1)
        self.num_seed = g.add_number("Seed", 0, min=0, step=1)
        self.num_na = g.add_number("Sweep n_a", 5, min=1, max=200, step=1)
        self.num_nalpha = g.add_number("Sweep n_α", 5, min=1, max=200, step=1)
        self.num_a_lo = g.add_number("a from (m)", 0.45, min=0.45, max=1.5, step=0.01)
        self.num_a_hi = g.add_number("a to (m)", 1.5, min=0.45, max=1.5, step=0.01)
        self.num_al_lo = g.add_number("α from (rad)", 0.0, min=0.0, max=1.5708, step=0.01)
        self.num_al_hi = g.add_number("α to (rad)", 1.5708, min=0.0, max=1.5708, step=0.01)
        self.dd_job_res = g.add_dropdown("Resolution", ["coarse", "standard", "fine", "custom"],
                                         initial_value="coarse")
        self.num_nh = g.add_number("custom n_h", 6, min=2, max=64, step=1)
        self.num_nphi = g.add_number("custom n_φ", 6, min=2, max=64, step=1)
        self.dd_job_preset = g.add_dropdown("Job preset", ["default", "paper"], initial_value="default")
        self.num_job_kci = g.add_number("Job KCI threshold", 0.05, min=0.0, max=1.0, step=0.01)
        self.btn_run = g.add_button("Run job", color="green")
        self.btn_run.on_click(lambda _: self.run(self.run_job))
        self.btn_cancel = g.add_button("Cancel job", color="red", disabled=True)
        self.btn_cancel.on_click(lambda _: self.run(self.cancel_job))
        self.progress = g.add_progress_bar(0.0, animated=False)
        self.md_job = g.add_markdown("No job started from this page.")
        self.dd_algo.on_update(lambda _: self.show_relevant_inputs())
        self.dd_job_res.on_update(lambda _: self.show_relevant_inputs())
        self.show_relevant_inputs()

    def show_relevant_inputs(self) -> None:
        """Only the inputs the chosen job uses are shown: population, iterations and seed for an optimiser,
        n_a × n_α for a sweep, n_h × n_φ for a custom resolution."""
        sweep = self.dd_algo.value == "sweep"
        for h in (self.num_pop, self.num_iter, self.num_seed):
            h.visible = not sweep
        for h in (self.num_na, self.num_nalpha):
            h.visible = sweep
        for h in (self.num_nh, self.num_nphi):
            h.visible = self.dd_job_res.value == "custom"

    def job_spec(self) -> dict:
        """The ``POST /jobs`` body from the panel's inputs."""
        res: Any = self.dd_job_res.value
        if res == "custom":
            res = {"n_h": int(self.num_nh.value), "n_phi": int(self.num_nphi.value)}
        spec: dict[str, Any] = {"resolution": res, "preset": self.dd_job_preset.value,
                                "params": {"kci_min": float(self.num_job_kci.value)},
                                "bounds": {"a": [float(self.num_a_lo.value), float(self.num_a_hi.value)],
                                           "alpha": [float(self.num_al_lo.value),
                                                     min(float(self.num_al_hi.value), math.pi / 2)]}}
        if self.dd_algo.value == "sweep":
            spec.update(kind="sweep", n_a=int(self.num_na.value), n_alpha=int(self.num_nalpha.value))
        else:
            spec.update(kind="optimize", algorithm=self.dd_algo.value, population=int(self.num_pop.value),
                        iterations=int(self.num_iter.value), seed=int(self.num_seed.value))
        return spec

    def run_job(self) -> None:
        self.start(self.job_spec())

    def job_succeeded(self, job_id: str) -> None:
        self.session.panels.front.show_job(job_id)
