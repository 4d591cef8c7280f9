//! The paper's t-SNE views of a trained HyAR agent's latent actions (Sec. 5, App. C, Figs. 8-9):
//!
//! - view (a), `tsne-z`: a 2-D t-SNE of the continuous latents z_x the greedy latent policy
//!   outputs, coloured by the discrete action their e decodes to (the paper: "latent continuous
//!   actions can be clustered by latent discrete actions, but there are multiple modes");
//! - view (b), `tsne-ez`: a 2-D t-SNE of the pairs (e, z_x), coloured by a 1-D t-SNE of the
//!   dynamics head's predicted state change delta_hat (the paper: "actions with a similar impact
//!   on the environment are relatively closer in the latent space").
//!
//! The states are those the trained policy visits: greedy episodes on the run's evaluation env.
//! Beside the pictures, two numbers say what a picture can only suggest: the k-nearest-neighbour
//! purity of view (a) (the share of a point's neighbours with its discrete action, against the
//! share random neighbours would have), and for view (b) how much closer neighbours' delta_hat
//! are than random pairs'.
//!
//! The t-SNE itself is the `bhtsne` crate's (exact, or Barnes-Hut for 2-D maps), seeded from our
//! own stream and run on one thread, so the same run and settings give the same files on any
//! machine.

use crate::envs::HybridEnv;
use crate::error::{Error, Result};
use crate::experiment::files;
use crate::experiment::plot::{both_formats, font, plot_err};
use crate::experiment::run::{AnyAgent, Run};
use crate::rng::Rng;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The t-SNE's settings (`hyar tsne --help`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TsneSettings {
    /// Greedy env steps to collect, one point each.
    pub samples: usize,
    /// The perplexity of every map (scikit-learn's default 30); at most (samples - 1) / 3.
    pub perplexity: f64,
    /// Optimisation iterations (the first 250 with early exaggeration 12).
    pub epochs: usize,
    /// Barnes-Hut's accuracy for the 2-D maps; 0: the exact gradient (the 1-D colour map is
    /// always exact).
    pub theta: f64,
    /// Seeds the maps' initial points.
    pub seed: u64,
    /// Neighbours per point for the purity and spread figures.
    pub neighbours: usize,
}

impl Default for TsneSettings {
    fn default() -> Self {
        TsneSettings {
            samples: 2000,
            perplexity: 30.0,
            epochs: 1000,
            theta: 0.5,
            seed: 0,
            neighbours: 10,
        }
    }
}

impl TsneSettings {
    /// A typed error naming the option at fault, before anything runs.
    pub fn check(&self) -> Result<()> {
        if self.samples < 4 {
            return Err(Error::config(
                "--samples",
                format!("must be at least 4, got {}", self.samples),
            ));
        }
        if !(self.perplexity.is_finite() && self.perplexity > 0.0) {
            return Err(Error::config(
                "--perplexity",
                format!("must be positive, got {}", self.perplexity),
            ));
        }
        let most = (self.samples - 1) / 3;
        if self.perplexity.floor() as usize > most {
            return Err(Error::config(
                "--perplexity",
                format!(
                    "{} is too large for {} samples: each point needs 3 x perplexity neighbours, so at most {most}",
                    self.perplexity, self.samples
                ),
            ));
        }
        if self.epochs == 0 {
            return Err(Error::config("--epochs", "must be at least 1"));
        }
        if !(self.theta.is_finite() && self.theta >= 0.0) {
            return Err(Error::config(
                "--theta",
                format!("must be 0 (exact) or positive, got {}", self.theta),
            ));
        }
        if self.neighbours == 0 || self.neighbours >= self.samples {
            return Err(Error::config(
                "--neighbours",
                format!("must be in 1..{}, got {}", self.samples, self.neighbours),
            ));
        }
        Ok(())
    }
}

/// One greedy step of the trained agent.
#[derive(Clone, Debug, PartialEq)]
pub struct LatentSample {
    /// The observation the action was chosen at.
    pub s: Vec<f32>,
    /// The discrete action e decoded to.
    pub k: usize,
    /// The actor's e.
    pub e: Vec<f32>,
    /// The actor's z_x (actor space).
    pub z: Vec<f32>,
    /// The dynamics head's predicted s' - s.
    pub delta_hat: Vec<f32>,
    /// The observed s' - s.
    pub delta: Vec<f64>,
}

/// `n` greedy steps of the run's HyAR agent on its evaluation env (whole episodes, the last
/// one cut at `n`), each with its latents and predicted and observed state change. Other
/// algorithms have no latent space: a typed error names the run's.
pub fn collect<E: HybridEnv>(run: &mut Run<E>, n: usize) -> Result<Vec<LatentSample>> {
    let algo = run.cfg.algo;
    let (agent, env) = run.agent_and_eval_env();
    let AnyAgent::Hyar(agent) = agent else {
        return Err(Error::config(
            "--run",
            format!("t-SNE shows HyAR's latent actions; this run trains {algo}, which has none"),
        ));
    };
    let mut out = Vec::with_capacity(n);
    let mut obs = env.reset().to_vec();
    while out.len() < n {
        let la = agent.latent_action(&obs)?;
        let step = env.step(la.k, &la.x)?;
        let next = env.obs();
        out.push(LatentSample {
            s: obs.iter().map(|&v| v as f32).collect(),
            k: la.k,
            e: la.e,
            z: la.z,
            delta_hat: la.delta_hat,
            delta: next.iter().zip(&obs).map(|(a, b)| a - b).collect(),
        });
        obs.clear();
        if step.done() {
            obs.extend_from_slice(env.reset());
        } else {
            obs.extend_from_slice(next);
        }
    }
    Ok(out)
}

/// A map of `rows` (equal lengths) into `D` = 1 or 2 dimensions, `D` values per row. Exact
/// when `theta` is 0 or `D` is 1; Barnes-Hut otherwise. One thread, initial points N(0, 1e-4)
/// from `seed`: the same rows and settings give the same bits.
pub fn embed<const D: usize>(rows: &[&[f32]], s: &TsneSettings) -> Result<Vec<f64>> {
    if D != 1 && D != 2 {
        return Err(Error::config("tsne", format!("maps into 1 or 2 dimensions, not {D}")));
    }
    let probe = TsneSettings {
        samples: rows.len(),
        ..*s
    };
    probe.check()?;
    if let Some(r) = rows
        .iter()
        .find(|r| r.len() != rows[0].len() || r.iter().any(|v| !v.is_finite()))
    {
        return Err(Error::config(
            "tsne",
            format!("every point needs {} finite values, got {:?}", rows[0].len(), r),
        ));
    }
    let mut rng = Rng::derive(s.seed, u64::from(D as u32));
    let init: Vec<f64> = (0..rows.len() * D).map(|_| rng.normal() * 1e-4).collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| Error::config("tsne", e.to_string()))?;
    let sq = |a: &&[f32], b: &&[f32]| -> f64 {
        a.iter()
            .zip(b.iter())
            .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
            .sum()
    };
    Ok(pool.install(|| match D {
        1 => {
            let mut t = bhtsne::tSNE::<f64, &[f32], 1>::new(rows);
            t.perplexity(s.perplexity).epochs(s.epochs).initial_embedding(init);
            t.exact(sq).embedding()
        }
        _ => {
            let mut t = bhtsne::tSNE::<f64, &[f32], 2>::new(rows);
            t.perplexity(s.perplexity).epochs(s.epochs).initial_embedding(init);
            if s.theta == 0.0 {
                t.exact(sq).embedding()
            } else {
                t.barnes_hut(s.theta, |a, b| sq(a, b).sqrt()).embedding()
            }
        }
    }))
}

/// Indices of the `k` nearest other rows of each row of `points` (`dim` values a row), by
/// Euclidean distance, ties to the lower index.
pub fn nearest(points: &[f64], dim: usize, k: usize) -> Vec<Vec<usize>> {
    let n = points.len() / dim;
    let row = |i: usize| &points[i * dim..(i + 1) * dim];
    let mut d: Vec<(f64, usize)> = Vec::with_capacity(n);
    (0..n)
        .map(|i| {
            d.clear();
            d.extend((0..n).filter(|&j| j != i).map(|j| {
                let s: f64 = row(i).iter().zip(row(j)).map(|(a, b)| (a - b).powi(2)).sum();
                (s, j)
            }));
            let k = k.min(d.len());
            if k < d.len() {
                d.select_nth_unstable_by(k, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            }
            d[..k].sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            d[..k].iter().map(|&(_, j)| j).collect()
        })
        .collect()
}

/// The mean share of each point's `k` nearest neighbours (in `points`, `dim` values a row) that
/// carry its label: 1 for perfectly separated labels, about [`chance_purity`] for a map that
/// ignores them.
pub fn knn_purity(points: &[f64], dim: usize, labels: &[usize], k: usize) -> f64 {
    let nn = nearest(points, dim, k);
    let per: f64 = nn
        .iter()
        .enumerate()
        .map(|(i, js)| js.iter().filter(|&&j| labels[j] == labels[i]).count() as f64 / js.len() as f64)
        .sum();
    per / labels.len() as f64
}

/// The purity random neighbours would give: the chance that another point shares a point's
/// label, sum over labels of n_l (n_l - 1) / (n (n - 1)).
pub fn chance_purity(labels: &[usize]) -> f64 {
    let n = labels.len() as f64;
    let mut counts = std::collections::BTreeMap::<usize, f64>::new();
    for &l in labels {
        *counts.entry(l).or_default() += 1.0;
    }
    counts.values().map(|c| c * (c - 1.0)).sum::<f64>() / (n * (n - 1.0))
}

/// How much closer the values (`vdim` a row) of map neighbours are than those of any two
/// points: the mean Euclidean distance between the values of each point and its `k` nearest
/// neighbours in `points` (`dim` a row), over the mean distance between all pairs' values.
/// Under 1: neighbours in the map have similar values; about 1: the map ignores them.
pub fn neighbour_spread(points: &[f64], dim: usize, values: &[f64], vdim: usize, k: usize) -> f64 {
    let n = values.len() / vdim;
    let v = |i: usize| &values[i * vdim..(i + 1) * vdim];
    let dist = |i: usize, j: usize| v(i).iter().zip(v(j)).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let nn = nearest(points, dim, k);
    let near: f64 = nn
        .iter()
        .enumerate()
        .flat_map(|(i, js)| js.iter().map(move |&j| (i, j)))
        .map(|(i, j)| dist(i, j))
        .sum::<f64>()
        / nn.iter().map(Vec::len).sum::<usize>() as f64;
    let mut all = 0.0;
    for i in 0..n {
        for j in i + 1..n {
            all += dist(i, j);
        }
    }
    let pairs = (n * (n - 1) / 2) as f64;
    near / (all / pairs)
}

/// What `hyar tsne` measured, written as `tsne.json` beside the figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TsneReport {
    /// The run directory it read.
    pub run: String,
    /// Its env, algorithm and seed.
    pub env: String,
    /// The algorithm.
    pub algo: String,
    /// The run seed.
    pub seed: u64,
    /// The checkpoint's RL env steps.
    pub total_steps: u64,
    /// The settings used.
    pub settings: TsneSettings,
    /// The env's discrete actions.
    pub num_actions: usize,
    /// How many of them the greedy policy chose.
    pub actions_used: usize,
    /// View (a): kNN purity of the discrete action among z_x's neighbours in z_x's own space.
    pub purity_latent: f64,
    /// View (a): the same in the 2-D map.
    pub purity_map: f64,
    /// View (a): the purity random neighbours would give.
    pub purity_chance: f64,
    /// View (b): neighbour spread of delta_hat in the (e, z_x) map (under 1: neighbours predict
    /// similar state changes).
    pub delta_hat_spread_map: f64,
    /// View (b): the same with the observed s' - s.
    pub delta_spread_map: f64,
}

/// A typed error naming `--out` if `dir` already holds an earlier analysis (its `tsne.json`),
/// which is never overwritten.
pub fn refuse_earlier(dir: &Path) -> Result<()> {
    let json = dir.join("tsne.json");
    if json.exists() {
        return Err(Error::config(
            "--out",
            format!("{} exists: an earlier t-SNE; give another --out", json.display()),
        ));
    }
    Ok(())
}

/// Everything `hyar tsne` computes for a run: the samples, the three maps and the report.
pub struct TsneViews {
    /// The greedy steps, one point each.
    pub samples: Vec<LatentSample>,
    /// View (a): 2-D map of z_x (x, y per sample).
    pub z_map: Vec<f64>,
    /// View (b): 2-D map of (e, z_x).
    pub ez_map: Vec<f64>,
    /// View (b)'s colour: 1-D map of delta_hat.
    pub delta_map: Vec<f64>,
    /// The figures.
    pub report: TsneReport,
}

/// Collects `s.samples` greedy steps of the run and computes both views and their figures,
/// telling `progress` what it starts on.
pub fn views<E: HybridEnv>(
    run: &mut Run<E>,
    run_name: &str,
    s: &TsneSettings,
    progress: &mut dyn FnMut(&str),
) -> Result<TsneViews> {
    s.check()?;
    progress(&format!("{} greedy steps of the trained policy", s.samples));
    let samples = collect(run, s.samples)?;
    let z: Vec<&[f32]> = samples.iter().map(|p| p.z.as_slice()).collect();
    let ez_rows: Vec<Vec<f32>> = samples
        .iter()
        .map(|p| p.e.iter().chain(&p.z).copied().collect())
        .collect();
    let ez: Vec<&[f32]> = ez_rows.iter().map(Vec::as_slice).collect();
    let dh: Vec<&[f32]> = samples.iter().map(|p| p.delta_hat.as_slice()).collect();
    progress("2-D t-SNE of z_x");
    let z_map = embed::<2>(&z, s)?;
    progress("2-D t-SNE of (e, z_x)");
    let ez_map = embed::<2>(&ez, s)?;
    progress("1-D t-SNE of the predicted s' - s");
    let delta_map = embed::<1>(&dh, s)?;
    let labels: Vec<usize> = samples.iter().map(|p| p.k).collect();
    let z_flat: Vec<f64> = samples.iter().flat_map(|p| p.z.iter().map(|&v| v as f64)).collect();
    let dh_flat: Vec<f64> = samples
        .iter()
        .flat_map(|p| p.delta_hat.iter().map(|&v| v as f64))
        .collect();
    let d_flat: Vec<f64> = samples.iter().flat_map(|p| p.delta.iter().copied()).collect();
    let (d2, sd) = (samples[0].z.len(), samples[0].delta.len());
    let mut used = labels.clone();
    used.sort_unstable();
    used.dedup();
    let report = TsneReport {
        run: run_name.to_string(),
        env: run.cfg.env.to_string(),
        algo: run.cfg.algo.to_string(),
        seed: run.cfg.seed,
        total_steps: run.total_steps,
        settings: *s,
        num_actions: run.env().action_space().num_actions(),
        actions_used: used.len(),
        purity_latent: knn_purity(&z_flat, d2, &labels, s.neighbours),
        purity_map: knn_purity(&z_map, 2, &labels, s.neighbours),
        purity_chance: chance_purity(&labels),
        delta_hat_spread_map: neighbour_spread(&ez_map, 2, &dh_flat, sd, s.neighbours),
        delta_spread_map: neighbour_spread(&ez_map, 2, &d_flat, sd, s.neighbours),
    };
    Ok(TsneViews {
        samples,
        z_map,
        ez_map,
        delta_map,
        report,
    })
}

impl TsneViews {
    /// Writes `tsne-z.{png,svg}`, `tsne-ez.{png,svg}`, `tsne.csv` (one row per sample: k, e,
    /// z, delta_hat, delta and the three maps' coordinates) and last `tsne.json` into `dir`
    /// (created if missing). A folder that already holds a `tsne.json` is refused before
    /// anything is written: an earlier analysis is never overwritten.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let io = |p: &Path, e: std::io::Error| Error::config("--out", format!("{}: {e}", p.display()));
        refuse_earlier(dir)?;
        let json = dir.join("tsne.json");
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let csv = dir.join("tsne.csv");
        files::write_atomic(&csv, self.csv().as_bytes()).map_err(|e| io(&csv, e))?;
        font();
        let r = &self.report;
        let who = format!("{} {} seed {}, {} steps", r.env, r.algo, r.seed, r.total_steps);
        let labels: Vec<usize> = self.samples.iter().map(|p| p.k).collect();
        let title_a = format!("{who}: t-SNE of z_x, colour = discrete action");
        let note_a = format!(
            "{} points, {} of {} actions; {}-NN purity {:.2} (chance {:.2}, in z_x {:.2})",
            self.samples.len(),
            r.actions_used,
            r.num_actions,
            r.settings.neighbours,
            r.purity_map,
            r.purity_chance,
            r.purity_latent
        );
        Scatter {
            points: &self.z_map,
            title: &title_a,
            note: &note_a,
            colour: Colouring::Classes(&labels, r.num_actions),
        }
        .write(&dir.join("tsne-z"))?;
        let title_b = format!("{who}: t-SNE of (e, z_x), colour = 1-D t-SNE of predicted s' - s");
        let note_b = format!(
            "{} points; {}-NN spread of predicted s' - s {:.2}, of observed {:.2} (1 = random)",
            self.samples.len(),
            r.settings.neighbours,
            r.delta_hat_spread_map,
            r.delta_spread_map
        );
        Scatter {
            points: &self.ez_map,
            title: &title_b,
            note: &note_b,
            colour: Colouring::Gradient(&self.delta_map),
        }
        .write(&dir.join("tsne-ez"))?;
        let text = serde_json::to_string_pretty(r).map_err(|e| Error::config("tsne.json", e.to_string()))?;
        files::write_atomic(&json, format!("{text}\n").as_bytes()).map_err(|e| io(&json, e))
    }

    /// The samples and maps as CSV text.
    fn csv(&self) -> String {
        use std::fmt::Write as _;
        let p0 = &self.samples[0];
        let mut head = vec!["sample".to_string(), "k".to_string()];
        let named = |p: &'static str, n: usize| (0..n).map(move |i| format!("{p}{i}"));
        head.extend(named("e", p0.e.len()));
        head.extend(named("z", p0.z.len()));
        head.extend(named("delta_hat", p0.delta_hat.len()));
        head.extend(named("delta", p0.delta.len()));
        head.extend(["z_map_x", "z_map_y", "ez_map_x", "ez_map_y", "delta_hat_map"].map(String::from));
        let mut out = head.join(",");
        out.push('\n');
        for (i, p) in self.samples.iter().enumerate() {
            write!(out, "{i},{}", p.k).expect("a String takes writes");
            for v in p.e.iter().chain(&p.z).chain(&p.delta_hat) {
                write!(out, ",{v}").expect("a String takes writes");
            }
            for v in &p.delta {
                write!(out, ",{v}").expect("a String takes writes");
            }
            let m = [
                self.z_map[2 * i],
                self.z_map[2 * i + 1],
                self.ez_map[2 * i],
                self.ez_map[2 * i + 1],
                self.delta_map[i],
            ];
            for v in m {
                write!(out, ",{v}").expect("a String takes writes");
            }
            out.push('\n');
        }
        out
    }
}

/// Class colourings with at most this many classes get a legend.
const LEGEND_CLASSES: usize = 16;

/// How a scatter's points are coloured.
enum Colouring<'a> {
    /// By class (label, number of classes): evenly spaced hues.
    Classes(&'a [usize], usize),
    /// By a value per point: a dark-blue to yellow ramp from its minimum to its maximum.
    Gradient(&'a [f64]),
}

/// One t-SNE figure.
struct Scatter<'a> {
    /// x, y per point.
    points: &'a [f64],
    title: &'a str,
    note: &'a str,
    colour: Colouring<'a>,
}

impl Scatter<'_> {
    /// `name`.png and `name`.svg.
    fn write(&self, name: &Path) -> Result<()> {
        let size = (900, 760);
        both_formats(name, "--out", |svg, png| {
            self.draw(SVGBackend::new(svg, size).into_drawing_area())?;
            self.draw(BitMapBackend::new(png, size).into_drawing_area())
        })
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, plotters::coord::Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = plot_err("tsne");
        root.fill(&WHITE).map_err(&err)?;
        let range = |o: usize| {
            let v = self.points.iter().skip(o).step_by(2);
            let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| (l.min(x), h.max(x)));
            let pad = 0.05 * (hi - lo).max(1e-9);
            (lo - pad)..(hi + pad)
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(self.title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(44)
            .build_cartesian_2d(range(0), range(1))
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.note)
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 14))
            .draw()
            .map_err(&err)?;
        let dot = |p: &[f64], c: RGBColor| Circle::new((p[0], p[1]), 3, c.mix(0.8).filled());
        match &self.colour {
            // Up to LEGEND_CLASSES classes, one series each with a legend entry.
            Colouring::Classes(labels, n) if *n <= LEGEND_CLASSES => {
                for k in 0..*n {
                    let c = class_colour(k, *n);
                    let mine = || {
                        self.points
                            .chunks_exact(2)
                            .zip(labels.iter())
                            .filter(move |&(_, &l)| l == k)
                    };
                    if mine().next().is_none() {
                        continue;
                    }
                    chart
                        .draw_series(mine().map(|(p, _)| dot(p, c)))
                        .map_err(&err)?
                        .label(format!("k = {k}"))
                        .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()
                    .map_err(&err)?;
            }
            Colouring::Classes(labels, n) => {
                let dots = self.points.chunks_exact(2).zip(labels.iter());
                chart
                    .draw_series(dots.map(|(p, &k)| dot(p, class_colour(k, *n))))
                    .map_err(&err)?;
            }
            Colouring::Gradient(v) => {
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| (l.min(x), h.max(x)));
                let dots = self.points.chunks_exact(2).zip(v.iter());
                chart
                    .draw_series(dots.map(|(p, &x)| dot(p, ramp((x - lo) / (hi - lo).max(1e-12)))))
                    .map_err(&err)?;
            }
        }
        root.present().map_err(&err)
    }
}

/// Class `k` of `n`: hues spread around the wheel, alternating lightness so neighbours in k
/// differ when n is large.
fn class_colour(k: usize, n: usize) -> RGBColor {
    let h = k as f64 / n.max(1) as f64;
    let l = if k.is_multiple_of(2) { 0.45 } else { 0.6 };
    let c = HSLColor(h, 0.75, l).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// A viridis-like ramp for t in [0, 1]: dark blue, teal, green, yellow.
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}
