//! The run report: one self-contained HTML page with SVG drawings — the table with every state
//! each object visited (like the paper's Fig. 1, 6, 7), the learned models with 95 % intervals
//! (like Fig. 3), the cost over pushes with the replans marked, and with `--observe camera` the
//! camera's last picture with the boxes perception found — beside `run.json`.

mod camera;

use crate::run::RunRecord;
use crate::scenario::{ObjectSpec, Pose, Scenario, Shape};
use std::fmt::Write;
use std::path::Path;

const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
    "#bcbd22", "#7f7f7f",
];

/// The files [`write`] puts in its folder.
pub const FILES: &[&str] = &["run.json", "index.html"];

/// Writes `index.html` and `run.json` into `dir`.
pub fn write(dir: &Path, scenario: &Scenario, record: &RunRecord) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("run.json", serde_json::to_string_pretty(record)?)?;
    write("index.html", html(scenario, record))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page.
pub fn html(s: &Scenario, r: &RunRecord) -> String {
    let m = &r.summary;
    let mut out = String::new();
    let _ = write!(
        out,
        r#"<!doctype html><html lang="en"><head><meta charset="utf-8"><title>taskspace run: {name}</title>
<style>
body{{font:15px/1.45 system-ui,-apple-system,Segoe UI,sans-serif;margin:2rem auto;max-width:1100px;color:#222;padding:0 1rem}}
h1{{font-size:1.5rem;margin-bottom:.2rem}} h2{{font-size:1.15rem;margin-top:2rem;border-bottom:1px solid #ddd;padding-bottom:.2rem}}
.sub{{color:#666;margin-top:0}} .cards{{display:flex;gap:.8rem;flex-wrap:wrap;margin:1rem 0}}
.card{{border:1px solid #ddd;border-radius:8px;padding:.5rem .9rem;min-width:7.5rem}} .card b{{display:block;font-size:1.3rem}}
.card span{{color:#666;font-size:.85rem}} svg{{background:#fff}} table{{border-collapse:collapse;font-size:.85rem}}
td,th{{padding:.15rem .5rem;border-bottom:1px solid #eee;text-align:right}} th:first-child,td:first-child{{text-align:left}}
.legend span{{display:inline-block;margin-right:1rem}} .sw{{display:inline-block;width:.8rem;height:.8rem;border-radius:2px;margin-right:.3rem;vertical-align:-1px}}
</style></head><body>
<h1>{name}</h1><p class="sub">{summary}</p>
<div class="cards">
<div class="card"><b>{pushes}</b><span>pushes executed ({corrections} corrections)</span></div>
<div class="card"><b>{replans}</b><span>replans</span></div>
<div class="card"><b>{c0:.3} → {c1:.3}</b><span>observed cost</span></div>
<div class="card"><b>{valid}</b><span>final state</span></div>{truth}
<div class="card"><b>{tl:.1} / {tp:.1} / {te:.1} s</b><span>learn / plan / execute</span></div>
</div>
<p>Stopped: {stop}.</p>
"#,
        name = esc(&s.name),
        summary = esc(&s.summary),
        pushes = m.pushes,
        corrections = m.corrections,
        replans = m.replans,
        c0 = m.initial_cost,
        c1 = m.final_cost,
        valid = if m.final_valid { "valid" } else { "INVALID" },
        truth = m.true_final_cost.map_or(String::new(), |c| format!(
            "\n<div class=\"card\"><b>{c:.3}</b><span>true final cost (the sim's ground truth{})</span></div>",
            if m.true_final_valid == Some(false) { ", INVALID" } else { "" }
        )),
        tl = m.learn_seconds,
        tp = m.plan_seconds,
        te = m.execute_seconds,
        stop = esc(&m.stop),
    );
    out += "<h2>The table: start (dashed), every state visited (thin), kept target (dotted), end (filled)</h2>\n";
    out += &legend(s);
    out += &table_svg(s, r);
    out +=
        "<h2>Cost over pushes: observed (solid), planned (dashed), replans marked with why</h2>\n";
    out += &cost_svg(r);
    out += "<h2>Learned models: mean displacement per push, bars ±1.96σ (95 % of pushes)</h2>\n";
    out += &models_svg(r);
    if let Some(snapshot) = &r.snapshot {
        out += "<h2>The camera's last picture: the long-axis box of each blob perception found (green: one object, red dashed: ambiguous)</h2>\n";
        out += &camera::camera_svg(snapshot);
    }
    out += &plans_table(r);
    out += "</body></html>\n";
    out
}

fn legend(s: &Scenario) -> String {
    let mut out = String::from("<p class=\"legend\">");
    for (i, o) in s.objects.iter().enumerate() {
        let color = if o.movable {
            PALETTE[i % PALETTE.len()]
        } else {
            "#888"
        };
        let _ = write!(
            out,
            "<span><i class=\"sw\" style=\"background:{color}\"></i>{}</span>",
            esc(&o.id)
        );
    }
    out + "</p>\n"
}

struct Frame {
    x0: f64,
    y1: f64,
    scale: f64,
}

impl Frame {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.x0) * self.scale + 20.0,
            (self.y1 - y) * self.scale + 20.0,
        )
    }
}

fn outline(f: &Frame, o: &ObjectSpec, p: &Pose, style: &str) -> String {
    let pts: Vec<[f64; 2]> = match &o.shape {
        Shape::Disk { radius } => {
            let (cx, cy) = f.px(p.x, p.y);
            // A radius line shows the disk's orientation.
            let (ex, ey) = f.px(p.x + radius * p.theta.cos(), p.y + radius * p.theta.sin());
            return format!(
                "<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{:.1}\" {style}/><line x1=\"{cx:.1}\" y1=\"{cy:.1}\" x2=\"{ex:.1}\" y2=\"{ey:.1}\" {style} fill=\"none\"/>",
                radius * f.scale
            );
        }
        Shape::Box { length, width } => {
            let (l, w) = (length / 2.0, width / 2.0);
            vec![[-l, -w], [l, -w], [l, w], [-l, w]]
        }
        Shape::Polygon { points } => points.clone(),
    };
    let (s, c) = p.theta.sin_cos();
    let d: Vec<String> = pts
        .iter()
        .map(|q| {
            let (x, y) = f.px(p.x + c * q[0] - s * q[1], p.y + s * q[0] + c * q[1]);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    format!("<polygon points=\"{}\" {style}/>", d.join(" "))
}

fn table_svg(s: &Scenario, r: &RunRecord) -> String {
    let t = s.table;
    let scale = 900.0 / (t.x_max - t.x_min).max(1e-9);
    let f = Frame {
        x0: t.x_min,
        y1: t.y_max,
        scale,
    };
    let (w, h) = (
        (t.x_max - t.x_min) * scale + 40.0,
        (t.y_max - t.y_min) * scale + 40.0,
    );
    let mut out = format!(
        "<svg viewBox=\"0 0 {w:.0} {h:.0}\" width=\"100%\" role=\"img\" aria-label=\"table\">"
    );
    let _ = write!(
        out,
        "<rect x=\"20\" y=\"20\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#f6f1e7\" stroke=\"#8a7a5c\" stroke-width=\"2\"/>",
        w - 40.0,
        h - 40.0
    );
    for (i, o) in s.objects.iter().enumerate() {
        if !o.movable {
            out += &outline(&f, o, &o.pose, "fill=\"#999\" stroke=\"#555\"");
            continue;
        }
        let color = PALETTE[i % PALETTE.len()];
        let start = r.initial_observed_poses.get(&o.id).unwrap_or(&o.pose);
        out += &outline(
            &f,
            o,
            start,
            &format!(
                "fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" stroke-dasharray=\"6 4\""
            ),
        );
        let mut last = *start;
        for step in &r.steps {
            let Some(p) = step.observed.get(&o.id) else {
                continue;
            };
            if (p.x - last.x).hypot(p.y - last.y) > 1e-4 || (p.theta - last.theta).abs() > 1e-3 {
                let style = format!(
                    "fill=\"none\" stroke=\"{color}\" stroke-width=\"0.8\" stroke-opacity=\"0.45\""
                );
                out += &outline(&f, o, p, &style);
                last = *p;
            }
        }
        if let Some(target) = r.target_poses.get(&o.id) {
            out += &outline(
                &f,
                o,
                target,
                &format!(
                    "fill=\"none\" stroke=\"{color}\" stroke-width=\"1.5\" stroke-dasharray=\"1 3\""
                ),
            );
        }
        let end = r.final_observed_poses.get(&o.id).unwrap_or(start);
        out += &outline(
            &f,
            o,
            end,
            &format!(
                "fill=\"{color}\" fill-opacity=\"0.25\" stroke=\"{color}\" stroke-width=\"2.2\""
            ),
        );
        let (lx, ly) = f.px(end.x, end.y);
        let _ = write!(
            out,
            "<text x=\"{lx:.1}\" y=\"{ly:.1}\" font-size=\"12\" text-anchor=\"middle\" fill=\"#222\">{}</text>",
            esc(&o.id)
        );
    }
    out + "</svg>\n"
}

fn cost_svg(r: &RunRecord) -> String {
    let (w, h, pad) = (900.0, 260.0, 45.0);
    let mut costs = vec![r.summary.initial_cost];
    costs.extend(r.steps.iter().map(|s| s.observed_cost));
    let planned: Vec<f64> = r.steps.iter().map(|s| s.planned_cost).collect();
    let (lo, hi) = costs
        .iter()
        .chain(planned.iter().filter(|c| c.is_finite()))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
            (a.min(*c), b.max(*c))
        });
    let span = (hi - lo).max(1e-9);
    let n = (costs.len() - 1).max(1) as f64;
    let x = |i: f64| pad + i / n * (w - 2.0 * pad);
    let y = |c: f64| h - pad - (c - lo) / span * (h - 2.0 * pad);
    let mut out =
        format!("<svg viewBox=\"0 0 {w} {h}\" width=\"100%\" role=\"img\" aria-label=\"cost\">");
    let _ = write!(
        out,
        "<line x1=\"{pad}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#999\"/><line x1=\"{pad}\" y1=\"{pad}\" x2=\"{pad}\" y2=\"{}\" stroke=\"#999\"/>",
        h - pad,
        w - pad,
        h - pad,
        h - pad
    );
    for (k, p) in r.plans.iter().enumerate().skip(1) {
        let px = x(p.after_pushes as f64);
        let _ = write!(
            out,
            "<line x1=\"{px:.1}\" y1=\"{pad}\" x2=\"{px:.1}\" y2=\"{}\" stroke=\"#d62728\" stroke-dasharray=\"4 3\"/><text x=\"{:.1}\" y=\"{}\" font-size=\"11\" fill=\"#d62728\">{k}: {}</text>",
            h - pad,
            px + 3.0,
            pad + 12.0 * (1 + k % 3) as f64,
            esc(&p.why)
        );
    }
    let planned_pts: Vec<String> = planned
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_finite())
        .map(|(i, c)| format!("{:.1},{:.1}", x((i + 1) as f64), y(*c)))
        .collect();
    let _ = write!(
        out,
        "<polyline points=\"{}\" fill=\"none\" stroke=\"#ff7f0e\" stroke-width=\"1.2\" stroke-dasharray=\"3 2\"><title>planned cost</title></polyline>",
        planned_pts.join(" ")
    );
    let pts: Vec<String> = costs
        .iter()
        .enumerate()
        .map(|(i, c)| format!("{:.1},{:.1}", x(i as f64), y(*c)))
        .collect();
    let _ = write!(
        out,
        "<polyline points=\"{}\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\"/>",
        pts.join(" ")
    );
    let _ = write!(
        out,
        "<text x=\"{pad}\" y=\"{}\" font-size=\"11\">{hi:.3}</text><text x=\"4\" y=\"{}\" font-size=\"11\">{lo:.3}</text><text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"end\">pushes: {}</text>",
        pad - 6.0,
        h - pad,
        w - pad,
        h - pad + 18.0,
        costs.len() - 1
    );
    out + "</svg>\n"
}

/// A model's Gaussian per primitive, by name.
type ModelTable = std::collections::BTreeMap<String, crate::scenario::GaussianSpec>;

/// The primitives' names, in the paper's order (Fig. 5): the report's columns.
fn primitive_names() -> impl Iterator<Item = &'static str> {
    taskspace_domain::Primitive::ALL
        .into_iter()
        .map(|p| p.name())
}

/// The three components of a displacement, with the unit each is drawn in.
const COMPONENTS: [(&str, f64); 3] = [
    ("dx mm", 1e3),
    ("dy mm", 1e3),
    ("dθ deg", 180.0 / std::f64::consts::PI),
];

/// Colours of the three components' bars.
const COMPONENT_COLOURS: [&str; 3] = ["#1f77b4", "#2ca02c", "#ff7f0e"];

/// Standard deviation of component `k` of `g` (from its covariance, else its std).
fn std_of(g: &crate::scenario::GaussianSpec, k: usize) -> f64 {
    g.covariance
        .map_or(g.std.map_or(0.0, |s| s[k]), |c| c[k][k].max(0.0).sqrt())
}

/// The models as bars — one row per object (then per class), one column per primitive, a bar
/// per component with its 95 % interval, one scale per component across all models.
fn models_svg(r: &RunRecord) -> String {
    let mut rows: Vec<(String, &ModelTable)> = r
        .models
        .objects
        .iter()
        .map(|(k, v)| (k.clone(), v))
        .collect();
    rows.extend(
        r.models
            .classes
            .iter()
            .map(|(k, v)| (format!("class {k}"), v)),
    );
    let (cw, ch, label) = (125.0, 74.0, 110.0);
    let (w, h) = (label + cw * 6.0, 30.0 + ch * rows.len() as f64 + 10.0);
    let mut maxes = [1e-9f64; 3];
    for g in rows.iter().flat_map(|(_, t)| t.values()) {
        for (k, (_, u)) in COMPONENTS.iter().enumerate() {
            maxes[k] = maxes[k].max((g.mean[k].abs() + 1.96 * std_of(g, k)) * u);
        }
    }
    let mut out =
        format!("<svg viewBox=\"0 0 {w} {h}\" width=\"100%\" role=\"img\" aria-label=\"models\">");
    for (j, p) in primitive_names().enumerate() {
        let _ = write!(
            out,
            "<text x=\"{:.1}\" y=\"18\" font-size=\"12\" text-anchor=\"middle\" font-weight=\"600\">{p}</text>",
            label + cw * (j as f64 + 0.5)
        );
    }
    for (i, (name, table)) in rows.iter().enumerate() {
        let mid = 30.0 + ch * i as f64 + ch / 2.0;
        let n = table.values().map(|g| g.samples).max().unwrap_or(0);
        let _ = write!(
            out,
            "<text x=\"4\" y=\"{mid:.1}\" font-size=\"12\">{}</text><text x=\"4\" y=\"{:.1}\" font-size=\"10\" fill=\"#777\">n ≤ {n}</text>",
            esc(name),
            mid + 13.0
        );
        for (j, p) in primitive_names().enumerate() {
            let Some(g) = table.get(p) else { continue };
            let x0 = label + cw * j as f64;
            let _ = write!(
                out,
                "<line x1=\"{:.1}\" y1=\"{mid:.1}\" x2=\"{:.1}\" y2=\"{mid:.1}\" stroke=\"#ccc\"/>",
                x0 + 6.0,
                x0 + cw - 6.0
            );
            for (k, max) in maxes.iter().enumerate() {
                let scale = (ch / 2.0 - 8.0) / max;
                let bar = Bar {
                    x: x0 + 14.0 + k as f64 * 36.0,
                    mid,
                    scale,
                };
                bar.draw(&mut out, g, k, &format!("{} {p}", esc(name)));
            }
        }
    }
    let _ = writeln!(
        out,
        "</svg><p class=\"legend\"><span><i class=\"sw\" style=\"background:#1f77b4\"></i>dx (mm, max {:.0})</span><span><i class=\"sw\" style=\"background:#2ca02c\"></i>dy (mm, max {:.0})</span><span><i class=\"sw\" style=\"background:#ff7f0e\"></i>dθ (deg, max {:.1})</span></p>",
        maxes[0], maxes[1], maxes[2]
    );
    out
}

/// Where one component's bar goes: its left edge, the row's zero line and the scale (px per
/// unit).
struct Bar {
    x: f64,
    mid: f64,
    scale: f64,
}

impl Bar {
    /// The bar of component `k` of `g` — its mean, with the 95 % interval as a whisker —
    /// titled `what`.
    fn draw(&self, out: &mut String, g: &crate::scenario::GaussianSpec, k: usize, what: &str) {
        let (cname, unit) = COMPONENTS[k];
        let (mid, scale, bx) = (self.mid, self.scale, self.x);
        let v = g.mean[k] * unit;
        let half = 1.96 * std_of(g, k) * unit;
        let (top, bottom) = if v >= 0.0 {
            (mid - v * scale, mid)
        } else {
            (mid, mid - v * scale)
        };
        let color = COMPONENT_COLOURS[k];
        let (e1, e2) = (mid - (v + half) * scale, mid - (v - half) * scale);
        let _ = write!(
            out,
            "<rect x=\"{bx:.1}\" y=\"{top:.1}\" width=\"22\" height=\"{:.1}\" fill=\"{color}\" fill-opacity=\"0.75\"><title>{what} {cname}: {v:.2} ± {half:.2}</title></rect><line x1=\"{:.1}\" y1=\"{e1:.1}\" x2=\"{:.1}\" y2=\"{e2:.1}\" stroke=\"#222\"/>",
            (bottom - top).max(0.5),
            bx + 11.0,
            bx + 11.0
        );
    }
}

fn plans_table(r: &RunRecord) -> String {
    let mut out = String::from(
        "<h2>Plans</h2><table><tr><th>plan</th><th>after pushes</th><th>why</th><th>status</th><th>stop</th><th>pushes</th><th>predicted cost</th><th>reliability</th><th>switched target</th><th>planning s</th></tr>",
    );
    for (i, p) in r.plans.iter().enumerate() {
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{:.3}</td></tr>",
            i + 1,
            p.after_pushes,
            esc(&p.why),
            esc(&p.status),
            esc(&p.reason),
            p.pushes,
            p.predicted_cost,
            p.reliability
                .map_or("–".to_string(), |r| format!("{:.0} %", 100.0 * r)),
            if p.switched_target { "yes" } else { "no" },
            p.seconds
        );
    }
    out + "</table>\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{PlanRecord, StepRecord, Summary};
    use crate::scenario::{GaussianSpec, ModelsFile};
    use std::collections::BTreeMap;

    /// Two plates (one with a hostile id) and a wall, as a scenario file gives them.
    fn scenario() -> Scenario {
        Scenario::from_json(
            r#"{"format": "tabletop-scenario/1", "name": "two <plates>", "summary": "a & b",
                "table": {"x_min": 0, "x_max": 1, "y_min": 0, "y_max": 0.5},
                "objects": [
                  {"id": "a", "class": "plate", "shape": {"disk": {"radius": 0.1}},
                   "pose": {"x": 0.2, "y": 0.2, "theta": 0}, "movable": true},
                  {"id": "<script>", "class": "plate", "shape": {"disk": {"radius": 0.1}},
                   "pose": {"x": 0.6, "y": 0.2, "theta": 0}, "movable": true},
                  {"id": "wall", "class": "wall", "shape": {"box": {"length": 0.1, "width": 0.4}},
                   "pose": {"x": 0.9, "y": 0.25, "theta": 0}, "movable": false}],
                "objective": {"terms": [{"kind": "spread", "select": ["class:plate"], "weight": 1}]}}"#,
            "test",
        )
        .unwrap()
    }

    fn pose(x: f64) -> Pose {
        Pose {
            x,
            y: 0.2,
            theta: 0.0,
        }
    }

    fn plan(why: &str, after: usize) -> PlanRecord {
        PlanRecord {
            after_pushes: after,
            why: why.into(),
            status: "EXACT_SOLUTION".into(),
            reason: "TARGET_COST".into(),
            pushes: 2,
            predicted_cost: -1.0,
            switched_target: false,
            reliability: Some(0.5),
            reliability_tolerance: Some(0.1),
            candidates: 3,
            peak_cost: 0.0,
            refused: None,
            kept_over_switch: false,
            culprits: Vec::new(),
            seconds: 0.01,
        }
    }

    /// `a` is pushed twice (to 0.15, then 0.1), `<script>` not at all; one replan after the first
    /// push; one model for `a` with two primitives.
    fn record() -> RunRecord {
        let at = |xa: f64| {
            BTreeMap::from([
                ("a".to_string(), pose(xa)),
                ("<script>".to_string(), pose(0.6)),
            ])
        };
        let step = |xa: f64, cost: f64, replan: bool| StepRecord {
            from_plan: 0,
            object: "a".into(),
            primitive: "push-x".into(),
            fraction: 1.0,
            predicted: pose(xa),
            planned_cost: cost,
            observed: at(xa),
            observed_cost: cost,
            drift: 0.001,
            turn_error: 0.0,
            replan,
            correction: false,
        };
        let g = |dx: f64| GaussianSpec {
            mean: [dx, 0.0, 0.0],
            std: Some([0.002, 0.001, 0.01]),
            covariance: None,
            samples: 7,
        };
        RunRecord {
            camera: None,
            final_true_poses: None,
            snapshot: None,
            summary: Summary {
                true_final_cost: None,
                true_final_valid: None,
                scenario: "two <plates>".into(),
                pushes: 2,
                replans: 1,
                corrections: 1,
                initial_cost: 0.0,
                final_cost: -1.0,
                target_cost: -1.0,
                final_valid: true,
                learn_pushes: 0,
                learn_seconds: 0.0,
                plan_seconds: 0.02,
                execute_seconds: 0.01,
                stop: "converged <now>".into(),
                stop_rule: "converged".into(),
                retreat_pushes: 0,
            },
            initial_observed_poses: at(0.2),
            final_observed_poses: at(0.1),
            target_poses: at(0.1),
            steps: vec![step(0.15, -0.5, true), step(0.1, -1.0, false)],
            plans: vec![plan("first", 0), plan("drift", 1)],
            models: ModelsFile {
                objects: BTreeMap::from([(
                    "a".to_string(),
                    BTreeMap::from([
                        ("push+x".to_string(), g(0.05)),
                        ("push-x".to_string(), g(-0.05)),
                    ]),
                )]),
                classes: BTreeMap::new(),
            },
        }
    }

    #[test]
    fn every_text_from_the_files_is_escaped() {
        let page = html(&scenario(), &record());
        assert!(
            !page.contains("<script>") && !page.contains("<plates>") && !page.contains("<now>")
        );
        assert!(page.contains("&lt;script&gt;") && page.contains("two &lt;plates&gt;"));
        assert!(page.contains("a &amp; b") && page.contains("converged &lt;now&gt;"));
        assert!(page.contains("<b>2</b><span>pushes executed (1 corrections)</span>"));
    }

    #[test]
    fn the_table_draws_start_target_end_and_each_state_visited() {
        let svg = table_svg(&scenario(), &record());
        let dashed = svg.matches("stroke-dasharray=\"6 4\"").count();
        let dotted = svg.matches("stroke-dasharray=\"1 3\"").count();
        let filled = svg.matches("fill-opacity=\"0.25\"").count();
        let visited = svg.matches("stroke-opacity=\"0.45\"").count();
        // Each movable object's start, target and end (a disk is drawn as a circle and its
        // orientation line, both in the style).
        assert_eq!((dashed, dotted, filled), (4, 4, 4));
        // `a` visited two states; `<script>` never moved, so none.
        assert_eq!(visited, 2 * 2);
        assert_eq!(svg.matches("fill=\"#999\"").count(), 1, "the wall, in grey");
    }

    #[test]
    fn the_cost_curve_marks_each_replan_with_why() {
        let svg = cost_svg(&record());
        assert_eq!(svg.matches("stroke=\"#d62728\"").count(), 1, "one replan");
        assert!(svg.contains(">1: drift</text>"));
        assert!(svg.contains("pushes: 2"));
        // The observed curve: the start and one point per push.
        let observed = svg
            .split("stroke=\"#1f77b4\"")
            .next()
            .and_then(|s| s.rsplit("points=\"").next())
            .and_then(|s| s.split('"').next())
            .unwrap();
        assert_eq!(observed.split_whitespace().count(), 3, "{observed}");
    }

    #[test]
    fn each_model_bar_carries_its_mean_and_95_percent_interval() {
        let svg = models_svg(&record());
        // Two primitives of one model, three components each.
        assert_eq!(svg.matches("<rect ").count(), 6);
        // push+x's dx: 50 mm ± 1.96 × 2 mm.
        assert!(svg.contains("a push+x dx mm: 50.00 ± 3.92"), "{svg}");
        assert!(svg.contains("a push-x dx mm: -50.00 ± 3.92"));
    }

    #[test]
    fn the_plans_table_has_a_row_per_plan() {
        let t = plans_table(&record());
        assert_eq!(t.matches("<tr><td>").count(), 2);
        assert!(t.contains("<td>drift</td>") && t.contains("50 %"));
    }
}
