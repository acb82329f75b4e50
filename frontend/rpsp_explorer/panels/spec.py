"""The Spec tab: a specification (envelope, duty cycles, actuator limits; presets, editable fields and the
whole spec as JSON), ``POST /designs/check`` of the selected design against it (``meets_spec`` with its
reasons, the envelope's margin, the sizing per duty cycle and per leg), the envelope drawn as a box in the
workspace view, and N-variable jobs (variables and objectives as the API's design space lists them): their
front as clickable spheres of three objectives in the scene and as parallel coordinates, and a dropdown of
its designs. Selecting one sets every variable of the design, not only a and α.
"""

from __future__ import annotations

import json
import math
from typing import Any

from .. import plots, specdata
from ..front3 import EnvelopeBox, FrontPlot3Obj
from .common import NONE, OneJobPanel, fmt

AXES = ("h", "φx", "φy", "φz")
UNITS = ("m", "rad", "rad", "rad")
CUSTOM = "custom (edited)"


class SpecPanel(OneJobPanel):
    """The spec, its check of the selected design, and the N-variable job and front of this page."""

    poll_s = 0.5  # s between two polls of the running N-variable job
    busy = "an N-variable job from this page is still running; cancel it first"

    def build(self) -> None:
        g = self.gui
        self.space: specdata.DesignSpace | None = None
        self.last_check: dict | None = None  # {"design", "spec", "result"} of the last check
        # ---- the front shown ----
        self.front: list[dict] = []
        self.front_var: list[str] = []
        self.front_obj: list[str] = []
        self.front_job: str | None = None
        self.front_params: dict = {}
        self.front_preset = "default"
        self.front_spec: dict | None = None  # the spec of the front's job (None: no front or a job without one)
        self.selected_index: int | None = None
        self._design_labels: list[str] = []
        self._job_labels: dict[str, str] = {}
        self._pending_preset: specdata.Preset | None = None
        self.var_inputs: dict[str, tuple[Any, Any, Any]] = {}
        self.obj_inputs: dict[str, Any] = {}
        scene = self.client.scene
        self.front3 = FrontPlot3Obj(scene, self.on_pick)
        self.envelope_box = EnvelopeBox(scene)

        g.add_markdown("Pick or enter a **specification**, check the selected design against it "
                       "(`POST /designs/check`), or run an **N-variable job** for it.")
        self.dd_preset = g.add_dropdown("Spec preset", [*specdata.PRESETS, CUSTOM],
                                        initial_value=specdata.DEFAULT_PRESET,
                                        hint="A spec with its payload and suggested job variables/objectives.")
        self.dd_preset.on_update(self._on_preset)
        with g.add_folder("Envelope", expand_by_default=False):
            self.cb_env = g.add_checkbox("Envelope required", True)
            self.num_centre = [g.add_number(f"Envelope centre {ax} ({u})", 0.0, step=0.01)
                               for ax, u in zip(AXES, UNITS)]
            self.num_half = [g.add_number(f"Envelope half-width {ax} ({u})", 0.0, min=0.0, step=0.01)
                             for ax, u in zip(AXES, UNITS)]
            self.num_env_n = g.add_number("Envelope points per axis", 5, min=2, max=15, step=1)
        with g.add_folder("Actuator limits", expand_by_default=False):
            self.num_fmax = g.add_number("force_max (N)", 0.0, min=0.0, step=1.0, hint="0: not limited")
            self.num_vmax = g.add_number("speed_max (m/s)", 0.0, min=0.0, step=0.01, hint="0: not limited")
            self.num_pmax = g.add_number("power_max (W)", 0.0, min=0.0, step=1.0, hint="0: not limited")
        for h in (self.cb_env, *self.num_centre, *self.num_half, self.num_env_n, self.num_fmax, self.num_vmax,
                  self.num_pmax):
            h.on_update(self._on_field)
        self.txt_spec = g.add_text("Spec (JSON)", "{}", multiline=True,
                                   hint="envelope, duty_cycles, limits as POST /designs/check takes them "
                                        "(docs/specs.md); the fields above edit its envelope and limits")
        self.txt_spec.on_update(self._on_json)
        self.txt_params = g.add_text("Payload params (JSON)", "{}",
                                     hint="Parameter overrides of the design (the payload: m_sc, I_sc, d_sc, …); "
                                          "a selected N-variable design's own values win")
        self.btn_check = g.add_button("Check selected design", color="green")
        self.btn_check.on_click(lambda _: self.run(self.check))
        self.md_check = g.add_markdown("_Not checked yet._")
        self.md_sizing = g.add_markdown("")

        with g.add_folder("N-variable job", expand_by_default=True):
            self.dd_algo = g.add_dropdown("Spec job algorithm", ["nsga3", "sample sobol", "sample lhs"],
                                          initial_value="nsga3", hint="An optimiser, or a Sobol/LHS sample job")
            self.num_pop = g.add_number("Spec job population", 8, min=4, max=500, step=1)
            self.num_iter = g.add_number("Spec job iterations", 2, min=1, max=1000, step=1)
            self.num_samples = g.add_number("Spec job samples", 16, min=1, max=40000, step=1)
            self.num_seed = g.add_number("Spec job seed", 0, min=0, step=1)
            self.dd_res = g.add_dropdown("Spec job resolution", ["coarse", "standard", "fine"],
                                         initial_value="coarse", hint="The workspace grid of the search")
            self.dd_final = g.add_dropdown("Final resolution", ["standard", "coarse", "fine"],
                                           initial_value="standard",
                                           hint="The grid at which the final front is evaluated again")
            self.fold_vars = g.add_folder("Design variables", expand_by_default=True)
            self.fold_objs = g.add_folder("Objectives", expand_by_default=True)
            self.md_space = g.add_markdown("_loading the design space from the API…_")
            self.btn_run = g.add_button("Run spec job", color="green")
            self.btn_run.on_click(lambda _: self.run(self.run_job))
            self.btn_cancel = g.add_button("Cancel spec job", color="red", disabled=True)
            self.btn_cancel.on_click(lambda _: self.run(self.cancel_job))
            self.progress = g.add_progress_bar(0.0, animated=False)
            self.md_job = g.add_markdown("No N-variable job started from this page.")
        self.dd_algo.on_update(lambda _: self.show_relevant_inputs())
        with g.add_folder("N-variable front", expand_by_default=True):
            self.dd_job = g.add_dropdown("Spec front of job", [NONE],
                                         hint="Which N-variable job's front is shown (this explorer's jobs)")
            self.dd_job.on_update(self._on_job_dropdown)
            g.add_button("Refresh spec jobs").on_click(lambda _: self.run(self.refresh_jobs))
            self.dd_design = g.add_dropdown("Spec front design", [NONE],
                                            hint="The front's designs; or click a sphere of the 3D front")
            self.dd_design.on_update(self._on_design_dropdown)
            self.dd_axes = [g.add_dropdown(f"3D axis {x}", [NONE]) for x in "xyz"]
            for dd in self.dd_axes:
                dd.on_update(self._on_axes)
            self.md_front = g.add_markdown("")
            self.md_selected = g.add_markdown("")
        fig = specdata.parcoords_figure([], [], [], None) if plots.HAVE_PLOTLY else None
        self.defer_plot("plot_par", fig, 1.4, "(install plotly for the parallel-coordinates plot)")
        for h in (*self.num_centre, *self.num_half):
            h.on_update(self._range_guard)
        self.show_relevant_inputs()
        self.apply_preset(specdata.DEFAULT_PRESET)
        self.run(self.load_space)

    # ---- inputs ----------------------------------------------------------------------------------------
    def show_relevant_inputs(self) -> None:
        """Population, iterations and the final resolution for an optimiser; the sample count for a sample."""
        sample = self.dd_algo.value.startswith("sample")
        for h in (self.num_pop, self.num_iter, self.dd_final):
            h.visible = not sample
        self.num_samples.visible = sample

    def load_space(self) -> None:
        """The design space from the API (its OpenAPI document and parameter table): one checkbox and
        bounds per variable, one checkbox per objective, the optimisers."""
        space = specdata.design_space(self.api.openapi(), self.api.parameters())
        with self.lock:
            self.space = space
            algos = [a for a in space.algorithms] + ["sample sobol", "sample lhs"]
            cur = self.dd_algo.value
            self.dd_algo.options = algos
            self.dd_algo.value = cur if cur in algos else algos[0]
            if space.max_population:
                self.num_pop.max = space.max_population
            g = self.gui
            with self.fold_vars:
                for name in space.variables:
                    unit = space.unit(name)
                    lo, hi = specdata.default_bounds(name, space, self.state.preset)
                    cb = g.add_checkbox(f"vary {name}", False, hint=f"{name} ({unit}) is a design variable")
                    n_lo = g.add_number(f"{name} lower bound ({unit})", lo, step=0.01, visible=False)
                    n_hi = g.add_number(f"{name} upper bound ({unit})", hi, step=0.01, visible=False)
                    cb.on_update(lambda _, c=cb, a=n_lo, b=n_hi: self._show_bounds(c, a, b))
                    n_lo.on_update(self._range_guard)
                    n_hi.on_update(self._range_guard)
                    self.var_inputs[name] = (cb, n_lo, n_hi)
            with self.fold_objs:
                for o in space.objectives:
                    sense = "maximised" if o.direction == "max" else "minimised"
                    self.obj_inputs[o.name] = g.add_checkbox(
                        f"objective {o.name}", False, hint=f"{o.description} ({o.unit}, {sense})")
            self.md_space.content = (
                f"_Design space from the API: {len(space.variables)} variables, "
                f"{len(space.objectives)} objectives ("
                + ", ".join(f"{o.name} [{o.unit}] {'max' if o.direction == 'max' else 'min'}"
                            for o in space.objectives) + ")._")
            pending, self._pending_preset = self._pending_preset, None
        if pending is not None:
            self._apply_job_choice(pending)

    @staticmethod
    def _show_bounds(cb, lo, hi) -> None:
        lo.visible = hi.visible = bool(cb.value)

    def _on_preset(self, event) -> None:
        if event.client is None or self.dd_preset.value == CUSTOM:
            return
        self.apply_preset(self.dd_preset.value)

    def apply_preset(self, label: str) -> None:
        """Fill the fields, the JSON and the payload from preset ``label``, and the job's variables and
        objectives (once the design space is loaded)."""
        p = specdata.preset(label)
        if self.dd_preset.value != label:
            self.dd_preset.value = label
        self.txt_params.value = json.dumps(p.params)
        self.set_spec(p.spec)
        if self.space is None:
            self._pending_preset = p
        else:
            self._apply_job_choice(p)

    def _apply_job_choice(self, p: specdata.Preset) -> None:
        for name, (cb, lo, hi) in self.var_inputs.items():
            on = name in p.variables
            if on:
                lo.value, hi.value = (float(x) for x in p.variables[name])
            cb.value = on
            self._show_bounds(cb, lo, hi)
        for name, cb in self.obj_inputs.items():
            cb.value = name in p.objectives
        if p.algorithm in self.dd_algo.options:
            self.dd_algo.value = p.algorithm

    def set_spec(self, spec: dict) -> None:
        """Show ``spec`` in the JSON box and the fields; draw its envelope (unchecked)."""
        self.txt_spec.value = specdata.dumps(spec)
        self._fill_fields(spec)
        self.draw_envelope(spec.get("envelope"))

    def _fill_fields(self, spec: dict) -> None:
        env = spec.get("envelope")
        self.cb_env.value = env is not None
        if env:
            for h, v in zip(self.num_centre, env.get("centre", [])):
                h.value = float(v)
            for h, v in zip(self.num_half, env.get("half_widths", [])):
                h.value = float(v)
            self.num_env_n.value = int(env.get("n", 5))
        lim = spec.get("limits") or {}
        for h, key in ((self.num_fmax, "force_max"), (self.num_vmax, "speed_max"), (self.num_pmax, "power_max")):
            h.value = float(lim.get(key) or 0.0)

    def _on_field(self, event) -> None:
        """A field typed: the JSON box gets the new envelope and limits."""
        if event.client is None:
            return
        try:
            spec = specdata.parse_spec(self.txt_spec.value)
        except ValueError:
            spec = {}
        env = None
        if self.cb_env.value:
            env = ([h.value for h in self.num_centre], [h.value for h in self.num_half], int(self.num_env_n.value))
        spec = specdata.with_fields(spec, env, {"force_max": self.num_fmax.value, "speed_max": self.num_vmax.value,
                                                "power_max": self.num_pmax.value})
        self.txt_spec.value = specdata.dumps(spec)
        self.dd_preset.value = CUSTOM
        self.draw_envelope(spec.get("envelope"))

    def _on_json(self, event) -> None:
        """The JSON edited: the fields follow when it parses (a bad JSON is reported at the next check)."""
        if event.client is None:
            return
        try:
            spec = specdata.parse_spec(self.txt_spec.value)
        except ValueError:
            return
        self.dd_preset.value = CUSTOM
        self._fill_fields(spec)
        self.draw_envelope(spec.get("envelope"))

    def spec(self) -> dict:
        """The spec in the JSON box (ValueError when it is not JSON)."""
        return specdata.parse_spec(self.txt_spec.value)

    def payload(self) -> dict:
        p = specdata.parse_json(self.txt_params.value, "Payload params (JSON)")
        if not isinstance(p, dict):
            raise ValueError("Payload params (JSON) must be an object, e.g. {\"m_sc\": 28.0}")
        return p

    # ---- checking the selected design -------------------------------------------------------------------
    def checked_design(self) -> dict:
        """The API design object checked: the selected design, its own parameters over the payload's."""
        st = self.state
        d = st.design()
        params = specdata.merged_params(self.payload(), d.get("params"))
        d.pop("params", None)
        if params:
            d["params"] = params
        return d

    def check(self) -> dict:
        """``POST /designs/check`` of the selected design against the spec; the verdict, the margin, the
        sizing tables and the envelope box (green contained, red not) follow from its answer."""
        spec, design = self.spec(), self.checked_design()
        res = self.api.check_design(design, spec)
        self.last_check = {"design": design, "spec": spec, "result": res}
        extra = f", params {json.dumps(design['params'])}" if design.get("params") else ""
        head = (f"**Checked design** a = {design['a']:.4f} m, α = {design['alpha']:.4f} rad, preset "
                f"`{design.get('preset', 'default')}`{extra}\n\n")
        self.md_check.content = head + specdata.verdict_markdown(res)
        self.md_sizing.content = specdata.sizing_markdown(res)
        env = res.get("envelope")
        self.draw_envelope(spec.get("envelope"), None if env is None else bool(env.get("contained")),
                           None if env is None else env.get("worst_pose"))
        return res

    def draw_envelope(self, envelope: dict | None, contained: bool | None = None, worst=None) -> None:
        """The envelope box in the workspace view, φz relative to the pose's φz (as the cloud)."""
        try:
            ok = envelope is None or (len(envelope["centre"]) == 4 and len(envelope["half_widths"]) == 4)
        except (KeyError, TypeError):
            ok = False
        with self.client.atomic():
            self.envelope_box.set(envelope if ok else None, float(self.state.pose[3]), contained, worst)

    # ---- N-variable jobs -------------------------------------------------------------------------------
    def chosen_variables(self) -> dict[str, list[float]]:
        return {n: [float(lo.value), float(hi.value)] for n, (cb, lo, hi) in self.var_inputs.items() if cb.value}

    def chosen_objectives(self) -> list[str]:
        return [n for n, cb in self.obj_inputs.items() if cb.value]

    def job_body(self) -> dict:
        """The ``POST /jobs`` body from the panel's inputs."""
        if self.space is None:
            raise ValueError("the design space has not been loaded from the API yet")
        return specdata.job_body(
            self.dd_algo.value, self.chosen_variables(), self.chosen_objectives(), self.spec(),
            specdata.merged_params(self.payload(), {"kci_min": self.state.kci_min} if self.state.kci_min is not None
                                   else None),
            self.state.preset, self.dd_res.value, self.dd_final.value, int(self.num_pop.value),
            int(self.num_iter.value), int(self.num_seed.value), int(self.num_samples.value))

    def run_job(self) -> None:
        self.start(self.job_body())

    def submitted_line(self, job_id: str, body: dict) -> str:
        return (f"Spec job `{job_id[:8]}` ({body['kind']}, {len(body['variables'])} variables, "
                f"{len(body['objectives'])} objectives) submitted")

    def status_line(self, job_id: str, status: str, pct: float, message: str) -> str:
        return f"Spec job `{job_id[:8]}` — status **{status}** ({pct:.0f} %) {message}"

    def cancel_line(self, job_id: str, status: str) -> str:
        return f"Spec job `{job_id[:8]}`: cancel requested ({status})"

    def job_succeeded(self, job_id: str) -> None:
        self.refresh_jobs()
        self.load_front(job_id)

    def spec_jobs(self) -> list[dict]:
        """The N-variable jobs of this explorer (any page) that succeeded, oldest first."""
        return self.shared.finished_jobs(lambda j: (j.get("spec") or {}).get("objectives"))

    def _job_label(self, j: dict) -> str:
        sp = j.get("spec") or {}
        what = sp.get("algorithm") or (f"{sp.get('method')} n={sp.get('n')}" if sp.get("kind") == "sample" else "")
        return (f"{sp.get('kind')} {what}: {len(sp.get('variables') or {})} var × "
                f"{len(sp.get('objectives') or [])} obj [{j['id'][:8]}]")

    def refresh_jobs(self) -> None:
        labels = {NONE: ""}
        for j in self.spec_jobs():
            labels[self._job_label(j)] = j["id"]
        self._job_labels = labels
        cur = self.dd_job.value
        self.dd_job.options = list(labels)
        if cur in labels:
            self.dd_job.value = cur

    def _on_job_dropdown(self, event) -> None:
        if event.client is None:
            return
        job_id = self._job_labels.get(self.dd_job.value)
        if job_id:
            self.run(self.load_front, job_id)

    def load_front(self, job_id: str) -> None:
        """Show job ``job_id``'s front: its spec and payload in the boxes, the 3D front, the parallel
        coordinates and the dropdown of its designs."""
        res = self.shared.result(job_id)
        info = self.shared.job_info(job_id)
        body = info.get("spec") or {}
        rows = specdata.front_rows(res)
        var, obj = specdata.names_of(res, rows)
        with self.lock:
            self.front, self.front_var, self.front_obj = rows, var, obj
            self.front_job = job_id
            self.front_params = dict(body.get("params") or {})
            self.front_preset = body.get("preset", "default")
            self.front_spec = body.get("spec")
            self.selected_index = None
        label = next((k for k, v in self._job_labels.items() if v == job_id), None)
        if label is not None and self.dd_job.value != label:
            self.dd_job.value = label
        if body.get("spec") is not None:  # the spec the front was found for
            self.dd_preset.value = CUSTOM
            self.set_spec(body["spec"])
            self.txt_params.value = json.dumps(body.get("params") or {})
        axes = [NONE, *obj]
        for j, dd in enumerate(self.dd_axes):
            dd.options = axes
            dd.value = obj[j] if j < len(obj) else NONE
        self._design_labels = [specdata.row_label(i, r, var, obj) for i, r in enumerate(rows)]
        self.dd_design.options = [NONE, *self._design_labels]
        self.dd_design.value = NONE
        hv = res.get("hypervolume")
        if rows:
            self.md_front.content = (f"**Front of {res.get('kind')} `{job_id[:8]}`**: {len(rows)} designs, "
                                     f"variables {', '.join(var)}; objectives {', '.join(obj)}; hypervolume "
                                     f"{fmt(hv, 4)} (objectives at {res.get('final_resolution') or res.get('resolution')})")
        else:
            why = "; ".join(res.get("reasons") or []) or "no feasible design"
            self.md_front.content = f"**Front of `{job_id[:8]}` is empty**: {why}"
        self.draw_front()

    def scene_axes(self) -> list[str]:
        """The objectives on the 3D front's x, y, z axes (the dropdowns; distinct; at most three)."""
        out = []
        for dd in self.dd_axes:
            if dd.value != NONE and dd.value in self.front_obj and dd.value not in out:
                out.append(dd.value)
        return out

    def _on_axes(self, event) -> None:
        if event.client is not None:
            self.run(self.draw_front)

    def draw_front(self) -> None:
        """The 3D front (spheres of the chosen objectives) and the parallel coordinates."""
        with self.lock:
            rows, names = self.front, self.scene_axes()
            with self.client.atomic():
                if rows and len(names) >= 2:
                    vals = specdata.objective_matrix(rows, names)
                    titles = [f"{n} ({self.space.unit(n)})" if self.space and self.space.unit(n) else n
                              for n in names]
                    self.front3.set_front(vals, titles, f"N-variable front {(self.front_job or '')[:8]} "
                                                        f"(click a point)")
                    self.front3.mark(self.selected_index)
                else:
                    self.front3.clear()
            self._draw_parcoords()

    def _draw_parcoords(self) -> None:
        if self.plot_par is not None and plots.HAVE_PLOTLY:
            self.plot_par.figure = specdata.parcoords_figure(
                self.front, self.front_var, self.front_obj, self.space, self.selected_index,
                f"N-variable front {(self.front_job or '')[:8]}")

    def plots_ready(self) -> None:
        self._draw_parcoords()

    # ---- selecting a design of the front ---------------------------------------------------------------
    def on_pick(self, idx: int) -> None:
        """A click on the idx-th sphere of the 3D front."""
        if 0 <= idx < len(self.front):
            self.run(self.select, idx)

    def _on_design_dropdown(self, event) -> None:
        if event.client is None or self.dd_design.value not in self._design_labels:
            return
        self.run(self.select, self._design_labels.index(self.dd_design.value))

    def select(self, idx: int) -> None:
        """Select front row ``idx``: every variable of the design (over the job's payload), the job's preset;
        the scene, the marks and the dropdown follow, then the design is checked against the spec."""
        row = self.front[idx]
        a, alpha, params = specdata.design_of_row(row, self.front_params)
        self.state.preset = self.front_preset
        restored = self._restore_front_spec()
        self.selected_index = idx
        label = self._design_labels[idx]
        if self.dd_design.value != label:
            self.dd_design.value = label
        self.session.set_design(a, alpha, row, params=params)
        with self.client.atomic():
            self.front3.mark(idx)
        self._draw_parcoords()
        vals = ", ".join(f"{k} = {v:.4g}" for k, v in row["variables"].items())
        objs = ", ".join(f"{k} = {v:.4g}" for k, v in row["objectives"].items() if v is not None
                         and math.isfinite(v))
        verdict = {True: "met the job's spec", False: "did not meet the job's spec"}.get(row.get("meets_spec"), "")
        self.md_selected.content = (f"**Selected #{idx + 1}**: {vals}; {objs}" + (f"; {verdict}" if verdict else "")
                                    + ("\n\n_The spec and payload boxes had been changed since the front was "
                                       f"loaded: job `{(self.front_job or '')[:8]}`'s are back._" if restored else ""))
        self.check()

    def _restore_front_spec(self) -> bool:
        """Put the front's job spec and payload back in the boxes when they were changed since the front was
        loaded (a front design's verdict is against the spec it was found for); True when they were."""
        if self.front_spec is None:
            return False
        try:
            same = self.spec() == specdata.parse_spec(specdata.dumps(self.front_spec)) and \
                self.payload() == dict(self.front_params or {})
        except ValueError:  # a box that does not parse: the job's spec replaces it
            same = False
        if same:
            return False
        self.dd_preset.value = CUSTOM
        self.set_spec(self.front_spec)
        self.txt_params.value = json.dumps(self.front_params or {})
        return True
