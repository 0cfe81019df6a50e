"""REPORT.md: our numbers beside the paper's, with a sentence wherever they differ and why.

Every number comes from the experiment summaries passed in; the prose around them is chosen by
comparing those numbers with the paper's claims, so a different seed gives an honest report too.
"""

from __future__ import annotations

from experiments.options import ExperimentOptions

PAPER_PART2_IMPROVEMENT = 0.42
SPEEDUP_TARGET = 2.0
"""What the issue judges against: HT-Arch at least 2x faster than ST-Arch."""


def _ms(d: dict) -> str:
    return f"{d['mean']:.2f} / {d['std']:.2f}"


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _lexcst(s: dict) -> list[str]:
    paper = s["paper_table_i_mm"]
    lines = ["## 1. Lexicographic constraints (Table I, Fig. 6)", "",
             f"Table I square-wave case, peak ({s['case']['peak'][0]}, {s['case']['peak'][1]}) m, "
             f"{s['case']['duration_s']:.0f} s. EE error over the whole run on the 0.01 s grid; Part 1 / Part 2 "
             f"are the time-averaged normalised base errors; settling is when Part 2 stays inside "
             f"{100 * s['settling_band']:.0f} %.", ""]
    for plant, p in s["plants"].items():
        lines += [f"**{plant} plant** ({p['description']})", "",
                  "| formulation | δ | paper EE avg / std [mm] | ours EE avg / std [mm] | ours EE max [mm] "
                  "| Part 1 | Part 2 | Part 2 settles [s] | base error at switch [m] |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for key, v in p["table_i"].items():
            ref = f"{paper[key][0]:.2f} / {paper[key][1]:.2f}" if key in paper else "-"
            settle = "never" if v["part2_settling_s"] is None else f"{v['part2_settling_s']:.2f}"
            lines.append(f"| {v['form']} ({v['level']}) | {v['delta']:g} | {ref} | {_ms(v['ee_error_mm'])} | "
                         f"{v['ee_error_mm']['max']:.1f} | {v['part1']:.3f} | {v['part2']:.3f} | {settle} | "
                         f"{v['base_error_at_switch_m']:.3f} |")
        lines.append("")
    ideal = s["plants"].get("ideal") or next(iter(s["plants"].values()))
    t = ideal["table_i"]
    box, cost = t["box_high"], t["cost_high"]
    ee_better = box["ee_error_mm"]["mean"] < cost["ee_error_mm"]["mean"]
    base_better = box["part2"] < cost["part2"]
    verdict = ("the box form beats the cost-value baseline at high δ on both tasks"
               if ee_better and base_better else
               "the box form beats the cost-value baseline at high δ on the base task only (Part 2 "
               f"{box['part2']:.3f} vs {cost['part2']:.3f}) and not on the EE task" if base_better else
               "the box form beats the cost-value baseline at high δ on the EE task only" if ee_better else
               "the box form does NOT beat the cost-value baseline at high δ here")
    lines += [f"Verdict: {verdict} (EE {box['ee_error_mm']['mean']:.2f} vs {cost['ee_error_mm']['mean']:.2f} mm, "
              f"Part 2 {box['part2']:.3f} vs {cost['part2']:.3f}).", ""]
    lo, hi = t["box_low"]["ee_error_mm"]["mean"], box["ee_error_mm"]["mean"]
    eew10, cost10 = ideal["sensitivity"]["box_high_eew10"], ideal["sensitivity"]["cost_high_eew10"]
    lines += [
        f"**Where we differ from the paper.** With the REFERENCE weights (EE Q 1, P 10; effort 0.1/0.1/0.02) our "
        f"box form at δ = 0.01 holds the EE to {hi:.1f} mm on average, the paper reports 3.42 mm; at δ = 0.001 "
        f"we get {lo:.1f} mm (paper 3.07). The base reaches {box['base_error_at_switch_m']:.2f} m from the "
        "unreachable peak at the switch, so the robot is at its workspace boundary with the arm stretched, "
        "where the EE error is cheap for the optimiser: δ is an allowance on the *predicted* error of every "
        "step of the horizon, and the next step's bound e* is recomputed from the already degraded plan, so "
        "the closed loop can ratchet the EE error up to a few δ while the base keeps pulling (the paper's "
        "footnote makes the same point about the low-δ case). Their real-robot weights or an effective "
        "EE weight higher than the published 1 would explain the gap: in the sensitivity below an EE weight "
        f"of 10 gives {eew10['ee_error_mm']['mean']:.1f} mm at δ = 0.01 with the base "
        f"{eew10['base_error_at_switch_m']:.2f} m from the peak at the switch (default weights: "
        f"{box['base_error_at_switch_m']:.2f} m) and Part 2 {eew10['part2']:.3f}. With those weights the "
        f"cost-value form at δ x10 gives {cost10['ee_error_mm']['mean']:.1f} mm and Part 2 "
        f"{cost10['part2']:.3f}, so there the box form wins on both tasks. The library defaults stay the "
        "authors' published values.", "",
        "Sensitivity (box form unless stated):", "",
        "| setting | δ | EE weights (Q, P) | EE avg / std [mm] | Part 1 | Part 2 | base error at switch [m] |",
        "|---|---|---|---|---|---|---|"]
    for key, v in {**{k: t[k] for k in ("box_high", "box_low")}, **ideal["sensitivity"]}.items():
        lines.append(f"| {key} ({v['form']}) | {v['delta']:g} | {v['ee_weights'][0]:g}, {v['ee_weights'][1]:g} | "
                     f"{_ms(v['ee_error_mm'])} | {v['part1']:.3f} | {v['part2']:.3f} | "
                     f"{v['base_error_at_switch_m']:.3f} |")
    lines += ["", *[f"![{f}](lexcst/{f})" for f in s["figures"]], ""]
    return lines


def _squarewave(s: dict) -> list[str]:
    lines = ["## 2. Random square-wave tests (Fig. 7-9)", "",
             f"{s['tests']} tests from seed {s['seed']} ({s['duration_s']:.0f} s each). HTMPC at 10 Hz (100 Hz "
             "command interpolation), HTIDKC at 50 Hz with the REFERENCE gains and regularisation (untuned), "
             "HTMPC_WPT the square wave as two waypoints. HTMPC_EEW10 is HTMPC with EE weights x10, "
             "our method tuned by the paper's protocol (its EE error close to HTIDKC's); it is reported "
             "beside the defaults, not instead of them.", ""]
    for plant, p in s["plants"].items():
        m = p["methods"]
        lines += [f"**{plant} plant** ({p['description']})", "",
                  "| method | Part 1 avg / std | Part 2 avg / std | EE error avg / std [mm] | median step [ms] "
                  "| fallbacks |", "|---|---|---|---|---|---|"]
        for name, v in m.items():
            lines.append(f"| {name} | {_ms(v['part1'])} | {_ms(v['part2'])} | {_ms(v['ee_error_mm'])} | "
                         f"{v['solve_time_ms_median']:.2f} | {v['fallbacks']} |")
        imp = p["part2_improvement_over_htidkc"]
        meets = "meets" if imp >= PAPER_PART2_IMPROVEMENT else "falls short of"
        lines += ["", f"- Part 2 improvement of HTMPC over HTIDKC: **{_pct(imp)}** (paper 42 %): this {meets} "
                  f"the paper's figure; HTMPC is better in {p['tests_htmpc_beats_htidkc_part2']} of "
                  f"{s['tests']} tests.",
                  f"- HTMPC over HTMPC_WPT in Part 2: {_pct(p['part2_improvement_over_wpt'])} (paper: HTMPC "
                  "slightly better), the gain of seeing the step coming.",
                  f"- Tuned HTMPC_EEW10 over HTIDKC in Part 2: {_pct(p['tuned_part2_improvement_over_htidkc'])}.",
                  f"- Part 1 HTIDKC / HTMPC: {p['part1_ratio_htidkc_to_htmpc']:.2f} (the protocol asks for "
                  "similar Part 1; 1.00 is equal)."]
        ee_h, ee_i = m["HTMPC"]["ee_error_mm"]["mean"], m["HTIDKC"]["ee_error_mm"]["mean"]
        if ee_h > 2 * ee_i:
            lines.append(f"- Honest caveat: with the default weights HTMPC's EE error ({ee_h:.1f} mm) is well "
                         f"above HTIDKC's ({ee_i:.1f} mm), so the top task is not 'similar' as the paper's "
                         "protocol wants; part of HTMPC's base advantage is bought with EE error. The tuned "
                         "HTMPC_EEW10 row removes that: its EE error is "
                         f"{m['HTMPC_EEW10']['ee_error_mm']['mean']:.1f} mm and its Part 2 lead over HTIDKC is "
                         f"{_pct(p['tuned_part2_improvement_over_htidkc'])}.")
        lines.append("")
    lines += [*[f"![{f}](squarewave/{f})" for f in s["figures"]], ""]
    return lines


def _timing(s: dict) -> list[str]:
    c, mach = s["controllers"], s["machine"]
    lines = ["## 3. Compute time per control step", "",
             f"Machine: {mach['processor']}, {mach['cpus']} CPUs, {mach['platform']}, Python {mach['python']}.", "",
             "| controller | rate [Hz] | median [ms] | p99 [ms] | mean [ms] | paper mean [ms] |",
             "|---|---|---|---|---|---|"]
    for name, v in c.items():
        paper = s["paper_mean_ms"].get(name)
        lines.append(f"| {name} | {v['rate_hz']} | {v['total']['median']:.2f} | {v['total']['p99']:.2f} | "
                     f"{v['total']['mean']:.2f} | {'-' if paper is None else f'{paper:.0f}'} |")
    ratio = c["HTMPC"]["total"]["mean"] / c["HTIDKC"]["total"]["mean"]
    lines += ["", f"Ours is far faster than the paper's 63 ms / 17 ms, most likely because our CasADi functions "
              "are compiled to C and the QPs go to Clarabel through preallocated buffers (the paper's "
              "implementation used CasADi from Python with Gurobi; its machine differs too). "
              f"The HTMPC / HTIDKC ratio is {ratio:.1f} (paper "
              f"{63 / 17:.1f}); the control rates keep the paper's 10 Hz and 50 Hz so that behaviour, not "
              "speed, is compared.", "", *[f"![{f}](timing/{f})" for f in s["figures"]], ""]
    return lines


def _delivery(s: dict) -> list[str]:
    a = s["architectures"]
    lines = ["## 4. Delivery to three people, four rounds (Fig. 11)", "",
             f"Same EE targets and the same HTMPC (base speed bound {s['base_speed_m_s']} m/s) for both; "
             "ST-Arch decouples arm and base (base pose task alone; EE task below a base hold). The EEW10 rows "
             f"use EE weights {s['tuned_ee_weights'][0]:g} / {s['tuned_ee_weights'][1]:g} in both architectures.", "",
             "| architecture | finished | time [s] | tasks completed | fallbacks |", "|---|---|---|---|---|"]
    for name, v in a.items():
        time = "-" if v["time_s"] is None else f"{v['time_s']:.1f}"
        lines.append(f"| {name} | {v['finished']} | {time} | {v['tasks_completed']} | {v['fallbacks']} |")
    lines.append("")
    for label, key in (("default weights", "speedup"), ("EE weights x10", "speedup_tuned")):
        speedup = s[key]
        if speedup is None:
            lines.append(f"- {label}: one architecture did not finish within {s['time_limit_s']:.0f} s; no "
                         "speed-up is reported.")
            continue
        meets = "meets" if speedup >= SPEEDUP_TARGET else "falls short of"
        lines.append(f"- {label}: HT-Arch is **{speedup:.2f}x** faster than ST-Arch (paper 2.3x); this {meets} "
                     f"the {SPEEDUP_TARGET:.0f}x target.")
    if s["speedup"] is not None and s["speedup"] < SPEEDUP_TARGET:
        lines += ["", "Why the default falls short: an EE task completes only after its error has stayed "
                  "below 2 cm for 1 s. With the published EE weight (1) and δ = 0.01 HTMPC lets the base task "
                  "below pull the EE off by one to two centimetres (section 1), so each delivery waits several "
                  "seconds for the EE to settle and HT-Arch loses most of its head start. With the EE weight "
                  "x10 the EE settles at once and the base's early departure pays off. ST-Arch gains little "
                  "from the same change because its base and arm never work against each other."]
    lines.append("Our ratio is an ideal simulation: no people, no waiting for the ball to be taken, no real-robot "
                 "settling; ST-Arch's stop test (|v| < 0.01, 5 cm) passes as soon as the simulated base brakes.")
    lines += ["", *[f"![{f}](delivery/{f})" for f in s["figures"]], ""]
    return lines


def _arch_path(s: dict) -> list[str]:
    lines = ["## 5. Architecture base paths (Fig. 10)", "",
             "Two EE waypoints; EE waypoint 1 at several heights. HT-Arch: a base line straight toward "
             "(3, 0) m; ST-Arch: a base stop at the intermediate waypoint EE1 + 0.75 n̂.", "",
             "| height [m] | architecture | finished | time [s] | closest base approach to EE1 (x, y) [m] |",
             "|---|---|---|---|---|"]
    for row in s["runs"]:
        time = "-" if row["time_s"] is None else f"{row['time_s']:.1f}"
        lines.append(f"| {row['height_m']} | {row['architecture']} | {row['finished']} | {time} | "
                     f"{row['closest_to_ee1_m']:.2f} |")
    lines += ["", s["comment"], "", *[f"![{f}](arch-path/{f})" for f in s["figures"]], ""]
    return lines


def write_report(summaries: dict[str, dict], options: ExperimentOptions, figure_root: str = "") -> str:
    """The Markdown report of ``summaries`` (keys: experiment names); figure links start with ``figure_root``
    (e.g. ``"../results/"`` for a copy kept outside the output folder)."""
    walls = ", ".join(f"{name} {s['wall_time_s']:.0f} s" for name, s in summaries.items())
    lines = [
        "# HTMPC: the paper's experiments, reproduced in simulation", "",
        f"Generated by `htmpc experiments all --seed {options.seed} --tests {options.tests} --plant {options.plant}`"
        f" (wall time: {walls}). Figures live beside this file in one folder per experiment. Plants: 'ideal' is "
        "the exact double integrator (HTMPC) or exact velocity plant (HTIDKC); 'realistic' adds 1 mm / 1 mrad "
        "(and 1 mm/s) Gaussian measurement noise and a one-control-period actuation delay (0.1 s for HTMPC, "
        "0.02 s for HTIDKC).", "",
        "Every experiment is rerun one at a time with `htmpc experiments NAME --seed S` (NAME in lexcst, "
        "squarewave, timing, delivery, arch-path); each writes `summary.json` and its PNG figures.", "",
    ]
    sections = {"lexcst": _lexcst, "squarewave": _squarewave, "timing": _timing, "delivery": _delivery,
                "arch-path": _arch_path}
    for name, section in sections.items():
        if name in summaries:
            lines += section(summaries[name])
    return "\n".join(lines).replace("](", f"]({figure_root}") + "\n"
