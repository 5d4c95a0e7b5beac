//! `halo pareto FILE…`: controllers on the plane of fleet Δv against time
//! to 95 % coverage, one point per `halo eval --per-episode` file (its
//! medians over the seeds), one panel per fleet size; which points are on
//! the Pareto front and which dominate which. Optionally drawn to a PNG
//! (plotters, text from a system TrueType font).

use anyhow::{bail, Context};
use clap::Args;
use halo_learn::metrics::median;
use plotters::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(
    after_help = "Example (one file per controller and fleet size, same seeds):\n  \
halo eval --policy balanced --agents 3 --episodes 20 --per-episode balanced-3.jsonl\n  \
halo eval --controller baseline --set guidance.hop_time_s=1200 --agents 3 --episodes 20 --per-episode baseline-1200-3.jsonl\n  \
halo pareto *.jsonl --png pareto.png\n\n\
A point is the medians over its file's episodes of the fleet's Δv (the whole episode) and the time to \
95 % coverage (an episode that never reaches 95 % counts as its full length, and is reported). \
Its label is the file name without `-K.jsonl` / `.jsonl`; the panel is the fleet size (deputies per episode). \
Lower is better on both axes; a point is dominated when another of its panel is no worse on both and better on one."
)]
pub struct ParetoArgs {
    /// Per-episode files (`halo eval --per-episode`).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Draw the panels into this PNG.
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// TrueType font for the PNG's text (default: DejaVu Sans or Liberation Sans from /usr/share/fonts).
    #[arg(long, value_name = "TTF")]
    pub font: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

/// One controller at one fleet size.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub label: String,
    pub deputies: usize,
    pub episodes: usize,
    pub delta_v_median_mps: f64,
    pub time_to_95_median_s: f64,
    /// Episodes that never reached 95 % (counted at their full length).
    pub never_95: usize,
    /// Labels of the points of the same panel that dominate this one.
    pub dominated_by: Vec<String>,
}

fn label(path: &Path, deputies: usize) -> String {
    let stem = path
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let stem = stem.strip_suffix(".jsonl").unwrap_or(&stem);
    stem.strip_suffix(&format!("-{deputies}"))
        .unwrap_or(stem)
        .to_string()
}

/// The point of one per-episode file.
fn point(path: &Path) -> anyhow::Result<Point> {
    let eps = super::compare::read(path)?;
    let Some(first) = eps.values().next() else {
        bail!("{} holds no episode", path.display());
    };
    let deputies = first.delta_v_per_deputy_mps.len();
    if eps
        .values()
        .any(|o| o.delta_v_per_deputy_mps.len() != deputies)
    {
        bail!("{}: episodes of different fleet sizes", path.display());
    }
    let never_95 = eps
        .values()
        .filter(|o| o.milestones.time_to_95_s.is_none())
        .count();
    Ok(Point {
        label: label(path, deputies),
        deputies,
        episodes: eps.len(),
        delta_v_median_mps: median(eps.values().map(|o| o.delta_v_mps).collect()),
        time_to_95_median_s: median(
            eps.values()
                .map(|o| o.milestones.time_to_95_s.unwrap_or(o.sim_time_s))
                .collect(),
        ),
        never_95,
        dominated_by: Vec::new(),
    })
}

/// Fill in `dominated_by` within each fleet size.
pub fn mark_dominated(points: &mut [Point]) {
    let snapshot = points.to_vec();
    for (i, p) in points.iter_mut().enumerate() {
        p.dominated_by = snapshot
            .iter()
            .enumerate()
            .filter(|&(j, q)| {
                j != i
                    && q.deputies == p.deputies
                    && q.delta_v_median_mps <= p.delta_v_median_mps
                    && q.time_to_95_median_s <= p.time_to_95_median_s
                    && (q.delta_v_median_mps < p.delta_v_median_mps
                        || q.time_to_95_median_s < p.time_to_95_median_s)
            })
            .map(|(_, q)| q.label.clone())
            .collect();
    }
}

pub fn run(a: ParetoArgs) -> anyhow::Result<ExitCode> {
    let mut points = a
        .files
        .iter()
        .map(|f| point(f))
        .collect::<anyhow::Result<Vec<_>>>()?;
    points.sort_by(|p, q| (p.deputies, p.label.as_str()).cmp(&(q.deputies, q.label.as_str())));
    mark_dominated(&mut points);
    if let Some(png) = &a.png {
        draw(&points, png, a.font.as_deref())?;
    }
    if a.json {
        println!("{}", serde_json::json!({ "points": points }));
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:>8}  {:<22} {:>8} {:>12} {:>10} {:>8}  dominated by",
        "deputies", "controller", "episodes", "Δv median", "t95 median", "never95"
    );
    for p in &points {
        println!(
            "{:>8}  {:<22} {:>8} {:>10.3} m/s {:>8.0} s {:>8}  {}",
            p.deputies,
            p.label,
            p.episodes,
            p.delta_v_median_mps,
            p.time_to_95_median_s,
            p.never_95,
            if p.dominated_by.is_empty() {
                "— (on the front)".to_string()
            } else {
                p.dominated_by.join(", ")
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}

const FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

fn register_font(font: Option<&Path>) -> anyhow::Result<()> {
    let path = match font {
        Some(f) => f.to_path_buf(),
        None => FONTS
            .iter()
            .map(PathBuf::from)
            .find(|p| p.is_file())
            .with_context(|| {
                format!(
                    "no TrueType font for the plot's text: pass --font FILE.ttf (looked for {})",
                    FONTS.join(", ")
                )
            })?,
    };
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    // plotters keeps fonts for the process's life.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
        .map_err(|_| anyhow::anyhow!("{} is not a usable TrueType font", path.display()))
}

/// One panel per fleet size: every point labelled, the front joined.
fn draw(points: &[Point], png: &Path, font: Option<&Path>) -> anyhow::Result<()> {
    register_font(font)?;
    let mut sizes: Vec<usize> = points.iter().map(|p| p.deputies).collect();
    sizes.dedup();
    let (w, h) = (560 * sizes.len() as u32, 520);
    let root = BitMapBackend::new(png, (w, h)).into_drawing_area();
    let plot = |root: &DrawingArea<BitMapBackend, _>| -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, sizes.len()));
        for (panel, &k) in panels.iter().zip(&sizes) {
            let pts: Vec<&Point> = points.iter().filter(|p| p.deputies == k).collect();
            let (x0, x1) = bounds(pts.iter().map(|p| p.time_to_95_median_s));
            // Δv spans a decade or two across hop times: a log axis.
            let (y0, y1) = log_bounds(pts.iter().map(|p| p.delta_v_median_mps));
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{k} {} (medians over the seeds; red: learned)",
                        if k == 1 { "deputy" } else { "deputies" }
                    ),
                    ("sans-serif", 18),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(52)
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("time to 95 % coverage, s")
                .y_desc("fleet Δv, m/s")
                .label_style(("sans-serif", 13))
                .light_line_style(WHITE)
                .y_labels(12)
                .y_label_formatter(&|v| format!("{v:.2}"))
                .x_label_formatter(&|v| format!("{v:.0}"))
                .draw()?;
            let mut front: Vec<&Point> = pts
                .iter()
                .copied()
                .filter(|p| p.dominated_by.is_empty())
                .collect();
            front.sort_by(|p, q| p.time_to_95_median_s.total_cmp(&q.time_to_95_median_s));
            chart.draw_series(LineSeries::new(
                front
                    .iter()
                    .map(|p| (p.time_to_95_median_s, p.delta_v_median_mps)),
                BLACK.mix(0.4),
            ))?;
            for p in &pts {
                let learned = !(p.label.starts_with("baseline") || p.label.starts_with("nmt"));
                let colour = if learned { RED } else { BLUE };
                let text = if p.never_95 > 0 {
                    format!("{} ({}/{} never 95 %)", p.label, p.never_95, p.episodes)
                } else {
                    p.label.clone()
                };
                let at = (p.time_to_95_median_s, p.delta_v_median_mps);
                chart.draw_series(std::iter::once(
                    EmptyElement::at(at)
                        + Circle::new((0, 0), 5, colour.filled())
                        + Text::new(text, (8, -7), ("sans-serif", 13).into_font().color(&colour)),
                ))?;
            }
        }
        root.present()?;
        Ok(())
    };
    plot(&root).map_err(|e| anyhow::anyhow!("cannot draw {}: {e}", png.display()))
}

/// A padded axis range over `v`.
fn bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let pad = ((hi - lo) * 0.12).max(hi.abs() * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// A log axis range over positive `v`, a quarter decade beyond each end.
fn log_bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| *x > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.01, 10.0);
    }
    (lo / 10f64.powf(0.25), hi * 10f64.powf(0.25))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(label: &str, k: usize, dv: f64, t: f64) -> Point {
        Point {
            label: label.into(),
            deputies: k,
            episodes: 1,
            delta_v_median_mps: dv,
            time_to_95_median_s: t,
            never_95: 0,
            dominated_by: vec![],
        }
    }

    #[test]
    fn dominance_is_within_a_fleet_size_and_needs_one_strict_improvement() {
        let mut pts = vec![
            p("a", 3, 1.0, 2000.0),
            p("b", 3, 2.0, 2500.0), // worse than a on both
            p("c", 3, 0.5, 3000.0), // cheaper, slower: on the front
            p("d", 3, 1.0, 2000.0), // equal to a: neither dominates
            p("e", 1, 9.0, 9000.0), // alone in its panel
        ];
        mark_dominated(&mut pts);
        assert_eq!(pts[0].dominated_by, Vec::<String>::new());
        assert_eq!(pts[1].dominated_by, vec!["a", "d"]);
        assert!(pts[2].dominated_by.is_empty());
        assert!(pts[3].dominated_by.is_empty());
        assert!(pts[4].dominated_by.is_empty());
    }

    #[test]
    fn labels_drop_the_fleet_size_suffix() {
        assert_eq!(
            label(Path::new("/x/baseline-1200-3.jsonl"), 3),
            "baseline-1200"
        );
        assert_eq!(label(Path::new("nmt.jsonl"), 2), "nmt");
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
