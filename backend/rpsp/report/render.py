"""Findings (one computed sentence per difference from the paper), index.html and summary.md."""

from __future__ import annotations

import html
import math


from .figures import NAMES
from .paper import PAPER_TABLE_I, PAPER_TABLE_II, num

DESIGNS = ("mogeo_1", "mogeo_2", "mopso_1", "mopso_2", "non_optimal")


def _computed(sw: dict) -> str:
    """How many of the sweep's designs were evaluated (the rest, with ``use_symmetry``, copied from their mirror)."""
    n = sw["n"][0] * sw["n"][1]
    return ("every design evaluated" if sw["n_computed"] >= n
            else f"{sw['n_computed']} computed, the rest copied from their mirror (a, π/2 − α)")

def _n(x, fmt="{:.4g}") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return fmt.format(x)


def _pct(x) -> str:
    return "—" if x is None else f"{100 * x:.1f}"


def _paper_num(x) -> str:
    return "_" if x is None else str(x)


# ---- findings -------------------------------------------------------------------------------------
def findings(R: dict) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    t1 = R["table1"]["configs"]
    pp = t1["paper"]["rows"]
    kmax = max((r["kci_max"] or 0.0) for r in pp.values())
    who = max(pp, key=lambda n: pp[n]["kci_max"] or 0.0)
    fr = R["fronts"]
    out.append(("Table I, preset paper",
                f"With KCI ≥ 0.3 (eq. 96g) all five designs have an empty workspace: the largest KCI over their "
                f"geometrically feasible poses is {kmax:.3f} ({NAMES[who]}), and the largest over the whole "
                f"{fr['sweep']['n'][0]}×{fr['sweep']['n'][1]} sweep is {_n(fr['sweep']['kci_max'], '{:.3f}')}."))
    dref = t1["default"]["rows"]["non_optimal"]
    out.append(("Table I, preset default",
                f"With KCI ≥ 0.05 the reference design (0.5, π/4) is empty (its largest KCI is "
                f"{_n(dref['kci_max'], '{:.3f}')}: α = π/4 is singular at every untilted pose), so η of eq. 97 is "
                f"undefined; the third table drops the KCI filter (kci_min = 0) to compute η."))
    nk = t1["default_nokci"]["rows"]
    ok = [n for n in DESIGNS if nk[n]["inv_volume"]]
    rv = [nk[n]["inv_volume"] / num(PAPER_TABLE_I[n]["inv_volume"]) for n in ok]
    rg = [nk[n]["gamma_pt"] / num(PAPER_TABLE_I[n]["gamma_pt"]) for n in ok]
    out.append(("Table I, 1/V_T",
                f"Our 1/V_T (4-D volume in m·rad³, no KCI filter) is {min(rv):.1f}–{max(rv):.1f} times the printed "
                f"value across the five designs: not one constant factor, so no change of units maps one onto "
                f"the other (the paper's eq. 92 sums orientation volumes without Δh)."))
    out.append(("Table I, Γ_pt",
                f"Our Γ_pt (twist form, D = 1) is {min(rg):.3f}–{max(rg):.3f} times the printed value; the spread of "
                f"the ratio again rules out a mere normalisation difference."))
    a, b = nk["mogeo_1"], nk["mogeo_2"]
    if a["inv_volume"] and b["inv_volume"]:
        same_v, same_g = b["volume"] > a["volume"], b["gamma_pt"] > a["gamma_pt"]
        verdict = ("both orders agree with the paper" if same_v and same_g else
                   "both orders are reversed (still a trade-off, with the roles of the two designs swapped)"
                   if not same_v and not same_g else "only one order agrees, so the pair is no trade-off at all")
        out.append(("Table I, ordering",
                    f"In the paper the 2nd MOGEO design has the larger V_T and the larger Γ_pt; ours has V_T = "
                    f"{a['volume']:.4g} (1st) vs {b['volume']:.4g} (2nd) m·rad³ and Γ_pt = {a['gamma_pt']:.3f} vs "
                    f"{b['gamma_pt']:.3f} W (no KCI filter): {verdict}."))
    ev = [(n, nk[n]["eta_V"], nk[n]["eta_G"]) for n in DESIGNS if n != "non_optimal" and nk[n]["eta_V"] is not None]
    if ev:
        out.append(("Table I, η",
                    "Without the KCI filter our η_V × 100 / η_Γ × 100 are " + ", ".join(
                        f"{NAMES[n].split(' (')[0]} {100 * v:.1f}/{100 * g:.1f}" for n, v, g in ev)
                    + " against the printed " + ", ".join(
                        f"{PAPER_TABLE_I[n]['eta_V_x100']}/{PAPER_TABLE_I[n]['eta_G_x100']}" for n, _, _ in ev) + "."))
    pd = fr["paper_designs"]
    dom = [(n, d["n_dominating"]) for n, d in pd.items() if d["n_dominating"] is not None]
    if dom:
        out.append(("Fig. 5, Table I designs vs the exact front",
                    "On the sweep grid the paper's optimal designs are dominated by " + ", ".join(
                        f"{k} ({n})" for n, k in dom) + " swept designs (preset default), i.e. they are "
                    + ("not all" if any(k > 0 for _, k in dom) else "all") + " on our exact front."))
    og = fr["optimisers"]
    out.append(("Fig. 5, MOGEO vs MOPSO",
                f"At equal budgets MOGEO's front reaches {_pct(og['mogeo']['hv_ratio'])} % of the exact front's "
                f"hypervolume, MOPSO's {_pct(og['mopso']['hv_ratio'])} % and NSGA-II's {_pct(og['nsga2']['hv_ratio'])} %; "
                f"MOGEO weakly dominates {_pct(fr['coverage_mogeo_mopso'])} % of MOPSO's front (the paper: MOGEO's "
                f"solutions are non-dominated by MOPSO's)."))
    hc = R["heave"]
    fs = {}
    for v in hc["per_design"].values():
        for cn, f in v["violated_frac"].items():
            fs[cn] = min(fs.get(cn, 1.0), f)
    top = sorted(fs.items(), key=lambda kv: -kv[1])[:2]
    out.append(("Figs. 4, 6–8: h = 1 m",
                f"No pose at h = 1 m is feasible for any Table I design "
                f"({sum(v['n_feasible'] for v in hc['per_design'].values())} of "
                f"{5 * next(iter(hc['per_design'].values()))['n_poses']} probed poses, KCI filter off; for every design "
                + " and ".join(f"at least {100 * f:.0f} % violate {cn}" for cn, f in top)
                + f"); every workspace we computed lies in {hc['h_min']:.3f} ≤ h ≤ {hc['h_max']:.3f} m (cell centres, "
                f"Δh = {hc['dh']:.3f} m), so the maps use h inside it."))
    dy = R["dynamics"]["designs"]
    for n in ("mogeo_1", "mogeo_2"):
        d = dy[n]
        out.append((f"Table II, {NAMES[n]}",
                    f"Our input power ranges over {d['power_max']:.1f} / {d['power_min']:.1f} W against the printed "
                    f"{PAPER_TABLE_II[n]['p_max']} / {PAPER_TABLE_II[n]['p_min']} W "
                    f"({num(PAPER_TABLE_II[n]['p_max']) / d['power_max']:.1f}× smaller maximum)."))
    d1, d2 = dy["mogeo_1"], dy["mogeo_2"]
    out.append(("Table II, energy balance",
                f"Σ F_i ṡ_i equals d(T+U)/dt to {d1['balance_max_abs']:.2g} W (finite differences) on peaks of "
                f"{d1['P_max_abs']:.1f} W; the potential-energy rate alone explains {100 * d1['gravity_rms_share']:.1f} % "
                f"(RMS) of it and the cabin's energy {100 * d1['cabin_rms_share']:.1f} %, so the power is nearly "
                f"design-independent: the two designs' total powers differ by at most "
                f"{R['dynamics']['power_diff_max']:.2f} W, where the paper's maxima are "
                f"{num(PAPER_TABLE_II['mogeo_2']['p_max']) / num(PAPER_TABLE_II['mogeo_1']['p_max']):.1f}× apart."))
    st = d2["singular_times"]
    out.append(("Figs. 10–11, singular instant",
                f"Design (0.96, 0.69) crosses a type-II singularity at t = "
                f"{', '.join(f'{t:.4f}' for t in st) or 'none'} s (det J_fwd changes sign), where its forces reach "
                f"{d2['force_max_abs']:.3g} N at samples with KCI ≥ 1e-3 ({d2['force_max_abs_all']:.3g} N at the "
                f"nearest sample; {d1['force_max_abs_all']:.3g} N at most for (0.83, 0.46)), unlike the "
                f"'approximately equal forces' of Fig. 10; (0.99, 0.70) crosses one at "
                f"{', '.join(f'{t:.4f}' for t in R['dynamics']['singular']['mopso_2']) or 'none'} s."))
    out.append(("Eq. 98 vs the constraints",
                f"Along eq. 98 the strokes go down to {min(d1['stroke_min'], d2['stroke_min']):.3f} m (limit "
                f"{hc['s_min']}–{hc['s_max']} m), the spherical-joint angles up to "
                f"{max(d1['joint_angle_max_deg'], d2['joint_angle_max_deg']):.1f}° (limit {hc['gamma_max_deg']:.0f}°) and "
                f"b_i up to {max(d1['slider_max'], d2['slider_max']):.3f} m (limit 1.1 m): the path leaves the "
                f"workspace the optimisation used."))
    fw = R["forward"]
    pf = fw["perturbed"]["fit"]
    reps = "; ".join(f"{NAMES[n]}: max deviation {_n(d['max_deviation'], '{:.2g}')} over {d['t'][-1]:.2f} s"
                     + (f" (stopped: diverged at {d['diverged_at']:.2f} s)" if d.get("diverged_at") is not None else "")
                     + (f", growth e^({d['fit']['rate']:.2f} t)" if d["fit"] else "")
                     for n, d in fw["designs"].items())
    out.append(("Figs. 13–14, forward dynamics",
                f"The open-loop replay is unstable: started {fw['perturbed']['delta']:g} off q(0), design (0.83, 0.46) "
                f"diverges like e^({pf['rate']:.2f} t) (fit over {pf['t_from']:.2f}–{pf['t_to']:.2f} s)" if pf else
                "The perturbed replay gave no fit")
               )
    out[-1] = (out[-1][0], out[-1][1] + f"; from the exact q(0): {reps}. The paper's indistinguishable curves "
               "over 2π s only hold because the model is integrated against itself.")
    mj = R["mujoco"]
    if mj.get("available"):
        out.append(("MuJoCo cross-check",
                    "MuJoCo's closed-chain inverse dynamics reproduces the core's actuator forces to a maximum relative "
                    "difference of " + ", ".join(
                        f"{_n(v['max_rel'], '{:.2g}')} ({NAMES[n]}, {v['n_excluded']} samples with KCI < "
                        f"{mj['kci_min']} left out)" for n, v in mj["designs"].items())
                    + f" over {mj['n_samples']} samples of eq. 98."))
    else:
        out.append(("MuJoCo cross-check", f"Skipped: mujoco does not import ({mj.get('reason')})."))
    return out


# ---- tables -----------------------------------------------------------------------------------------
def _table1_rows(cfg: dict) -> list[list[str]]:
    rows = []
    for n in DESIGNS:
        r = cfg["rows"][n]
        p = r["paper"]
        rows.append([n, p["label"], f"{r['a']:.4g}", f"{r['alpha']:.4g}",
                     "0 (empty)" if r["empty"] else _n(r["volume"], "{:.5f}"), _n(r["inv_volume"], "{:.2f}"), _n(r["gamma_pt"], "{:.3f}"),
                     _pct(r["eta_V"]), _pct(r["eta_G"]), _n(r["kci_max"], "{:.3f}"),
                     _paper_num(p["inv_volume"]), _paper_num(p["gamma_pt"]), _paper_num(p["eta_V_x100"]),
                     _paper_num(p["eta_G_x100"])])
    return rows


T1_HEAD = ["key", "design", "a [m]", "α [rad]", "V_T [m·rad³]", "1/V_T", "Γ_pt [W]", "η_V×100", "η_Γ×100",
           "KCI max", "paper 1/V_T", "paper Γ_pt", "paper η_V×100", "paper η_Γ×100"]
T2_HEAD = ["key", "design", "P_max [W]", "P_min [W]", "t(P_max) [s]", "t(P_min) [s]", "paper P_max [W]",
           "paper P_min [W]", "singular instants [s]", "max abs F, KCI ≥ 1e-3 [N]"]


def _table2_rows(dyn: dict) -> list[list[str]]:
    rows = []
    for n, d in dyn["designs"].items():
        p = PAPER_TABLE_II[n]
        rows.append([n, p["label"] + f" {NAMES[n].split(' ', 2)[-1]}", f"{d['power_max']:.1f}", f"{d['power_min']:.1f}",
                     f"{d['t_power_max']:.3f}", f"{d['t_power_min']:.3f}", str(p["p_max"]), str(p["p_min"]),
                     ", ".join(f"{t:.4f}" for t in d["singular_times"]) or "none", f"{d['force_max_abs']:.4g}"])
    return rows


def _html_table(head, rows, tid, row_class) -> str:
    body = "".join(f'<tr class="{row_class}" data-key="{html.escape(r[0])}">'
                   + "".join(f"<td>{html.escape(c)}</td>" for c in r[1:]) + "</tr>" for r in rows)
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head[1:])
    return f'<table id="{tid}"><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>'


def _md_table(head, rows) -> str:
    lines = ["| " + " | ".join(head[1:]) + " |", "|" + "---|" * (len(head) - 1)]
    lines += ["| " + " | ".join(r[1:]) + " |" for r in rows]
    return "\n".join(lines)


def _violations_html(dyn: dict) -> str:
    parts = []
    for n, d in dyn["designs"].items():
        items = "".join(f"<li><code>{html.escape(k)}</code>: " + ", ".join(f"{a:.3f}–{b:.3f} s" for a, b in v) + "</li>"
                        for k, v in d["violations"].items())
        parts.append(f"<h4>{html.escape(NAMES[n])}</h4><ul>{items or '<li>none</li>'}</ul>"
                     f"<p>Extremes along the path: strokes {d['stroke_min']:.3f}–{d['stroke_max']:.3f} m, b_i up to "
                     f"{d['slider_max']:.3f} m, spherical-joint angle up to {d['joint_angle_max_deg']:.1f}°, platform "
                     f"tilt up to {d['tilt_max_deg']:.1f}°.</p>")
    return "".join(parts)


CSS = """body{font-family:sans-serif;max-width:1250px;margin:auto;padding:1em;line-height:1.4}
table{border-collapse:collapse;margin:0.5em 0;font-size:0.85em}td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}
th{background:#eee}img{max-width:100%;border:1px solid #ddd;margin:0.3em 0}.note{color:#444;font-size:0.9em}
ol li{margin-bottom:0.3em}code{background:#f4f4f4}"""


def render_html(R: dict, figs: dict[str, str]) -> str:
    st = R["settings"]
    t1 = R["table1"]
    fr = R["fronts"]
    dyn = R["dynamics"]
    hc = R["heave"]
    lm = R["lambda"]
    esc = html.escape

    def img(key, alt):
        return f'<p><img src="{esc(figs[key])}" alt="{esc(alt)}"></p>'

    s = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>4RPSP+PS reproduction report</title>"
         f"<style>{CSS}</style></head><body>",
         "<h1>Reproduction of Zarkandi (2022), Robotica 40: 4RPSP+PS design</h1>",
         f"<p class='note'>Mode: <b>{'quick' if st['quick'] else 'full'}</b>; wall time {R['wall_s']:.1f} s. "
         f"Workspace grid for Table I and the maps: <code>{esc(str(st['table_resolution']))}</code> "
         f"({t1['resolution']['n_h']}×{t1['resolution']['n_phi']}³); sweep and optimisers: "
         f"{fr['resolution']['n_h']}×{fr['resolution']['n_phi']}³"
         + (" (quick mode uses an explicit grid smaller than 'coarse' for the sweep and the optimisers so the "
            "report runs in under a minute; numbers shift by a few %)" if st["quick"] else "")
         + ". Conventions: <code>docs/model.md</code> in the repository (twist-form Jacobians and λ_pt, D = 1, "
           "4-D V_T, virtual-work forces). Paper values are quoted as printed.</p>",
         "<h2>Differences from the paper, each with the computed number</h2><ol>"]
    s += [f"<li><b>{esc(k)}.</b> {esc(v)}</li>" for k, v in R["findings"]]
    s.append("</ol>")
    s.append("<h2>Table I: objectives of the paper's five designs</h2>")
    s.append("<p class='note'>η (eq. 97) is relative to the non-optimal design (0.5, π/4) under the same parameters. "
             "With preset default the KCI filter (0.05) empties α = π/4, so η is undefined there; the third table "
             "turns the filter off (kci_min = 0).</p>")
    for key, cfg in t1["configs"].items():
        s.append(f"<h3>{esc(cfg['caption'])}</h3>")
        s.append(_html_table(T1_HEAD, _table1_rows(cfg), f"table1-{key}", "design-row"))
        if cfg["eta_note"]:
            s.append(f"<p class='note'>{esc(cfg['eta_note'])}</p>")
        reasons = {n: r["empty_reason"] for n, r in cfg["rows"].items() if r["empty"]}
        if reasons:
            s.append("<ul class='note'>" + "".join(f"<li>{esc(n)}: {esc(v)}</li>" for n, v in reasons.items()) + "</ul>")
    s.append("<h2>Heave range: the paper's h = 1 m slices</h2>")
    s.append(f"<p>At h = 1 m none of {next(iter(hc['per_design'].values()))['n_poses']} probed orientations is feasible "
             f"for any design (KCI filter off; φx, φy ∈ [−γ_max, γ_max], φz ∈ [−π, π]). Share of the probed poses "
             f"violating each constraint: " + "; ".join(
                 f"{esc(n)}: " + ", ".join(f"{cn} {100 * f:.0f} %" for cn, f in sorted(
                     v["violated_frac"].items(), key=lambda kv: -kv[1])) for n, v in hc["per_design"].items())
             + f". The workspaces found lie in {hc['h_min']:.3f} ≤ h ≤ {hc['h_max']:.3f} m (lattice h from "
               f"s_min·cos γ_max = {hc['lattice_h_lo']:.3f} to s_max = {hc['lattice_h_hi']:.3f} m). The maps below use "
               f"h inside the workspace, picked from the computed slices.</p>")
    f4 = lm["fig4"]
    s.append(f"<h2>Fig. 4: λ_pt for three (a, α, φz) at h = {f4['h']:.3f} m (KCI filter off)</h2>")
    s.append(img("fig4", "Fig. 4"))
    s.append("<h2>Fig. 5: Pareto fronts</h2>")
    rows = []
    for n, v in fr["optimisers"].items():
        rows.append(f"<tr><td>{n.upper()}</td><td>{v['evaluations']}</td><td>{v['iterations']}</td>"
                    f"<td>{len(v['F'])}</td><td>{_n(v['hv'], '{:.4g}')}</td><td>{_pct(v['hv_ratio'])}</td>"
                    f"<td>{_n(v['igd'], '{:.3g}')}</td><td>{v['wall_s']:.1f}</td></tr>")
    s.append(f"<p>Exact front: sweep of {fr['sweep']['n'][0]}×{fr['sweep']['n'][1]} designs over a ∈ [0.45, 1.5] m, "
             f"α ∈ [0, π/2] ({_computed(fr['sweep'])}; "
             f"{fr['sweep']['n_empty']} empty; {fr['sweep']['wall_s']:.1f} s); {len(fr['sweep']['front'])} non-dominated "
             f"designs. Optimisers: population {st['opt_population']} × {st['opt_iterations']} iterations, seed "
             f"{st['opt_seed']} (published: MOGEO 200 × 1000, MOPSO 100; the paper ran 500 iterations). "
             f"Hypervolume reference point ({fr['hv_ref'][0]:.4g}, {fr['hv_ref'][1]:.4g}); exact front HV "
             f"{fr['hv_exact']:.4g}.</p>")
    s.append("<table id='fronts'><thead><tr><th>optimiser</th><th>evaluations</th><th>iterations</th><th>front size</th>"
             "<th>HV</th><th>HV / exact [%]</th><th>IGD to exact</th><th>wall [s]</th></tr></thead><tbody>"
             + "".join(rows) + "</tbody></table>")
    s.append(img("fig5", "Fig. 5"))
    f6 = lm["fig6"]
    s.append(f"<h2>Fig. 6: orientation workspaces at h = {f6['h']:.3f} m (preset default)</h2>")
    s.append(img("fig6", "Fig. 6"))
    for key, no in (("fig7", 7), ("fig8", 8)):
        s.append(f"<h2>Fig. {no}: λ_pt of {esc(NAMES[lm[key]['design']])} at three (h, φz) in its workspace</h2>")
        s.append(img(key, f"Fig. {no}"))
    s.append("<h2>Table II: input-power extremes along eq. 98</h2>")
    s.append(_html_table(T2_HEAD, _table2_rows(dyn), "table2", "design-row"))
    d1 = dyn["designs"]["mogeo_1"]
    s.append(f"<p>Without friction Σ F_i ṡ_i = d(T+U)/dt (checked to {d1['balance_max_abs']:.2g} W by finite "
             f"differences). The machine's mass is {d1['mass_total']:.2f} kg, of which the cabin {d1['m_sc']:.1f} kg "
             f"sits 1.1 m above the platform: the potential-energy rate reaches {d1['dU_max_abs']:.1f} W (cabin alone "
             f"{d1['dU_cabin_max_abs']:.1f} W), the kinetic-energy rate {d1['dT_max_abs']:.1f} W. Table II's 588.6 W "
             f"cannot come from this trajectory (docs/model.md: no combination of the paper's typos recovers it).</p>")
    s.append("<h2>Figs. 9–12: along the trajectory (red dashed: singular instants)</h2>")
    for k in ("fig9", "fig10", "fig11", "fig12"):
        s.append(img(k, k))
    s.append("<p>Singular instants (sign changes of det J_fwd) of the four optimal designs: " + ", ".join(
        f"{esc(n)}: {', '.join(f'{t:.4f}' for t in v) or 'none'}" for n, v in dyn["singular"].items()) + " s.</p>")
    s.append("<h3>Constraint violations along eq. 98</h3>" + _violations_html(dyn))
    fw = R["forward"]
    s.append("<h2>Figs. 13–14: forward dynamics with the inverse-dynamics forces</h2>")
    s.append(f"<p>Initial state from eq. 98 at t = 0 (equal to eq. 103 to {fw['eq103_diff']:.2g}). Integrated with "
             f"DOP853, rtol {st['fd_rtol']:g}, atol {st['fd_atol']:g}.</p><ul>" + "".join(
                 f"<li>{esc(NAMES[n])}: {d['t'][-1]:.2f} s, max deviation {_n(d['max_deviation'], '{:.3g}')}, "
                 f"{d['n_rhs']} right-hand sides, {d['wall_s']:.1f} s; "
                 + (f"diverged (deviation > {fw['diverged_threshold']}) at t = {d['diverged_at']:.2f} s; "
                    if d.get("diverged_at") is not None else "") + f"{esc(d['message'])}</li>"
                 for n, d in fw["designs"].items()) + "</ul>")
    for k in ("fig13", "fig14", "fig13b"):
        s.append(img(k, k))
    mj = R["mujoco"]
    s.append("<h2>MuJoCo cross-check of the actuator forces</h2>")
    if mj.get("available"):
        s.append(f"<p>mujoco {esc(str(mj['version']))}, {mj['n_samples']} samples of eq. 98; relative difference "
                 f"per sample max_i |F_mj − F_core| / max_i |F_core|, samples with KCI &lt; {mj['kci_min']} left out.</p>"
                 "<table id='mujoco'><thead><tr><th>design</th><th>max rel. difference</th><th>max abs. [N]</th>"
                 "<th>samples left out</th></tr></thead><tbody>" + "".join(
                     f"<tr><td>{esc(NAMES[n])}</td><td>{_n(v['max_rel'], '{:.2g}')}</td><td>{_n(v['max_abs_N'], '{:.2g}')}</td>"
                     f"<td>{v['n_excluded']}</td></tr>" for n, v in mj["designs"].items()) + "</tbody></table>")
    else:
        s.append(f"<p>Skipped: {esc(str(mj.get('reason')))}</p>")
    s.append("<h2>Settings and timings</h2><pre>" + esc(
        "\n".join(f"{k}: {v}" for k, v in st.items()) + "\n" +
        "\n".join(f"stage {k}: {v:.1f} s" for k, v in R["timings"].items())) + "</pre>")
    s.append("</body></html>")
    return "\n".join(s)


def render_summary(R: dict) -> str:
    st = R["settings"]
    t1 = R["table1"]
    out = ["# Reproduction summary (generated by `rpsp reproduce" + (" --quick" if st["quick"] else "") + "`)", "",
           f"Mode {'quick' if st['quick'] else 'full'}; Table I grid {t1['resolution']['n_h']}×{t1['resolution']['n_phi']}³; "
           f"sweep/optimiser grid {R['fronts']['resolution']['n_h']}×{R['fronts']['resolution']['n_phi']}³; "
           f"wall time {R['wall_s']:.1f} s. Paper values quoted as printed.", ""]
    for key, cfg in t1["configs"].items():
        out += [f"## Table I, {cfg['caption']}", "", _md_table(T1_HEAD, _table1_rows(cfg)), ""]
        if cfg["eta_note"]:
            out += [cfg["eta_note"], ""]
    out += ["## Table II (input power along eq. 98)", "", _md_table(T2_HEAD, _table2_rows(R["dynamics"])), ""]
    out += ["## Differences from the paper", ""]
    out += [f"{i + 1}. **{k}.** {v}" for i, (k, v) in enumerate(R["findings"])]
    return "\n".join(out) + "\n"
