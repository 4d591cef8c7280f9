//! `make ablations` (`hyar reproduce --ablations`): the paper's Table 8, HyAR-TD3 with one part
//! changed at a time, on Goal and Hard Move (n = 8), and its learning curves (the paper's
//! Fig. 10), as `results/ablations.md` and `results/ablations/<env>.{png,svg}`.
//!
//! Each row but the first is a built-in profile (`data/configs/profiles/ablation-*/`), so a row
//! trains like any profile run (`hyar train --profile ablation-concat`) and its runs go under
//! `runs/<profile>/`. The first row, HyAR as it is, is Table 2's HyAR-TD3 cell: the same runs,
//! shared, never trained twice.

use super::table::{mean_std, read_curve, results_io};
use super::{Grid, Job};
use crate::envs::EnvId;
use crate::error::Result;
use crate::experiment::config::Algo;
use crate::experiment::files;
use crate::experiment::plot::{both_formats, font, plot_err};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::PathBuf;

/// One row of the paper's Table 8.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ablation {
    /// The built-in profile that makes the row (none: HyAR as it is, Table 2's runs).
    pub profile: Option<&'static str>,
    /// What the row changes, in Table 8's words.
    pub what: &'static str,
    /// The comparison it belongs to (a panel of Fig. 10).
    pub group: &'static str,
    /// The paper's (mean, std) over 5 runs on Goal and on Hard Move 8.
    pub paper: [(f64, f64); 2],
}

/// The envs of Table 8, in its column order.
pub const ABLATION_ENVS: [EnvId; 2] = [EnvId::Goal, EnvId::HardMove(8)];

/// Table 8's ten rows, in its order.
pub const TABLE8: [Ablation; 10] = [
    Ablation {
        profile: None,
        what: "HyAR-TD3 (element-wise product, cascaded head, LSC 96 %, d1 = d2 = 6, RSC, dynamics loss)",
        group: "",
        paper: [(0.78, 0.03), (0.89, 0.03)],
    },
    Ablation {
        profile: Some("ablation-concat"),
        what: "concatenation instead of the element-wise product",
        group: "operator and structure",
        paper: [(0.66, 0.10), (0.83, 0.04)],
    },
    Ablation {
        profile: Some("ablation-parallel-head"),
        what: "parallel instead of cascaded dynamics head",
        group: "operator and structure",
        paper: [(0.71, 0.04), (0.80, 0.13)],
    },
    Ablation {
        profile: Some("ablation-no-rsc"),
        what: "no representation relabelling (RSC)",
        group: "representation relabelling",
        paper: [(0.66, 0.07), (0.83, 0.08)],
    },
    Ablation {
        profile: Some("ablation-lsc-100"),
        what: "latent select range 100 %",
        group: "latent select range",
        paper: [(0.62, 0.11), (0.78, 0.13)],
    },
    Ablation {
        profile: Some("ablation-lsc-90"),
        what: "latent select range 90 %",
        group: "latent select range",
        paper: [(0.61, 0.04), (0.78, 0.08)],
    },
    Ablation {
        profile: Some("ablation-lsc-80"),
        what: "latent select range 80 %",
        group: "latent select range",
        paper: [(0.08, 0.17), (0.56, 0.12)],
    },
    Ablation {
        profile: Some("ablation-dim-3"),
        what: "latent action dims d1 = d2 = 3",
        group: "latent action dim",
        paper: [(0.59, 0.09), (0.58, 0.16)],
    },
    Ablation {
        profile: Some("ablation-dim-12"),
        what: "latent action dims d1 = d2 = 12",
        group: "latent action dim",
        paper: [(0.65, 0.09), (0.90, 0.04)],
    },
    Ablation {
        profile: Some("ablation-no-dynamics"),
        what: "no dynamics predictive loss",
        group: "dynamics predictive loss",
        paper: [(0.55, 0.15), (0.84, 0.05)],
    },
];

impl Ablation {
    /// The row's name: its profile, or `default`.
    pub fn name(&self) -> &'static str {
        self.profile.unwrap_or("default")
    }
}

impl Grid {
    /// The grid of Table 8's row `a` over this grid's envs and seeds: HyAR-TD3 with the row's
    /// profile after this grid's overrides, its runs under `<runs>/<profile>/`; the default row
    /// is this grid's own HyAR-TD3 runs.
    pub fn ablation(&self, a: &Ablation) -> Grid {
        let mut g = Grid {
            algos: vec![Algo::HyarTd3],
            every_cell: true,
            ..self.clone()
        };
        if let Some(p) = a.profile {
            g.overrides.push(format!("profile={p}"));
            g.runs_dir = self.runs_dir.join(p);
        }
        g
    }

    /// Every row of Table 8 as a grid ([`Grid::ablation`]), in its order.
    pub fn ablations(&self) -> Vec<Grid> {
        TABLE8.iter().map(|a| self.ablation(a)).collect()
    }

    /// Writes `ablations.md` (each row's switches, our mean +- std over the finished seeds
    /// beside the paper's, and the difference to the default row) and
    /// `ablations/<env>.{png,svg}` (each comparison's curves against the default's) from the
    /// runs on disk. Returns the table's path.
    pub fn summarise_ablations(&self) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.results_dir).map_err(|e| results_io(&self.results_dir, e))?;
        let rows = self.ablations();
        let mut md = String::new();
        writeln!(md, "# Table 8 reproduced: ablations of HyAR-TD3\n").unwrap();
        writeln!(
            md,
            "Written by `hyar reproduce --ablations` from the runs under `{}`. Each row changes one part of \
             HyAR-TD3 (its built-in profile, `data/configs/profiles/<profile>/`); the first row is Table 2's \
             HyAR-TD3 cell, the same runs. Each cell: mean +- std over seeds of the end-of-training success \
             rate (a run's `final.json`), the number of finished seeds in brackets, and the difference to the \
             first row over the seeds both have; the paper's value (5 runs) under it, with its difference.\n",
            self.runs_dir.display()
        )
        .unwrap();
        let mut header = String::from("| row | profile |");
        let mut rule = String::from("|---|---|");
        for env in &self.envs {
            write!(header, " {env} |").unwrap();
            rule.push_str("---|");
        }
        writeln!(md, "{header}\n{rule}").unwrap();
        let mut details = String::new();
        // Per env: every row's finished (seed, score, tail) runs.
        let mut scores: Vec<Vec<Vec<(u64, f64, f64)>>> = vec![Vec::new(); self.envs.len()];
        for g in &rows {
            for (e, &env) in self.envs.iter().enumerate() {
                scores[e].push(g.finished_runs(env, Algo::HyarTd3, &mut details)?.0);
            }
        }
        for (i, a) in TABLE8.iter().enumerate() {
            let mut row = format!(
                "| {} | {} |",
                a.what,
                a.profile.map_or("-".to_string(), |p| format!("`{p}`"))
            );
            for (e, &env) in self.envs.iter().enumerate() {
                let paper = ABLATION_ENVS.iter().position(|&t| t == env).map(|c| a.paper[c]);
                let base_paper = ABLATION_ENVS.iter().position(|&t| t == env).map(|c| TABLE8[0].paper[c]);
                write!(
                    row,
                    " {} |",
                    cell(&scores[e][i], &scores[e][0], i == 0, paper, base_paper)
                )
                .unwrap();
            }
            writeln!(md, "{row}").unwrap();
        }
        writeln!(md, "\n## Runs\n\n{details}").unwrap();
        let path = self.results_dir.join("ablations.md");
        files::write_atomic(&path, md.as_bytes()).map_err(|e| results_io(&path, e))?;
        self.plot_ablations(&rows)?;
        Ok(path)
    }

    /// One figure per env: a panel per comparison of Table 8, the default row's curve and each
    /// variant's, mean +- std over seeds of each run's trailing mean.
    fn plot_ablations(&self, rows: &[Grid]) -> Result<()> {
        let dir = self.results_dir.join("ablations");
        std::fs::create_dir_all(&dir).map_err(|e| results_io(&dir, e))?;
        font();
        let mut groups: Vec<&str> = TABLE8.iter().map(|a| a.group).filter(|g| !g.is_empty()).collect();
        groups.dedup();
        for &env in &self.envs {
            let curves: Vec<Option<(super::figures::Band, usize)>> =
                rows.iter().map(|g| g.seed_band(env)).collect::<Result<_>>()?;
            let budget = self.budget(env)? as f64;
            let panels: Vec<AblationPanel> = groups
                .iter()
                .map(|&group| AblationPanel {
                    title: format!("{env}: {group}"),
                    lines: TABLE8
                        .iter()
                        .zip(&curves)
                        .filter(|(a, _)| a.profile.is_none() || a.group == group)
                        .filter_map(|(a, c)| c.as_ref().map(|(band, n)| (a.name(), band.clone(), *n)))
                        .collect(),
                    budget,
                })
                .collect();
            let size = (1500, 760);
            both_formats(&dir.join(env.to_string()), "results", |svg, png| {
                draw(SVGBackend::new(svg, size).into_drawing_area(), &panels)?;
                draw(BitMapBackend::new(png, size).into_drawing_area(), &panels)
            })?;
        }
        Ok(())
    }

    /// The HyAR-TD3 curves of this grid's seeds on `env` as one band (mean +- std of each run's
    /// trailing mean of its last `final_evals` evaluations) with its seed count; none without a
    /// run.
    fn seed_band(&self, env: EnvId) -> Result<Option<(super::figures::Band, usize)>> {
        let mut curves = Vec::new();
        for &seed in &self.seeds {
            let j = Job {
                env,
                algo: Algo::HyarTd3,
                seed,
            };
            let window = self.config(&j)?.train.final_evals;
            let c = super::trailing_mean(&read_curve(&self.run_dir(&j))?, window);
            if !c.is_empty() {
                curves.push(c);
            }
        }
        Ok(super::figures::band(&curves).map(|b| (b, curves.len())))
    }
}

/// A Table 8 cell: ours (mean +- std (n), and the difference to the default row over the seeds
/// both have) over the paper's (with its difference).
fn cell(
    runs: &[(u64, f64, f64)],
    base: &[(u64, f64, f64)],
    is_base: bool,
    paper: Option<(f64, f64)>,
    base_paper: Option<(f64, f64)>,
) -> String {
    let ours = if runs.is_empty() {
        "-".to_string()
    } else {
        let (m, s) = mean_std(&runs.iter().map(|r| r.1).collect::<Vec<_>>());
        let paired: Vec<f64> = runs
            .iter()
            .filter_map(|r| base.iter().find(|b| b.0 == r.0).map(|b| r.1 - b.1))
            .collect();
        let diff = if is_base || paired.is_empty() {
            String::new()
        } else {
            let d = paired.iter().sum::<f64>() / paired.len() as f64;
            format!(", {d:+.3} on {} paired seeds", paired.len())
        };
        format!("{m:.3} +- {s:.3} ({}){diff}", runs.len())
    };
    let theirs = match (paper, base_paper) {
        (Some((m, s)), Some((bm, _))) if !is_base => format!("paper {m:.2} +- {s:.2}, {:+.2}", m - bm),
        (Some((m, s)), _) => format!("paper {m:.2} +- {s:.2}"),
        (None, _) => "paper -".to_string(),
    };
    format!("{ours}<br>{theirs}")
}

/// One comparison's panel: (row name, band, seeds) per line, the default row's first.
struct AblationPanel {
    title: String,
    lines: Vec<(&'static str, super::figures::Band, usize)>,
    budget: f64,
}

/// Line colours: the default row black, its variants after it in this order.
const COLOURS: [RGBColor; 4] = [
    RGBColor(0, 0, 0),
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
];

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, panels: &[AblationPanel]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = plot_err("ablations");
    root.fill(&WHITE).map_err(&err)?;
    let cols = 3.min(panels.len().max(1));
    let areas = root.split_evenly((panels.len().div_ceil(cols).max(1), cols));
    for (p, area) in panels.iter().zip(areas) {
        let x_max = p
            .lines
            .iter()
            .flat_map(|l| l.1.iter().map(|q| q.0))
            .fold(p.budget.max(1.0), f64::max);
        let mut chart = super::figures::curves_chart(&area, &p.title, x_max, "eval success rate")?;
        for (i, (name, band, seeds)) in p.lines.iter().enumerate() {
            let label = format!("{name} ({seeds})");
            super::figures::draw_band(&mut chart, band, COLOURS[i % COLOURS.len()], 0.15, Some(label))?;
        }
        if p.lines.is_empty() {
            super::figures::no_runs_yet(&mut chart, x_max)?;
        } else {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(&err)?;
        }
    }
    root.present().map_err(&err)
}
