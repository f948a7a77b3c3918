//! `hybridcam eval --report DIR`: a self-contained HTML page (no scripts, no network: tables and
//! inline SVG) for people who would rather look than read, with the evaluation's JSON beside it.
//!
//! The page shows the three confusion matrices (omni, PTZ-only, hybrid) of the same objects as
//! heat-map tables (cell shade = share of the true class's row, so rows of different sizes
//! compare), and — when a target class was followed — the follow figures per lead law as a bar
//! plot (on-target ratio, on-target after acquisition, mean fill).

use crate::class::ObjectClass;
use crate::eval::confusion::ConfusionReport;
use crate::lockstep::hybrid_eval::FollowReport;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors writing the report.
#[derive(Debug, Error)]
pub enum ReportError {
    #[error("eval report: {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("eval report: JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// One confusion matrix with its title and the objects sent to the wrong SVM (PTZ routes).
#[derive(Debug, Clone, Serialize)]
pub struct MatrixSection {
    pub title: String,
    pub report: ConfusionReport,
    pub wrong_svm: Option<u64>,
}

/// The follow figures of one lead law.
#[derive(Debug, Clone, Serialize)]
pub struct LeadRun {
    pub lead: String,
    pub follow: FollowReport,
}

/// Everything the page shows.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReportPage {
    pub scenario: String,
    pub seed: u64,
    pub seconds: f64,
    /// Followed class and whether the follow job zoomed (`None`: no following).
    pub target_class: Option<ObjectClass>,
    pub follow_zoom: bool,
    pub matrices: Vec<MatrixSection>,
    pub leads: Vec<LeadRun>,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// White → blue by `share` in [0, 1]; text turns white on dark cells.
fn heat(share: f64) -> (String, &'static str) {
    let s = share.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * s).round() as u8;
    (format!("rgb({},{},{})", lerp(247.0, 8.0), lerp(251.0, 69.0), lerp(255.0, 148.0)), if s > 0.5 { "#fff" } else { "#111" })
}

fn matrix_table(out: &mut String, m: &MatrixSection) {
    let r = &m.report;
    let _ = write!(out, "<section class=\"matrix\"><h2>{}</h2><p>accuracy <b>{:.1} %</b> ({} of {} objects classified", esc(&m.title), 100.0 * r.accuracy, r.classified, r.total);
    if let Some(w) = m.wrong_svm {
        let _ = write!(out, ", {w} sent to the wrong SVM");
    }
    out.push_str(")</p><table><thead><tr><th>true \\ predicted</th>");
    for c in ObjectClass::ALL {
        let _ = write!(out, "<th>{}</th>", c.name());
    }
    out.push_str("<th>unclassified</th><th>recall</th></tr></thead><tbody>");
    for (i, c) in ObjectClass::ALL.iter().enumerate() {
        let row_total: u64 = r.confusion[i].iter().sum::<u64>() + r.unclassified[i];
        let _ = write!(out, "<tr><th>{}</th>", c.name());
        for n in r.confusion[i].iter().copied().chain([r.unclassified[i]]) {
            let share = if row_total == 0 { 0.0 } else { n as f64 / row_total as f64 };
            let (bg, fg) = heat(share);
            let _ = write!(out, "<td style=\"background:{bg};color:{fg}\" title=\"{:.0} % of the row\">{n}</td>", 100.0 * share);
        }
        let recall = if row_total == 0 { "–".to_string() } else { format!("{:.1} %", 100.0 * r.confusion[i][i] as f64 / row_total as f64) };
        let _ = write!(out, "<td class=\"recall\">{recall}</td></tr>");
    }
    out.push_str("</tbody></table></section>");
}

/// Grouped bars: per lead law, on-target, on-target after acquisition, on-target per current
/// object (identity switches credited) and mean fill (0–1).
fn lead_plot(out: &mut String, leads: &[LeadRun]) {
    const SERIES: [(&str, &str); 4] =
        [("on target", "#1f77b4"), ("after acquisition", "#9ecae1"), ("per current object", "#2ca02c"), ("mean fill", "#ff7f0e")];
    let (w, h, left, top, bottom) = (820.0, 340.0, 50.0, 20.0, 60.0);
    let plot_h = h - top - bottom;
    let group_w = (w - left - 10.0) / leads.len().max(1) as f64;
    let bar_w = group_w * 0.8 / SERIES.len() as f64;
    let _ = write!(out, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" role=\"img\" aria-label=\"follow figures per lead law\">");
    for k in 0..=5 {
        let v = k as f64 / 5.0;
        let y = top + plot_h * (1.0 - v);
        let _ = write!(out, "<line x1=\"{left}\" x2=\"{}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/><text x=\"{}\" y=\"{:.1}\" font-size=\"11\" text-anchor=\"end\">{v:.1}</text>", w - 10.0, left - 6.0, y + 4.0);
    }
    for (g, run) in leads.iter().enumerate() {
        let x0 = left + group_w * g as f64 + group_w * 0.1;
        let f = &run.follow;
        for (s, (&(name, colour), v)) in SERIES.iter().zip([f.on_target_ratio, f.on_target_ratio_after_acquisition, f.on_target_ratio_current_object, f.mean_fill]).enumerate() {
            let v = v.clamp(0.0, 1.0);
            let (x, bh) = (x0 + bar_w * s as f64, plot_h * v);
            let _ = write!(
                out,
                "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{bh:.1}\" fill=\"{colour}\"><title>{} {name}: {v:.3}</title></rect><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"11\" text-anchor=\"middle\">{v:.2}</text>",
                top + plot_h - bh,
                bar_w - 2.0,
                esc(&run.lead),
                x + bar_w / 2.0 - 1.0,
                top + plot_h - bh - 4.0
            );
        }
        let _ = write!(out, "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"13\" text-anchor=\"middle\">{} ({} frames)</text>", x0 + group_w * 0.4, top + plot_h + 18.0, esc(&run.lead), f.frames);
    }
    for (s, (name, colour)) in SERIES.iter().enumerate() {
        let x = left + 170.0 * s as f64;
        let _ = write!(out, "<rect x=\"{x}\" y=\"{}\" width=\"12\" height=\"12\" fill=\"{colour}\"/><text x=\"{}\" y=\"{}\" font-size=\"12\">{name}</text>", h - 22.0, x + 16.0, h - 12.0);
    }
    out.push_str("</svg>");
}

/// The page as HTML (module docs).
pub fn render_html(page: &EvalReportPage) -> String {
    let mut out = String::with_capacity(16_384);
    out.push_str("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>hybridcam eval</title><style>");
    out.push_str(
        "body{font-family:system-ui,sans-serif;margin:24px;color:#111;max-width:1100px}h1{font-size:22px}h2{font-size:17px;margin:8px 0}\
         .matrices{display:flex;flex-wrap:wrap;gap:12px 24px}table{border-collapse:collapse;font-size:13px}\
         th,td{border:1px solid #ccc;padding:5px 8px;text-align:center}thead th{background:#f0f0f0}\
         td.recall{background:#fafafa}p{margin:4px 0 8px}table.follow td,table.follow th{text-align:right}",
    );
    out.push_str("</style></head><body><h1>hybridcam evaluation</h1>");
    let _ = write!(out, "<p>scenario <code>{}</code>, seed {}, {} simulated seconds. Data: <a href=\"eval.json\">eval.json</a>.</p>", esc(&page.scenario), page.seed, page.seconds);
    out.push_str("<h2>Classification of the same objects</h2><p>Rows: true class; cell shade: share of the row.</p><div class=\"matrices\">");
    for m in &page.matrices {
        matrix_table(&mut out, m);
    }
    out.push_str("</div>");
    match page.target_class {
        Some(c) if !page.leads.is_empty() => {
            let _ = write!(out, "<h2>Following {}s ({}) per lead law</h2>", c.name(), if page.follow_zoom { "with zoom" } else { "zoom off" });
            out.push_str("<p>On target: share of following frames whose target's true centre lies in the middle half of the PTZ frame. After acquisition: without each job's frames before its target was first on target. Per current object: each frame's target is the object the followed track is on in that frame (omni identity switches credited). Fill: target height / frame height. Centre offset: mean distance of the current object's box centre from the frame centre, in half frames, over the frames its box lies wholly inside the frame (the lead's own measure; lower is better). Handovers: a follow whose track was lost went on with a new track on its object; the whole follow is scored against the object it began on.</p>");
            lead_plot(&mut out, &page.leads);
            out.push_str("<table class=\"follow\"><thead><tr><th>lead</th><th>frames</th><th>on target</th><th>after acquisition</th><th>acquisition frames</th><th>identity-switch frames</th><th>per current object</th><th>centre offset (frames)</th><th>mean fill</th><th>follows (handovers)</th></tr></thead><tbody>");
            for r in &page.leads {
                let f = &r.follow;
                let _ = write!(
                    out,
                    "<tr><th>{}</th><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3} ({})</td><td>{:.3}</td><td>{} ({})</td></tr>",
                    esc(&r.lead),
                    f.frames,
                    f.on_target_ratio,
                    f.on_target_ratio_after_acquisition,
                    f.acquisition_frames,
                    f.identity_switch_frames,
                    f.on_target_ratio_current_object,
                    f.centre_offset_current_object,
                    f.centred_frames,
                    f.mean_fill,
                    f.targets,
                    f.handovers
                );
            }
            out.push_str("</tbody></table>");
        }
        _ => out.push_str("<p>No target class: following was off (give <code>--target-class</code> for the lead comparison).</p>"),
    }
    out.push_str("</body></html>\n");
    out
}

/// Writes `dir/index.html` and `dir/eval.json` (`json`: the evaluation's JSON); returns the page.
pub fn write_report(dir: &Path, page: &EvalReportPage, json: &serde_json::Value) -> Result<PathBuf, ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let json_path = dir.join("eval.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(json)?).map_err(io(&json_path))?;
    let html = dir.join("index.html");
    std::fs::write(&html, render_html(page)).map_err(io(&html))?;
    Ok(html)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::confusion::ConfusionMatrix;

    fn follow(on: f64) -> FollowReport {
        FollowReport {
            frames: 100,
            on_target_ratio: on,
            mean_fill: 0.4,
            visible_frames: 90,
            unmatched_frames: 0,
            targets: 2,
            handovers: 0,
            acquisition_frames: 10,
            on_target_ratio_after_acquisition: on * 100.0 / 90.0,
            identity_switch_frames: 0,
            on_target_ratio_current_object: on,
            centre_offset_current_object: 0.2,
            centred_frames: 50,
        }
    }

    #[test]
    fn page_holds_the_three_matrices_and_the_lead_bars() {
        let mut m = ConfusionMatrix::new();
        m.add(ObjectClass::Car, Some(ObjectClass::Car));
        m.add(ObjectClass::Car, Some(ObjectClass::Van));
        m.add(ObjectClass::Pedestrian, None);
        let sections = ["omni", "PTZ-only", "hybrid"].map(|t| MatrixSection { title: t.into(), report: m.report(), wrong_svm: (t != "omni").then_some(1) });
        let page = EvalReportPage {
            scenario: "scenarios/<x>.toml".into(),
            seed: 7,
            seconds: 12.0,
            target_class: Some(ObjectClass::Pedestrian),
            follow_zoom: true,
            matrices: sections.to_vec(),
            leads: ["paper", "delay", "none"].iter().zip([0.6, 0.9, 0.5]).map(|(l, on)| LeadRun { lead: l.to_string(), follow: follow(on) }).collect(),
        };
        let dir = std::env::temp_dir().join(format!("hybridcam-report-{}", std::process::id()));
        let html_path = write_report(&dir, &page, &serde_json::json!({ "seed": 7 })).unwrap();
        let html = std::fs::read_to_string(&html_path).unwrap();
        assert_eq!(html.matches("<section class=\"matrix\">").count(), 3);
        for t in ["<h2>omni</h2>", "<h2>PTZ-only</h2>", "<h2>hybrid</h2>", "1 sent to the wrong SVM", "scenarios/&lt;x&gt;.toml"] {
            assert!(html.contains(t), "{t} missing");
        }
        // One car row: 1 car, 1 van, half each; the pedestrian row is all unclassified.
        assert!(html.contains("title=\"50 % of the row\">1</td>") && html.contains("title=\"100 % of the row\">1</td>"));
        // Three groups of four bars, and the legend.
        assert_eq!(html.matches("<rect x=").count(), 12 + 4, "bars + legend");
        assert!(html.contains("delay on target: 0.900"));
        assert_eq!(html.matches("http").count(), 1, "nothing but the SVG namespace may name a URL");
        assert!(!html.contains("<script"), "no scripts");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
        assert_eq!(json["seed"], 7);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
