//! The learning curves (`results/curves.{png,svg}` and `results/curves/<env>.{png,svg}`) and
//! the scaling figure (`results/scaling.{png,svg}`: Hard Move's success rate against n).

use super::table::{Cell, mean_std, read_curve, results_io, trailing_mean};
use super::{Grid, Job};
use crate::envs::EnvId;
use crate::error::Result;
use crate::experiment::config::{Algo, RunConfig, TrainSettings};
use crate::experiment::paper;
use crate::experiment::plot::{Chart, both_formats, font, plot_err};
use plotters::prelude::*;
use std::path::Path;

impl Grid {
    /// One panel per env, one line per algorithm: the evaluation score against env steps,
    /// each run smoothed by a trailing mean, then the mean over seeds with a +-1 std band (like
    /// the paper's Figure 6). Beside the overview, `curves/<env>.{png,svg}` shows each env larger
    /// in two panels, Table 2's two halves (TD3-based columns on the right), since ten bands in
    /// one panel hide each other.
    pub(super) fn plot_curves(&self) -> Result<()> {
        let mut panels = Vec::new();
        // The trailing-mean windows of the runs drawn (one, unless configs differ).
        let mut windows: Vec<usize> = Vec::new();
        for &env in &self.envs {
            let mut lines = Vec::new();
            for &algo in &self.algos {
                // Each run's curve is the trailing mean of its last `final_evals` evaluations,
                // so a curve ends at the run's table score.
                let mut curves: Vec<Vec<(u64, f64)>> = Vec::new();
                for &seed in &self.seeds {
                    let dir = self.run_dir(&Job { env, algo, seed });
                    let window = std::fs::read_to_string(dir.join("config.toml"))
                        .ok()
                        .and_then(|t| RunConfig::from_toml(&t).ok())
                        .map_or(TrainSettings::default().final_evals, |c| c.train.final_evals);
                    let curve = trailing_mean(&read_curve(&dir)?, window);
                    if !curve.is_empty() {
                        curves.push(curve);
                        if !windows.contains(&window) {
                            windows.push(window);
                        }
                    }
                }
                if let Some(band) = band(&curves) {
                    lines.push(Line {
                        algo,
                        band,
                        seeds: curves.len(),
                    });
                }
            }
            // The env's budget sets the x range, so a panel without runs yet still shows it.
            let steps = self.budget(env)?;
            panels.push(Panel {
                title: env.to_string(),
                env,
                budget: steps as f64,
                lines,
                smoothing: String::new(),
            });
        }
        windows.sort_unstable();
        let smoothing = match windows.as_slice() {
            [] | [1] => String::new(),
            [w] => format!(", mean of last {w} evals"),
            ws => format!(
                ", mean of last {} evals",
                ws.iter().map(|w| w.to_string()).collect::<Vec<_>>().join("/")
            ),
        };
        for p in &mut panels {
            p.smoothing.clone_from(&smoothing);
        }
        font();
        let write = |name: &Path, size: (u32, u32), panels: &[Panel]| -> Result<()> {
            both_formats(name, "results", |svg, png| {
                draw(SVGBackend::new(svg, size).into_drawing_area(), panels)?;
                draw(BitMapBackend::new(png, size).into_drawing_area(), panels)
            })
        };
        // results/curves.{svg,png}, and beside them the directory results/curves/.
        let curves = self.results_dir.join("curves");
        write(&curves, (1400, 736), &panels)?;
        std::fs::create_dir_all(&curves).map_err(|e| results_io(&curves, e))?;
        for p in &panels {
            let half = |td3: bool, name: &str| Panel {
                title: format!("{}, {name}", p.title),
                lines: p
                    .lines
                    .iter()
                    .filter(|l| l.algo.is_td3_based() == td3)
                    .cloned()
                    .collect(),
                smoothing: p.smoothing.clone(),
                ..*p
            };
            let halves = [half(false, "DDPG-based and others"), half(true, "TD3-based")];
            write(&curves.join(p.env.to_string()), (1200, 520), &halves)?;
        }
        Ok(())
    }

    /// The paper's central claim in one picture: the end-of-training success rate on Hard Move n
    /// (K = 2^n discrete actions) against n, one line per algorithm with finished runs there
    /// (mean +- std over seeds, the seed count beside each point), the paper's Table 2 values
    /// as hollow markers on a dashed line of the same colour.
    pub(super) fn plot_scaling(&self, cells: &[Cell]) -> Result<()> {
        let mut lines: Vec<ScalingLine> = Vec::new();
        for &algo in &self.algos {
            let ours: Vec<(u32, f64, f64, usize)> = cells
                .iter()
                .filter(|c| c.algo == algo)
                .filter_map(|c| match (c.env, c.score()) {
                    (EnvId::HardMove(n), Some((m, s))) => Some((n, m, s, c.runs.len())),
                    _ => None,
                })
                .collect();
            if ours.is_empty() {
                continue;
            }
            let theirs = SCALING_N
                .iter()
                .filter_map(|&n| paper::table2(EnvId::HardMove(n), algo).map(|(m, _)| (n, m)))
                .collect();
            lines.push(ScalingLine {
                algo,
                label: algo.to_string(),
                color: color(algo),
                ours,
                theirs,
            });
        }
        font();
        let size = (1200, 520);
        both_formats(&self.results_dir.join("scaling"), "results", |svg, png| {
            draw_scaling(SVGBackend::new(svg, size).into_drawing_area(), &lines)?;
            draw_scaling(BitMapBackend::new(png, size).into_drawing_area(), &lines)
        })
    }
}

/// The Hard Move sizes of the paper's Table 2.
pub(super) const SCALING_N: [u32; 4] = [4, 6, 8, 10];

/// One line of a scaling figure: an algorithm (under a configuration, in the profiles' figure)
/// as (n, mean, std, seeds), the paper's values for it as (n, mean) (none: not drawn).
pub(super) struct ScalingLine {
    pub algo: Algo,
    pub label: String,
    pub color: RGBColor,
    pub ours: Vec<(u32, f64, f64, usize)>,
    pub theirs: Vec<(u32, f64)>,
}

/// Writes `<name>.{svg,png}`: one scaling panel per (title, lines), a legend of every line's
/// label beside them (each label once).
pub(super) fn write_scaling(name: &Path, panels: &[(String, Vec<ScalingLine>)]) -> Result<()> {
    font();
    let size = (1200, 520);
    both_formats(name, "results", |svg, png| {
        draw_scaling_panels(SVGBackend::new(svg, size).into_drawing_area(), panels)?;
        draw_scaling_panels(BitMapBackend::new(png, size).into_drawing_area(), panels)
    })
}

/// Width in pixels of the scaling figure's legend column.
const SCALING_LEGEND_W: u32 = 190;

fn draw_scaling<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, lines: &[ScalingLine]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    // HyAR in one panel, the baselines in the other: nine lines in one panel hide each other.
    let hyar: Vec<&ScalingLine> = lines.iter().filter(|l| l.algo.is_hyar()).collect();
    let others: Vec<&ScalingLine> = lines.iter().filter(|l| !l.algo.is_hyar()).collect();
    let legend: Vec<&ScalingLine> = lines.iter().collect();
    draw_panels(root, &[("HyAR", hyar), ("baselines", others)], &legend)
}

/// [`draw_scaling`] for panels of the caller's choosing.
fn draw_scaling_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[(String, Vec<ScalingLine>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let refs: Vec<(&str, Vec<&ScalingLine>)> = panels.iter().map(|(t, l)| (t.as_str(), l.iter().collect())).collect();
    let mut legend: Vec<&ScalingLine> = Vec::new();
    for l in panels.iter().flat_map(|(_, lines)| lines) {
        if !legend.iter().any(|a| a.label == l.label) {
            legend.push(l);
        }
    }
    draw_panels(root, &refs, &legend)
}

/// Scaling panels side by side, then the legend column of `legend`'s lines.
fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[(&str, Vec<&ScalingLine>)],
    legend_lines: &[&ScalingLine],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("scaling");
    root.fill(&WHITE).map_err(&err)?;
    let (w, _) = root.dim_in_pixel();
    let (plots, legend) = root.split_horizontally(w.saturating_sub(SCALING_LEGEND_W));
    let areas = plots.split_evenly((1, panels.len().max(1)));
    for (area, (title, lines)) in areas.iter().zip(panels) {
        let mut chart = scaling_axes(area, title)?;
        if lines.is_empty() {
            chart
                .draw_series(std::iter::once(Text::new(
                    "no finished Hard Move runs",
                    (4.5, 0.5),
                    ("sans-serif", 14).into_font().color(&BLACK),
                )))
                .map_err(&err)?;
        }
        // Lines at a shared n are shifted a little apart, so their bars stay readable.
        let shift = |i: usize| 0.07 * (i as f64 - (lines.len() as f64 - 1.0) / 2.0);
        for (i, l) in lines.iter().enumerate() {
            scaling_line(&mut chart, l, shift(i))?;
        }
    }
    scaling_legend(&legend, legend_lines)?;
    root.present().map_err(&err)?;
    Ok(())
}

/// One panel of the scaling figure: n from 3 to 11 (labelled at the paper's sizes with their
/// K), the success rate from 0 to 1.
fn scaling_axes<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
) -> Result<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("scaling");
    let mut chart = ChartBuilder::on(area)
        .caption(format!("Hard Move n, {title}"), ("sans-serif", 18))
        .margin(10)
        .margin_right(16)
        .x_label_area_size(48)
        .y_label_area_size(52)
        .build_cartesian_2d(3.0..11.0, 0.0..1.0)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(WHITE)
        .x_labels(9)
        .y_labels(6)
        .x_label_formatter(&|v: &f64| {
            let n = v.round() as u32;
            if (v - n as f64).abs() < 1e-6 && SCALING_N.contains(&n) {
                format!("{n} (K = {})", 1u32 << n)
            } else {
                String::new()
            }
        })
        .x_desc("n (K = 2^n discrete actions)")
        .y_desc("success rate at the end of training")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(&err)?;
    Ok(chart)
}

/// One algorithm in a scaling panel, shifted by `dx` along n: the paper's values as hollow
/// markers on a dashed line, ours as filled markers with +-1 std bars and the seed count.
fn scaling_line<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, l: &ScalingLine, dx: f64) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("scaling");
    let c = l.color;
    let at = |n: u32| n as f64 + dx;
    chart
        .draw_series(DashedLineSeries::new(
            l.theirs.iter().map(|&(n, m)| (at(n), m)),
            6,
            4,
            c.mix(0.7).stroke_width(1),
        ))
        .map_err(&err)?;
    chart
        .draw_series(
            l.theirs
                .iter()
                .map(|&(n, m)| Circle::new((at(n), m), 6, c.stroke_width(2))),
        )
        .map_err(&err)?;
    chart
        .draw_series(LineSeries::new(
            l.ours.iter().map(|&(n, m, _, _)| (at(n), m)),
            c.stroke_width(2),
        ))
        .map_err(&err)?;
    chart
        .draw_series(l.ours.iter().map(|&(n, m, s, _)| {
            ErrorBar::new_vertical(at(n), (m - s).max(0.0), m, (m + s).min(1.0), c.stroke_width(2), 10)
        }))
        .map_err(&err)?;
    chart
        .draw_series(
            l.ours
                .iter()
                .map(|&(n, m, _, _)| Circle::new((at(n), m), 5, c.filled())),
        )
        .map_err(&err)?;
    chart
        .draw_series(l.ours.iter().map(|&(n, m, _, seeds)| {
            Text::new(
                format!("({seeds})"),
                (at(n) + 0.1, m + 0.035),
                ("sans-serif", 12).into_font().color(&c),
            )
        }))
        .map_err(&err)?;
    Ok(())
}

/// The scaling figure's legend column: one entry per algorithm, then the key to the two
/// marker kinds.
fn scaling_legend<DB: DrawingBackend>(
    legend: &DrawingArea<DB, plotters::coord::Shift>,
    lines: &[&ScalingLine],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("scaling");
    let text = |s: &str, x: i32, y: i32| Text::new(s.to_string(), (x, y), ("sans-serif", 13).into_font().color(&BLACK));
    let mut y = 50;
    for l in lines {
        legend
            .draw(&PathElement::new(
                vec![(4, y + 7), (28, y + 7)],
                l.color.stroke_width(3),
            ))
            .map_err(&err)?;
        legend.draw(&text(&l.label, 34, y)).map_err(&err)?;
        y += 24;
    }
    y += 16;
    let key = [
        "ours: mean +- std over",
        "seeds (count in brackets)",
        "",
        "the paper's Table 2",
        "(5 runs), dashed",
    ];
    legend
        .draw(&Circle::new((12, y + 7), 5, BLACK.filled()))
        .map_err(&err)?;
    legend
        .draw(&Circle::new((12, y + 7 + 60), 6, BLACK.stroke_width(2)))
        .map_err(&err)?;
    for (i, k) in key.iter().enumerate() {
        legend.draw(&text(k, 26, y + 20 * i as i32)).map_err(&err)?;
    }
    Ok(())
}

/// Mean and std over seeds at the evaluation points all seeds reached.
pub(super) fn band(curves: &[Vec<(u64, f64)>]) -> Option<Band> {
    let n = curves.iter().map(Vec::len).min()?;
    if n == 0 {
        return None;
    }
    Some(
        (0..n)
            .map(|i| {
                let v: Vec<f64> = curves.iter().map(|c| c[i].1).collect();
                let (m, s) = mean_std(&v);
                (curves[0][i].0 as f64, m, s)
            })
            .collect(),
    )
}

/// (steps, mean, std) points of a curve over seeds.
pub(super) type Band = Vec<(f64, f64, f64)>;

/// One algorithm's curve in a panel: its (steps, mean, std) points over `seeds` runs.
#[derive(Clone)]
struct Line {
    algo: Algo,
    band: Band,
    seeds: usize,
}

/// One chart: an env, its step budget, the curve of each algorithm, and how the curves are
/// smoothed (the y label's suffix).
struct Panel {
    title: String,
    env: EnvId,
    budget: f64,
    lines: Vec<Line>,
    smoothing: String,
}

/// How a panel's title gives its seed counts: "5 seeds each", or the most common count with
/// the exceptions ("1 seed each; hppo 2").
fn seed_counts(lines: &[Line]) -> String {
    let plural = |n: usize| if n == 1 { "seed" } else { "seeds" };
    let mut counts: Vec<usize> = lines.iter().map(|l| l.seeds).collect();
    counts.sort_unstable();
    let Some(&common) = counts
        .iter()
        .max_by_key(|&&c| (counts.iter().filter(|&&d| d == c).count(), c))
    else {
        return String::new();
    };
    let others: Vec<String> = lines
        .iter()
        .filter(|l| l.seeds != common)
        .map(|l| format!("{} {}", l.algo, l.seeds))
        .collect();
    let each = if lines.len() == 1 { "" } else { " each" };
    if others.is_empty() {
        format!("{common} {}{each}", plural(common))
    } else {
        format!("{common} {}{each}; {}", plural(common), others.join(", "))
    }
}

/// An env-step tick: 0, 300, 250k, 1M, 1.5M.
pub(super) fn steps_label(v: f64) -> String {
    let trim = |x: f64| {
        let t = format!("{x:.2}");
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    if v.abs() < 1000.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1e6 {
        format!("{}M", trim(v / 1e6))
    } else {
        format!("{}k", trim(v / 1e3))
    }
}

/// Height in pixels of the legend strip under the panels.
const LEGEND_H: u32 = 36;

/// One colour per algorithm in every panel (a ten-colour qualitative palette in Table 2's
/// column order), so a line's colour names the same algorithm everywhere.
fn color(algo: Algo) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(255, 127, 14),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
    ];
    PALETTE[table2_column(algo) % PALETTE.len()]
}

/// The algorithm's column in Table 2.
fn table2_column(algo: Algo) -> usize {
    Algo::TABLE2
        .iter()
        .position(|&t| t == algo)
        .unwrap_or(Algo::TABLE2.len())
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, panels: &[Panel]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("curves");
    root.fill(&WHITE).map_err(&err)?;
    // One legend strip under the panels: a colour names the same algorithm in every panel, and
    // a legend inside a panel would hide its curves.
    let (_, h) = root.dim_in_pixel();
    let (grid, strip) = root.split_vertically(h.saturating_sub(LEGEND_H));
    let cols = 4.min(panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let areas = grid.split_evenly((rows, cols));
    for (panel, area) in panels.iter().zip(areas) {
        draw_panel(&area, panel)?;
    }
    legend_strip(&strip, panels)?;
    root.present().map_err(&err)?;
    Ok(())
}

/// One env's panel of the curves: each algorithm's mean over seeds with its +-1 std band.
fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, panel: &Panel) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let Panel {
        title,
        env,
        budget,
        lines,
        smoothing,
    } = panel;
    let x_max = lines
        .iter()
        .flat_map(|l| l.band.iter().map(|p| p.0))
        .fold(budget.max(1.0), f64::max);
    // Both metrics (Platform's return, the others' success rate) lie in [0, 1].
    let caption = match seed_counts(lines) {
        c if c.is_empty() => title.clone(),
        c => format!("{title} ({c})"),
    };
    let y_desc = format!(
        "{}{smoothing}",
        if *env == EnvId::Platform {
            "eval return"
        } else {
            "eval success rate"
        }
    );
    let mut chart = curves_chart(area, &caption, x_max, &y_desc)?;
    if lines.is_empty() {
        no_runs_yet(&mut chart, x_max)?;
    }
    for Line { algo, band: pts, .. } in lines {
        draw_band(&mut chart, pts, color(*algo), 0.2, None)?;
    }
    Ok(())
}

/// A curves panel: env steps from 0 to `x_max` against a score in [0, 1] (the axes a little
/// outside, so a curve at 0 or 1 stays visible), titled `caption`, its mesh drawn.
pub(super) fn curves_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    x_max: f64,
    y_desc: &str,
) -> Result<Chart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("curves");
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        // Room for the last x label, which is centred on the panel's right edge.
        .margin_right(20)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..x_max, -0.04..1.04)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_labels(5)
        .y_labels(6)
        .x_desc("env steps")
        .y_desc(y_desc)
        .x_label_formatter(&|v| steps_label(*v))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(&err)?;
    Ok(chart)
}

/// "no runs yet" in the middle of an empty curves panel (x from 0 to `x_max`, y in [0, 1]).
pub(super) fn no_runs_yet<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, x_max: f64) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .draw_series(std::iter::once(Text::new(
            "no runs yet",
            (x_max * 0.38, 0.52),
            ("sans-serif", 16).into_font().color(&BLACK),
        )))
        .map_err(plot_err("curves"))?;
    Ok(())
}

/// A curve over seeds: the mean as a line in colour `c`, over its +-1 std band (`alpha` of
/// `c`); with a `label`, also its entry in the chart's series labels.
pub(super) fn draw_band<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    pts: &Band,
    c: RGBColor,
    alpha: f64,
    label: Option<String>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("curves");
    // The band stays within the metric's range [0, 1], not the axes' margin.
    let upper = pts.iter().map(|p| (p.0, (p.1 + p.2).min(1.0)));
    let lower = pts.iter().rev().map(|p| (p.0, (p.1 - p.2).max(0.0)));
    let poly: Vec<(f64, f64)> = upper.chain(lower).collect();
    chart
        .draw_series(std::iter::once(Polygon::new(poly, c.mix(alpha).filled())))
        .map_err(&err)?;
    // One pixel wide: plotters joins wider polylines with miters, which shoot far out of
    // the panel at the sharp turns of a noisy evaluation curve.
    let line = chart
        .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), c.stroke_width(1)))
        .map_err(&err)?;
    if let Some(l) = label {
        line.label(l)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
    }
    Ok(())
}

/// The legend strip under the panels: every algorithm with a curve in some panel, in Table 2's
/// column order.
fn legend_strip<DB: DrawingBackend>(strip: &DrawingArea<DB, plotters::coord::Shift>, panels: &[Panel]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("curves");
    let mut shown: Vec<Algo> = panels.iter().flat_map(|p| p.lines.iter().map(|l| l.algo)).collect();
    shown.sort_by_key(|&a| table2_column(a));
    shown.dedup();
    if shown.is_empty() {
        return Ok(());
    }
    let (w, _) = strip.dim_in_pixel();
    let slot = (w as i32 / (shown.len() as i32 + 1)).min(130);
    let x0 = (w as i32 - slot * shown.len() as i32) / 2;
    let y = LEGEND_H as i32 / 2;
    for (i, algo) in shown.into_iter().enumerate() {
        let (x, c) = (x0 + slot * i as i32, color(algo));
        strip
            .draw(&PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)))
            .map_err(&err)?;
        strip
            .draw(&Text::new(
                algo.to_string(),
                (x + 30, y - 7),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(&err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(algo: Algo, seeds: usize) -> Line {
        Line {
            algo,
            band: Vec::new(),
            seeds,
        }
    }

    #[test]
    fn a_title_gives_the_common_seed_count_and_the_exceptions() {
        assert_eq!(seed_counts(&[]), "");
        assert_eq!(seed_counts(&[line(Algo::Pdqn, 1)]), "1 seed");
        assert_eq!(seed_counts(&[line(Algo::Pdqn, 5), line(Algo::Hppo, 5)]), "5 seeds each");
        let mixed = [line(Algo::Pdqn, 1), line(Algo::Hppo, 2), line(Algo::HyarTd3, 1)];
        assert_eq!(seed_counts(&mixed), "1 seed each; hppo 2");
        // A tie goes to the larger count.
        assert_eq!(
            seed_counts(&[line(Algo::Pdqn, 3), line(Algo::Hppo, 2)]),
            "3 seeds each; hppo 2"
        );
    }

    #[test]
    fn step_ticks_read_as_thousands_and_millions() {
        let got: Vec<String> = [0.0, 1e-9, 300.0, 50_000.0, 250_000.0, 1e6, 1.5e6, 2_500.0]
            .map(steps_label)
            .to_vec();
        assert_eq!(got, ["0", "0", "300", "50k", "250k", "1M", "1.5M", "2.5k"]);
    }
}
