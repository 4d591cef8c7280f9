//! `results/profiles.md`: every HyAR cell of Table 2 under the CODE defaults and under each
//! profile that has finished runs of it, against the paper's mean - std: which cells a profile
//! closes, on how many seeds, and what the CODE scores on the same seeds; and
//! `results/scaling-profiles.{png,svg}`, Hard Move's cells of each as the scaling figure.

use super::Grid;
use super::figures::{SCALING_N, ScalingLine, write_scaling};
use super::table::{STALE, SeedScores, mean_std, results_io};
use crate::envs::EnvId;
use crate::error::Result;
use crate::experiment::config::{Algo, builtin_profile_names};
use crate::experiment::{files, paper};
use plotters::style::RGBColor;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The CODE defaults' line in the profiles' scaling figure (and the paper's markers with it).
const CODE_COLOR: RGBColor = RGBColor(0, 0, 0);

/// Whether a profile's Hard Move cells go into the profiles' scaling figure: every profile but
/// Table 8's rows (`ablation-*`), which have their own figures (`ablations/<env>.png`) and would
/// crowd this one at n = 8.
fn in_scaling_figure(name: &str) -> bool {
    !name.starts_with("ablation-")
}

/// A profile's colour in the profiles' scaling figure, by its place among the built-in profiles
/// drawn there (others after them), so a profile keeps its colour as others gain runs (Okabe and
/// Ito's colour-blind-safe palette, then a few more).
fn profile_color(name: &str) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(0, 158, 115),
        RGBColor(213, 94, 0),
        RGBColor(0, 114, 178),
        RGBColor(204, 121, 167),
        RGBColor(160, 160, 0),
        RGBColor(120, 120, 120),
        RGBColor(150, 75, 0),
        RGBColor(100, 50, 160),
    ];
    let names: Vec<&str> = builtin_profile_names()
        .into_iter()
        .filter(|n| in_scaling_figure(n))
        .collect();
    let i = names.iter().position(|&n| n == name).unwrap_or(names.len());
    PALETTE[i % PALETTE.len()]
}

/// Finished seeds a configuration needs, their mean at or above the paper's mean - std, to close
/// a cell (the HyAR-everywhere issue asks for every remedy on at least 3 seeds).
pub const CLOSING_SEEDS: usize = 3;

/// One cell's finished runs under one configuration.
type Runs = SeedScores;

/// A configuration's Hard Move cells in the scaling figure: (n, mean, std, seeds).
type Points = Vec<(u32, f64, f64, usize)>;

/// Whether a mean reaches the paper's mean - std (to rounding: the threshold is a difference of
/// two decimals, and 0.46 - 0.25, say, is 0.21000000000000002 in f64).
fn reaches(mean: f64, (m, s): (f64, f64)) -> bool {
    mean >= m - s - 1e-9
}

/// "0.699 +- 0.042 (3)" over the runs' scores ("0.950 (1)" for one run).
fn score(runs: &Runs) -> String {
    let (m, s) = mean_std(&runs.iter().map(|r| r.1).collect::<Vec<_>>());
    match runs.len() {
        1 => format!("{m:.3} (1)"),
        n => format!("{m:.3} +- {s:.3} ({n})"),
    }
}

/// Whether `runs` close a cell whose paper value is `p`: enough seeds, their mean at the line.
fn closes(runs: &Runs, p: (f64, f64)) -> bool {
    runs.len() >= CLOSING_SEEDS && reaches(mean(runs), p)
}

impl Grid {
    /// This grid under profile `name`: its overrides, then the profile, its runs under
    /// `<runs>/<name>/`, widened to the runs found there.
    fn under_profile(&self, name: &str) -> Grid {
        let mut g = self.clone();
        g.overrides.push(format!("profile={name}"));
        g.runs_dir = self.runs_dir.join(name);
        g.widened_to_runs_on_disk()
    }

    /// The profiles with a folder under this grid's runs: the built-in ones and those of the
    /// grid's config folder (`<config_dir>/profiles/<name>/`), by name.
    fn profiles_with_runs(&self) -> Vec<String> {
        let mut names: Vec<String> = builtin_profile_names().iter().map(|n| n.to_string()).collect();
        if let Some(Ok(rd)) = self.config_dir.as_ref().map(|d| std::fs::read_dir(d.join("profiles"))) {
            names.extend(
                rd.filter_map(|e| e.ok())
                    .filter(|e| e.path().is_dir())
                    .filter_map(|e| e.file_name().into_string().ok()),
            );
        }
        names.sort();
        names.dedup();
        names.retain(|n| self.runs_dir.join(n).is_dir());
        names
    }

    /// Writes `profiles.md` from the runs on disk: for each HyAR cell of this grid's envs, the
    /// CODE defaults' score (this grid's runs), every profile's (its runs under
    /// `<runs>/<profile>/`) with the CODE's over the same seeds, and which of them reach the
    /// paper's mean - std on at least [`CLOSING_SEEDS`] seeds; and beside it
    /// `scaling-profiles.{png,svg}`, the scaling figure per HyAR algorithm with a line per
    /// configuration (Table 8's rows left out). Returns the table's path.
    pub fn summarise_profiles(&self) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.results_dir).map_err(|e| results_io(&self.results_dir, e))?;
        let names = self.profiles_with_runs();
        let grids: Vec<Grid> = names.iter().map(|n| self.under_profile(n)).collect();
        let mut details = String::new();
        let (mut standing, mut every) = (String::new(), String::new());
        // Hard Move cells per algorithm and configuration (None: the CODE), for the figure.
        let mut scaling: Vec<(Algo, Option<&str>, Points)> = Vec::new();
        for &env in self.envs.iter().filter(|e| e.is_builtin()) {
            for &algo in Algo::TABLE2.iter().filter(|a| a.is_hyar()) {
                let Some(p) = paper::table2(env, algo) else {
                    continue;
                };
                let code = self.finished_runs(env, algo, &mut details)?;
                let mut tried: Vec<Config<'_>> = Vec::new();
                for (name, g) in names.iter().zip(&grids) {
                    let (runs, stale) = g.finished_runs(env, algo, &mut details)?;
                    if !runs.is_empty() {
                        tried.push((Some(name), runs, stale));
                    }
                }
                if let EnvId::HardMove(n) = env {
                    let configs = std::iter::once((None, &code.0)).chain(tried.iter().map(|(c, r, _)| (*c, r)));
                    let drawn = |(c, r): &(Option<&str>, &Runs)| !r.is_empty() && c.is_none_or(in_scaling_figure);
                    for (config, runs) in configs.filter(drawn) {
                        let (m, sd) = mean_std(&runs.iter().map(|r| r.1).collect::<Vec<_>>());
                        let point = (n, m, sd, runs.len());
                        match scaling.iter_mut().find(|l| l.0 == algo && l.1 == config) {
                            Some(line) => line.2.push(point),
                            None => scaling.push((algo, config, vec![point])),
                        }
                    }
                }
                if code.0.is_empty() && tried.is_empty() {
                    continue;
                }
                standing.push_str(&standing_row(env, algo, p, &code, &tried));
                every.push_str(&configuration_rows(env, algo, p, (None, code.0, code.1), &tried));
            }
        }
        let mut md = String::new();
        writeln!(md, "# HyAR's cells under the profiles\n").unwrap();
        writeln!(
            md,
            "Written by `hyar reproduce` from the runs under `{}` (the CODE defaults: Table 2's cells) and \
             `{}/<profile>/` (each profile's runs, `data/configs/profiles/<profile>/`). A score is the mean +- \
             std over seeds of each run's end-of-training score (its `final.json`), the number of finished \
             seeds in brackets. A configuration closes a cell when at least {CLOSING_SEEDS} finished seeds \
             reach the paper's mean - std on average.\n",
            self.runs_dir.display(),
            self.runs_dir.display()
        )
        .unwrap();
        writeln!(
            md,
            "## Where each cell stands\n\n\
             | env | algorithm | paper | paper - std | CODE defaults | closed by | tried, not closing |\n\
             |---|---|---|---|---|---|---|\n{standing}"
        )
        .unwrap();
        writeln!(
            md,
            "## Every configuration of every cell\n\n\
             Beside each profile's score, the CODE defaults' over the same seeds (the seeds it has run).\n\n\
             | env | algorithm | runs under | seeds | last evaluations | last 10 % of training | the CODE on the same \
             seeds | at paper - std |\n|---|---|---|---|---|---|---|---|\n{every}"
        )
        .unwrap();
        writeln!(md, "## Runs\n\n{details}").unwrap();
        let path = self.results_dir.join("profiles.md");
        files::write_atomic(&path, md.as_bytes()).map_err(|e| results_io(&path, e))?;
        write_scaling(&self.results_dir.join("scaling-profiles"), &scaling_panels(&scaling))?;
        Ok(path)
    }
}

/// A cell's runs under one configuration (None: the CODE defaults), and whether any of them ran
/// under another config than its folder's.
type Config<'a> = (Option<&'a str>, Runs, bool);

/// The mean of the runs' end-of-training scores.
fn mean(runs: &Runs) -> f64 {
    mean_std(&runs.iter().map(|r| r.1).collect::<Vec<_>>()).0
}

/// What a score is followed by when some of its runs ran under another config.
fn mark(stale: bool) -> &'static str {
    if stale { STALE } else { "" }
}

/// The cell's row of "Where each cell stands": the paper's value and line, the CODE's score, the
/// profiles that close the cell and those tried that do not.
fn standing_row(env: EnvId, algo: Algo, p: (f64, f64), code: &(Runs, bool), tried: &[Config<'_>]) -> String {
    let code_text = if code.0.is_empty() {
        "-".to_string()
    } else {
        let at = if reaches(mean(&code.0), p) {
            "at or above"
        } else {
            "below"
        };
        format!("{}{} {at}", score(&code.0), mark(code.1))
    };
    let (closing, other): (Vec<&Config<'_>>, Vec<&Config<'_>>) = tried.iter().partition(|(_, r, _)| closes(r, p));
    let list = |v: &[&Config<'_>], few: bool| -> String {
        if v.is_empty() {
            return "-".into();
        }
        v.iter()
            .map(|(n, r, stale)| {
                let note = if few && reaches(mean(r), p) {
                    format!(", at the line on fewer than {CLOSING_SEEDS} seeds")
                } else {
                    String::new()
                };
                format!("`{}` {}{}{note}", n.unwrap_or("CODE"), score(r), mark(*stale))
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    format!(
        "| {env} | {algo} | {:.2} +- {:.2} | {:.2} | {code_text} | {} | {} |\n",
        p.0,
        p.1,
        p.0 - p.1,
        list(&closing, false),
        list(&other, true)
    )
}

/// The cell's rows of "Every configuration of every cell": the CODE's (if it has runs), then each
/// profile's, with the CODE's score over the same seeds beside a profile's.
fn configuration_rows(env: EnvId, algo: Algo, p: (f64, f64), code: Config<'_>, tried: &[Config<'_>]) -> String {
    let mut out = String::new();
    let code_runs = &code.1;
    let rows = std::iter::once(&code).filter(|c| !c.1.is_empty()).chain(tried);
    for (config, runs, stale) in rows {
        let seeds: Vec<String> = runs.iter().map(|r| r.0.to_string()).collect();
        let tails: Runs = runs.iter().map(|r| (r.0, r.2, r.2)).collect();
        let same: Runs = code_runs
            .iter()
            .filter(|c| runs.iter().any(|r| r.0 == c.0))
            .copied()
            .collect();
        let beside = match (config, same.is_empty()) {
            (None, _) => "-".to_string(),
            (Some(_), true) => "no CODE run of these seeds".to_string(),
            (Some(_), false) => score(&same),
        };
        let verdict = match (reaches(mean(runs), p), runs.len() >= CLOSING_SEEDS) {
            (true, true) => "yes".to_string(),
            (true, false) => format!("yes, on fewer than {CLOSING_SEEDS} seeds"),
            (false, _) => "no".to_string(),
        };
        let under = config.map_or_else(|| "CODE defaults".to_string(), |n| format!("`{n}`"));
        writeln!(
            out,
            "| {env} | {algo} | {under} | {} | {}{} | {} | {beside} | {verdict} |",
            seeds.join(", "),
            score(runs),
            mark(*stale),
            score(&tails)
        )
        .unwrap();
    }
    out
}

/// The profiles' scaling figure: a panel per HyAR algorithm, a line per configuration with Hard
/// Move cells; the paper's values once per panel, with the CODE's line.
fn scaling_panels(scaling: &[(Algo, Option<&str>, Points)]) -> Vec<(String, Vec<ScalingLine>)> {
    Algo::TABLE2
        .iter()
        .filter(|a| a.is_hyar())
        .map(|&algo| {
            let lines = scaling
                .iter()
                .filter(|l| l.0 == algo)
                .map(|(_, config, ours)| ScalingLine {
                    algo,
                    label: config.map_or_else(|| "CODE defaults".to_string(), str::to_string),
                    color: config.map_or(CODE_COLOR, profile_color),
                    ours: ours.clone(),
                    theirs: match config {
                        None => SCALING_N
                            .iter()
                            .filter_map(|&n| paper::table2(EnvId::HardMove(n), algo).map(|(m, _)| (n, m)))
                            .collect(),
                        Some(_) => Vec::new(),
                    },
                })
                .collect();
            (algo.to_string(), lines)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{closes, reaches};
    use crate::envs::EnvId;
    use crate::experiment::config::{Algo, RunConfig};
    use crate::experiment::reproduce::Grid;
    use std::path::Path;

    /// A finished run as `hyar train` leaves it: its config (the CODE's, or a profile's), a
    /// final score and one evaluation row at the end of its budget.
    fn finished_run(dir: &Path, env: EnvId, algo: Algo, seed: u64, set: &[&str], score: f64) {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let cfg = RunConfig::load_from(None, env, algo, seed, &set).unwrap();
        let steps = cfg.train.total_steps;
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("config.toml"), cfg.to_toml()).unwrap();
        let fin = serde_json::json!({
            "env": env.to_string(), "algo": algo.to_string(), "seed": seed, "metric": "success rate",
            "score": score, "how": "by hand", "evaluations": 1, "total_steps": steps, "episodes": 10,
            "wall_s": 1.0,
        });
        std::fs::write(dir.join("final.json"), fin.to_string()).unwrap();
        std::fs::write(
            dir.join("eval.csv"),
            format!("total_steps,episode,score\n{steps},10,{score}\n"),
        )
        .unwrap();
    }

    #[test]
    fn profiles_md_sets_each_profile_beside_the_code_and_says_which_close_a_cell() {
        let root = std::env::temp_dir().join(format!("hyar-profiles-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let runs = root.join("runs");
        let hm4 = EnvId::HardMove(4);
        let at = |under: &str, algo: Algo, seed: u64| {
            runs.join(under)
                .join("hard-move-4")
                .join(algo.to_string())
                .join(format!("seed{seed}"))
        };
        for (seed, score) in [(0, 0.90), (1, 0.92), (2, 0.40)] {
            finished_run(&at("", Algo::HyarTd3, seed), hm4, Algo::HyarTd3, seed, &[], score);
        }
        // Three seeds at the paper's line (0.93 - 0.02), two of them also run by the CODE.
        for (seed, score) in [(1, 0.95), (2, 0.93), (3, 0.90)] {
            let dir = at("dpg-actor", Algo::HyarTd3, seed);
            finished_run(&dir, hm4, Algo::HyarTd3, seed, &["profile=dpg-actor"], score);
        }
        finished_run(&at("", Algo::HyarDdpg, 0), hm4, Algo::HyarDdpg, 0, &[], 0.10);
        // At the line (0.88) on two seeds only, none of which the CODE has run.
        for (seed, score) in [(1, 0.91), (2, 0.90)] {
            let dir = at("twin-critic", Algo::HyarDdpg, seed);
            finished_run(&dir, hm4, Algo::HyarDdpg, seed, &["profile=twin-critic"], score);
        }
        // A CODE run left in a profile's folder: counted, and marked as another config.
        finished_run(
            &at("paper-ddpg-tau", Algo::HyarDdpg, 3),
            hm4,
            Algo::HyarDdpg,
            3,
            &[],
            0.20,
        );
        // A Table 8 row: in the table, not in the scaling figure.
        let dir = at("ablation-concat", Algo::HyarTd3, 0);
        finished_run(&dir, hm4, Algo::HyarTd3, 0, &["profile=ablation-concat"], 0.5);
        let grid = Grid {
            envs: vec![hm4],
            algos: Algo::HYAR.to_vec(),
            seeds: (0..5).collect(),
            overrides: Vec::new(),
            steps: None,
            config_dir: None,
            runs_dir: runs.clone(),
            results_dir: root.join("results"),
            jobs: 1,
            every_cell: false,
            progress_every: std::time::Duration::from_secs(600),
        };
        let md = std::fs::read_to_string(grid.summarise_profiles().unwrap()).unwrap();
        let has = |line: &str| assert!(md.lines().any(|l| l == line), "no line\n{line}\nin\n{md}");
        has(
            "| hard-move-4 | hyar-ddpg | 0.91 +- 0.03 | 0.88 | 0.100 (1) below | - | `paper-ddpg-tau` 0.200 (1) \
             (another config, see Runs); `twin-critic` 0.905 +- 0.005 (2), at the line on fewer than 3 seeds |",
        );
        has(
            "| hard-move-4 | hyar-td3 | 0.93 +- 0.02 | 0.91 | 0.740 +- 0.241 (3) below | `dpg-actor` 0.927 +- 0.021 \
             (3) | `ablation-concat` 0.500 (1) |",
        );
        has(
            "| hard-move-4 | hyar-td3 | `dpg-actor` | 1, 2, 3 | 0.927 +- 0.021 (3) | 0.927 +- 0.021 (3) | 0.660 +- \
             0.260 (2) | yes |",
        );
        has("| hard-move-4 | hyar-td3 | CODE defaults | 0, 1, 2 | 0.740 +- 0.241 (3) | 0.740 +- 0.241 (3) | - | no |");
        has(
            "| hard-move-4 | hyar-ddpg | `twin-critic` | 1, 2 | 0.905 +- 0.005 (2) | 0.905 +- 0.005 (2) | no CODE run \
             of these seeds | yes, on fewer than 3 seeds |",
        );
        assert!(
            md.contains("hard-move-4 hyar-ddpg seed 3 [paper-ddpg-tau]: 0.2000"),
            "{md}"
        );
        assert!(md.contains("under another config (ddpg.tau_actor"), "{md}");
        assert!(
            !md.contains("`release`"),
            "a profile without runs of a HyAR cell is not listed"
        );
        has("| hard-move-4 | hyar-td3 | `ablation-concat` | 0 | 0.500 (1) | 0.500 (1) | 0.900 (1) | no |");
        // The figure: a line per configuration with Hard Move runs, Table 8's rows left out.
        let svg = std::fs::read_to_string(root.join("results/scaling-profiles.svg")).unwrap();
        let labels: Vec<&str> = svg.lines().map(str::trim).collect();
        for want in ["CODE defaults", "dpg-actor", "twin-critic", "paper-ddpg-tau"] {
            assert!(labels.contains(&want), "{want} in the legend");
        }
        assert!(
            !svg.contains("ablation-concat"),
            "Table 8's rows have their own figures"
        );
        // The paper's hollow markers (radius 6) once per panel, with the CODE's line: its four Hard
        // Move values in each of the two panels, and the legend's key.
        assert_eq!(svg.matches("r=\"6\"").count(), 2 * 4 + 1, "{svg}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_cell_closes_at_the_papers_mean_minus_std_on_three_seeds() {
        // 0.46 - 0.25 is 0.21000000000000002 in f64: a mean of 0.21 is at the line all the same.
        assert!(reaches(0.21, (0.46, 0.25)));
        assert!(!reaches(0.209, (0.46, 0.25)));
        let p = (0.93, 0.02);
        let runs = |scores: &[f64]| {
            scores
                .iter()
                .enumerate()
                .map(|(i, &s)| (i as u64, s, s))
                .collect::<Vec<_>>()
        };
        assert!(closes(&runs(&[0.95, 0.92, 0.87]), p), "mean 0.9133");
        assert!(!closes(&runs(&[0.95, 0.92]), p), "two seeds are not enough");
        assert!(!closes(&runs(&[0.95, 0.92, 0.85]), p), "mean 0.9067");
    }
}
