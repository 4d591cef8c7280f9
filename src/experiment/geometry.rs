//! The geometry of a trained HyAR agent's discrete embedding, to diagnose what a learning curve
//! cannot show: how far apart the K rows e_k of the embedding table are, how close the greedy
//! policy's e sits to the edge of its action's cell (decoding picks the nearest row, so the
//! cells are the rows' Voronoi cells), and how often exploration noise of a given sigma carries
//! e into another action's cell (HyAR explores with N(0, sigma^2) added to e, then clipped to
//! [-1, 1]). Read at checkpoints along a run, these say whether the cells shrink or the policy
//! drifts to their edges as the representation keeps training; the critic's push on the greedy
//! e towards the origin (where the cells meet) or away, as dQ/de and after the CODE's inverting
//! gradients, says what moves it.
//!
//! The states are those the greedy policy visits on the run's evaluation env (as `hyar tsne`).
//! Distances are Euclidean in e-space, computed in f64 from the rows as decoding uses them and
//! at the e decoding searches: the actor's e, or under the PAPER's LSC on e
//! (`repr.lsc_rescale_e`) that e mapped into the rows' central range. Noise is drawn where
//! exploration draws it, on the actor's e, before that map.

use crate::envs::HybridEnv;
use crate::error::{Error, Result};
use crate::experiment::files;
use crate::experiment::run::{AnyAgent, Run};
use crate::experiment::tsne::{LatentSample, collect};
use crate::nn::grad_ops::invert_gradients;
use crate::repr::LatentBounds;
use crate::rng::Rng;
use ndarray::{Array2, ArrayView2, s};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `hyar geometry`'s settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeometrySettings {
    /// Greedy env steps to collect, one e each.
    pub samples: usize,
    /// The noise levels whose cell-crossing rate is measured.
    pub sigmas: Vec<f64>,
    /// Noise draws per sample and sigma.
    pub draws: usize,
    /// Seeds the noise draws.
    pub seed: u64,
}

impl Default for GeometrySettings {
    fn default() -> Self {
        GeometrySettings {
            samples: 2000,
            // The CODE explores at 0.1 after its first 1000 episodes (1.0 before).
            sigmas: vec![0.05, 0.1, 0.2],
            draws: 20,
            seed: 0,
        }
    }
}

impl GeometrySettings {
    /// A typed error naming the option at fault, before anything runs.
    pub fn check(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(Error::config("--samples", "must be at least 1"));
        }
        if self.draws == 0 {
            return Err(Error::config("--draws", "must be at least 1"));
        }
        if let Some(s) = self.sigmas.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return Err(Error::config(
                "--sigma",
                format!("every noise level must be finite and at least 0, got {s}"),
            ));
        }
        Ok(())
    }
}

/// Order statistics of a set of distances.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// The smallest.
    pub min: f64,
    /// The 10th percentile (nearest rank).
    pub p10: f64,
    /// The median (nearest rank).
    pub median: f64,
    /// The 90th percentile (nearest rank).
    pub p90: f64,
    /// The largest.
    pub max: f64,
    /// The mean.
    pub mean: f64,
}

impl Spread {
    /// The statistics of `v` (not empty, no NaN).
    pub fn of(v: &[f64]) -> Spread {
        assert!(!v.is_empty(), "Spread of no values");
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let at = |q: f64| s[((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
        Spread {
            min: s[0],
            p10: at(0.1),
            median: at(0.5),
            p90: at(0.9),
            max: s[s.len() - 1],
            mean: s.iter().sum::<f64>() / s.len() as f64,
        }
    }
}

/// The squared Euclidean distance between two vectors, in f64.
fn sq_dist<'a>(a: impl IntoIterator<Item = &'a f32>, b: impl IntoIterator<Item = &'a f32>) -> f64 {
    a.into_iter().zip(b).map(|(&x, &y)| (x as f64 - y as f64).powi(2)).sum()
}

/// The Euclidean norm of a vector, in f64.
fn norm<'a>(v: impl IntoIterator<Item = &'a f32>) -> f64 {
    v.into_iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt()
}

/// The row of `table` nearest to `e` (the lowest index among ties) and the distances to the
/// nearest and the second-nearest row. `table` needs at least two rows.
pub fn two_nearest(table: ArrayView2<f32>, e: &[f32]) -> (usize, f64, f64) {
    assert!(table.nrows() >= 2 && table.ncols() == e.len());
    let (mut best, mut d1, mut d2) = (0, f64::INFINITY, f64::INFINITY);
    for (k, row) in table.rows().into_iter().enumerate() {
        let d = sq_dist(row, e);
        if d < d1 {
            d2 = d1;
            (best, d1) = (k, d);
        } else if d < d2 {
            d2 = d;
        }
    }
    (best, d1.sqrt(), d2.sqrt())
}

/// Each row's distance to the nearest other row (at least two rows).
pub fn row_spacing(table: ArrayView2<f32>) -> Vec<f64> {
    (0..table.nrows())
        .map(|i| {
            let r = table.row(i);
            (0..table.nrows())
                .filter(|&j| j != i)
                .map(|j| sq_dist(r, table.row(j)).sqrt())
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// `e` (the actor's, clipped) where decoding searches the nearest row: mapped in place by
/// `map`, the PAPER's LSC on e, or left as it is (the CODE's).
pub fn to_decoded(map: Option<&LatentBounds<f32>>, e: &mut [f32]) {
    if let Some(b) = map {
        for (j, v) in e.iter_mut().enumerate() {
            *v = b.to_latent_value(j, *v);
        }
    }
}

/// The share of noisy copies clip(e + N(0, sigma^2), -1, 1) of each actor-space e in `es`
/// that decode to another action than `own` (the action each e decodes to), over `draws`
/// copies of each; the nearest row searched at the e decoding searches (`map`: see
/// [`to_decoded`]).
pub fn crossing_rate(
    table: ArrayView2<f32>,
    es: &[&[f32]],
    own: &[usize],
    map: Option<&LatentBounds<f32>>,
    sigma: f64,
    draws: usize,
    rng: &mut Rng,
) -> f64 {
    assert_eq!(es.len(), own.len());
    let mut noisy = vec![0.0f32; table.ncols()];
    let mut crossed = 0usize;
    for (e, &k) in es.iter().zip(own) {
        for _ in 0..draws {
            for (n, &v) in noisy.iter_mut().zip(e.iter()) {
                *n = (v as f64 + sigma * rng.normal()).clamp(-1.0, 1.0) as f32;
            }
            to_decoded(map, &mut noisy);
            if two_nearest(table, &noisy).0 != k {
                crossed += 1;
            }
        }
    }
    crossed as f64 / (es.len() * draws) as f64
}

/// How much of a set of pushes `g` on actions `a` (rows, each in [-1, 1]^d) points towards the
/// box's centre, the origin: -mean_n <g_n, a_n>/|a_n| / mean_n |g_n|, from -1 (all outward) to
/// 1 (all inward); 0 for pushes that are on average tangential or for pushes (or actions) of
/// zero. The actor step moves each output along its push, so a positive figure drifts the
/// greedy e towards the origin, where the rows' cells meet.
pub fn inward_push(g: ArrayView2<f32>, a: ArrayView2<f32>) -> f64 {
    let (mut radial, mut size) = (0.0, 0.0);
    for (g, a) in g.rows().into_iter().zip(a.rows()) {
        let an = norm(a);
        if an > 0.0 {
            radial -= g.iter().zip(a).map(|(&g, &a)| g as f64 * a as f64).sum::<f64>() / an;
        }
        size += norm(g);
    }
    if size > 0.0 { radial / size } else { 0.0 }
}

/// What `hyar geometry` measures on one checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// The run directory it read.
    pub run: String,
    /// Its env.
    pub env: String,
    /// Its algorithm.
    pub algo: String,
    /// The run seed.
    pub seed: u64,
    /// The checkpoint's RL env steps.
    pub total_steps: u64,
    /// The settings used.
    pub settings: GeometrySettings,
    /// K.
    pub num_actions: usize,
    /// d1.
    pub embed_dim: usize,
    /// Each row's distance to its nearest other row.
    pub row_spacing: Spread,
    /// The rows' Euclidean norms.
    pub row_norm: Spread,
    /// How many actions the greedy policy chose over the samples.
    pub actions_used: usize,
    /// Whether decoding maps the actor's e into the rows' range first (the PAPER's LSC on e);
    /// the distances below are taken at the mapped e if so.
    #[serde(default)]
    pub e_mapped: bool,
    /// The share of the greedy samples whose nearest row, as measured here, is the action the
    /// policy took (1 but for ties that f32 and f64 distances break apart): the distances are
    /// taken where decoding takes them.
    #[serde(default)]
    pub nearest_is_taken: f64,
    /// Over the greedy samples: e's Euclidean norm (rows on a shell of radius r and e near 0
    /// put e about r from every row, on the edge of many cells).
    pub e_norm: Spread,
    /// Over the greedy samples: the distance from e to its nearest row.
    pub to_nearest: Spread,
    /// Over the greedy samples: the second-nearest row's distance minus the nearest's (0: on a
    /// cell's edge).
    pub margin: Spread,
    /// Per sigma of the settings, the share of noisy e decoding to another action.
    pub crossing: Vec<f64>,
    /// [`inward_push`] of the critic's dQ/de at the greedy e (the actor step's push under
    /// plain DPG): its own pull of e towards the origin.
    #[serde(default)]
    pub inward_push_dpg: f64,
    /// [`inward_push`] of that dQ/de after inverting gradients (bounds [-1, 1], the CODE's
    /// actor step): each push shrunk as e nears the bound it points to and grown on the way
    /// back, so pushes of either sign in equal measure pull e inwards.
    #[serde(default)]
    pub inward_push_inverting: f64,
    /// The run's own exploration sigma for its next training episode.
    pub exploration_sigma: f64,
    /// Per latent dimension, the LSC range (upper - lower) the actor's z maps into.
    pub lsc_width: Vec<f64>,
    /// RSC's reference dynamics error from the last LSC pass.
    pub d_ref: f64,
}

/// Measures the geometry of the run's embedding over `s.samples` greedy steps, telling
/// `progress` what it starts on. A run of an algorithm without latent actions, or an env with a
/// single discrete action, is a typed error.
pub fn geometry<E: HybridEnv>(
    run: &mut Run<E>,
    run_name: &str,
    s: &GeometrySettings,
    progress: &mut dyn FnMut(&str),
) -> Result<Geometry> {
    s.check()?;
    let algo = run.cfg.algo;
    let num_actions = run.env().action_space().num_actions();
    if !algo.is_hyar() {
        return Err(Error::config(
            "--run",
            format!("the embedding's geometry is HyAR's; this run trains {algo}, which has none"),
        ));
    }
    if num_actions < 2 {
        return Err(Error::config(
            "--run",
            "the env has one discrete action: there are no cells to measure",
        ));
    }
    progress(&format!("{} greedy steps of the trained policy", s.samples));
    let samples = collect(run, s.samples)?;
    let AnyAgent::Hyar(agent) = run.agent() else {
        unreachable!("collect refuses runs without latent actions")
    };
    let table = agent.embedding_rows();
    let map = agent.e_latent_bounds();
    let actor_es: Vec<&[f32]> = samples.iter().map(|p| p.e.as_slice()).collect();
    let decoded: Vec<Vec<f32>> = actor_es
        .iter()
        .map(|e| {
            let mut v = e.to_vec();
            to_decoded(map, &mut v);
            v
        })
        .collect();
    let es: Vec<&[f32]> = decoded.iter().map(Vec::as_slice).collect();
    let near: Vec<(usize, f64, f64)> = es.iter().map(|e| two_nearest(table, e)).collect();
    let taken = near.iter().zip(&samples).filter(|(n, p)| n.0 == p.k).count();
    let own: Vec<usize> = near.iter().map(|n| n.0).collect();
    let mut used: Vec<usize> = samples.iter().map(|p| p.k).collect();
    used.sort_unstable();
    used.dedup();
    let norms: Vec<f64> = table.rows().into_iter().map(norm).collect();
    let mut rng = Rng::new(s.seed);
    let mut crossing = Vec::with_capacity(s.sigmas.len());
    for &sigma in &s.sigmas {
        progress(&format!("cell crossings at sigma {sigma}"));
        crossing.push(crossing_rate(table, &actor_es, &own, map, sigma, s.draws, &mut rng));
    }
    // The critic's push on the greedy actions, e's part of it before and after inverting
    // gradients.
    let (d1, d2) = (table.ncols(), samples[0].z.len());
    let rows = |f: &dyn Fn(&LatentSample) -> Vec<f32>, w: usize| {
        Array2::from_shape_vec((samples.len(), w), samples.iter().flat_map(f).collect())
            .expect("every sample has the same dimensions")
    };
    let states = rows(&|p| p.s.clone(), samples[0].s.len());
    let actions = rows(&|p| [&p.e[..], &p.z[..]].concat(), d1 + d2);
    let g = agent.action_gradient(states.view(), actions.view())?;
    let (a_e, g_e) = (actions.slice(s![.., ..d1]), g.slice(s![.., ..d1]));
    let mut g_inv = g_e.to_owned();
    invert_gradients(g_inv.view_mut(), a_e, -1.0, 1.0);
    let b = agent.latent_bounds();
    Ok(Geometry {
        run: run_name.to_string(),
        env: run.cfg.env.to_string(),
        algo: algo.to_string(),
        seed: run.cfg.seed,
        total_steps: run.total_steps,
        settings: s.clone(),
        num_actions,
        embed_dim: table.ncols(),
        row_spacing: Spread::of(&row_spacing(table)),
        row_norm: Spread::of(&norms),
        actions_used: used.len(),
        e_mapped: map.is_some(),
        nearest_is_taken: taken as f64 / samples.len() as f64,
        e_norm: Spread::of(&es.iter().map(|&e| norm(e)).collect::<Vec<_>>()),
        to_nearest: Spread::of(&near.iter().map(|n| n.1).collect::<Vec<_>>()),
        margin: Spread::of(&near.iter().map(|n| n.2 - n.1).collect::<Vec<_>>()),
        crossing,
        inward_push_dpg: inward_push(g_e, a_e),
        inward_push_inverting: inward_push(g_inv.view(), a_e),
        exploration_sigma: agent.exploration_sigma(),
        lsc_width: b.lower.iter().zip(&b.upper).map(|(&l, &u)| (u - l) as f64).collect(),
        d_ref: agent.d_ref(),
    })
}

/// A typed error naming `--out` if `path` exists: an earlier measurement is never overwritten.
pub fn refuse_existing(path: &Path) -> Result<()> {
    if path.exists() {
        return Err(Error::config(
            "--out",
            format!("{} exists: an earlier measurement; give another --out", path.display()),
        ));
    }
    Ok(())
}

impl Geometry {
    /// Writes the figures as JSON to `path` (refused if it exists).
    pub fn write(&self, path: &Path) -> Result<()> {
        refuse_existing(path)?;
        let json = serde_json::to_string_pretty(self).map_err(|e| Error::config("--out", e.to_string()))?;
        files::write_atomic(path, json.as_bytes())
            .map_err(|e| Error::config("--out", format!("{}: {e}", path.display())))
    }

    /// This checkpoint's row of [`along_header`]'s table.
    pub fn along_row(&self) -> String {
        let mut cells: Vec<String> = ALONG.iter().map(|(_, f)| f(self).to_string()).collect();
        cells.splice(
            ALONG_CROSSING_AT..ALONG_CROSSING_AT,
            self.crossing.iter().map(f64::to_string),
        );
        cells.join(",")
    }
}

/// A column of `along.csv`: its name and how a checkpoint's figures give it.
type Column = (&'static str, fn(&Geometry) -> f64);

/// The columns of `along.csv` but the crossing rates, which go in at [`ALONG_CROSSING_AT`]:
/// each one's name and figure, so the header and the rows cannot drift apart.
const ALONG: [Column; 12] = [
    ("total_steps", |g| g.total_steps as f64),
    ("actions_used", |g| g.actions_used as f64),
    ("row_spacing_median", |g| g.row_spacing.median),
    ("row_norm_median", |g| g.row_norm.median),
    ("e_norm_median", |g| g.e_norm.median),
    ("to_nearest_median", |g| g.to_nearest.median),
    ("margin_p10", |g| g.margin.p10),
    ("margin_median", |g| g.margin.median),
    ("inward_push_dpg", |g| g.inward_push_dpg),
    ("inward_push_inverting", |g| g.inward_push_inverting),
    ("exploration_sigma", |g| g.exploration_sigma),
    ("d_ref", |g| g.d_ref),
];

/// Where in [`ALONG`] the crossing rates' columns go: after the pushes.
const ALONG_CROSSING_AT: usize = 10;

/// The header of `hyar geometry --kept`'s table along a run (`along.csv`): a row per
/// checkpoint, the medians of its spreads, the margin's 10th percentile, both pushes, the
/// crossing rate at each of `sigmas` and the run's own exploration sigma and D_ref.
pub fn along_header(sigmas: &[f64]) -> String {
    let mut names: Vec<String> = ALONG.iter().map(|(n, _)| n.to_string()).collect();
    names.splice(
        ALONG_CROSSING_AT..ALONG_CROSSING_AT,
        sigmas.iter().map(|s| format!("crossing_sigma_{s}")),
    );
    names.join(",")
}

/// A typed error naming `--out` unless `folder` is new or empty: `--kept` writes several files
/// there, and an earlier measurement is never overwritten or mixed with a new one.
pub fn refuse_nonempty(folder: &Path) -> Result<()> {
    let mut entries = match std::fs::read_dir(folder) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::config("--out", format!("{}: {e}", folder.display()))),
    };
    if let Some(entry) = entries.next() {
        let name = entry
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .unwrap_or_default();
        return Err(Error::config(
            "--out",
            format!(
                "{} is not empty (it holds {name}): an earlier measurement; give a new folder",
                folder.display()
            ),
        ));
    }
    Ok(())
}

/// Writes each checkpoint's figures (`geometry-<steps>.json`, the name a single measurement
/// takes) and the table along the run (`along.csv`, [`along_header`]) into `folder`, new or
/// empty ([`refuse_nonempty`]); the table last, so a folder holding it holds every file.
pub fn write_along(folder: &Path, along: &[Geometry]) -> Result<()> {
    refuse_nonempty(folder)?;
    let fail = |e: std::io::Error| Error::config("--out", format!("{}: {e}", folder.display()));
    std::fs::create_dir_all(folder).map_err(fail)?;
    let sigmas = along.first().map_or(&[][..], |g| &g.settings.sigmas[..]);
    let mut table = along_header(sigmas);
    table.push('\n');
    for g in along {
        g.write(&folder.join(format!("geometry-{}.json", g.total_steps)))?;
        table.push_str(&g.along_row());
        table.push('\n');
    }
    files::write_atomic(&folder.join("along.csv"), table.as_bytes()).map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn two_nearest_gives_the_row_and_both_distances() {
        let t = array![[-1.0f32, 0.0], [1.0, 0.0], [0.0, 2.0]];
        let (k, d1, d2) = two_nearest(t.view(), &[0.5, 0.0]);
        assert_eq!(k, 1);
        assert!((d1 - 0.5).abs() < 1e-12 && (d2 - 1.5).abs() < 1e-12, "{d1} {d2}");
        // The second-nearest found after the nearest, and a tie going to the lower index.
        let (k, d1, d2) = two_nearest(t.view(), &[0.0, 1.9]);
        assert_eq!(k, 2);
        assert!((d1 - 0.1).abs() < 1e-6 && (d2 - (1.0f64 + 1.9 * 1.9).sqrt()).abs() < 1e-6);
        let (k, d1, d2) = two_nearest(t.view(), &[0.0, 0.0]);
        assert_eq!((k, d1, d2), (0, 1.0, 1.0));
    }

    #[test]
    fn row_spacing_is_each_rows_nearest_other_row() {
        let t = array![[0.0f32, 0.0], [0.0, 1.0], [3.0, 0.0]];
        assert_eq!(row_spacing(t.view()), vec![1.0, 1.0, 3.0]);
    }

    /// Two cells split at x = 0: e at x = 0.5 crosses when its noise is below -0.5, with
    /// probability Phi(-0.5 / sigma); clipping to [-1, 1] keeps the sign. 20000 draws: a
    /// standard error under 0.003.
    #[test]
    fn crossing_rate_is_the_chance_that_noise_carries_e_over_the_edge() {
        let t = array![[-1.0f32, 0.0], [1.0, 0.0]];
        let e = [0.5f32, 0.3];
        let mut rng = Rng::new(1);
        assert_eq!(crossing_rate(t.view(), &[&e], &[1], None, 0.0, 100, &mut rng), 0.0);
        // Phi(-1) and Phi(-2.5).
        for (sigma, want) in [(0.5, 0.158_655), (0.2, 0.006_210)] {
            let got = crossing_rate(t.view(), &[&e, &e], &[1, 1], None, sigma, 10_000, &mut rng);
            assert!((got - want).abs() < 0.012, "sigma {sigma}: {got} against {want}");
        }
        // Noise far larger than the table: about half the draws land on the other side.
        let got = crossing_rate(t.view(), &[&e], &[1], None, 100.0, 20_000, &mut rng);
        assert!((got - 0.5).abs() < 0.012, "{got}");
        // The noisy e is clipped to [-1, 1], as exploration clips it: a row whose cell starts
        // beyond 1 (the edge at x = 1.05) is never reached.
        let far = array![[0.5f32, 0.0], [1.6, 0.0]];
        assert_eq!(
            crossing_rate(far.view(), &[&[0.5, 0.0]], &[0], None, 100.0, 1000, &mut rng),
            0.0
        );
    }

    /// Under the PAPER's LSC on e the noise is drawn on the actor's e and the row searched at
    /// the mapped e: here the map takes [-1, 1] onto [0.1, 1], right of the edge at x = 0, so
    /// no noise, however large, crosses, where unmapped half the draws do.
    #[test]
    fn crossing_rate_searches_where_decoding_searches() {
        let t = array![[-1.0f32, 0.0], [1.0, 0.0]];
        let map = LatentBounds::new(vec![0.1f32, -1.0], vec![1.0, 1.0]).unwrap();
        let e = [-0.5f32, 0.3];
        let mut rng = Rng::new(3);
        assert_eq!(
            crossing_rate(t.view(), &[&e], &[1], Some(&map), 100.0, 2000, &mut rng),
            0.0
        );
        let got = crossing_rate(t.view(), &[&e], &[0], None, 100.0, 2000, &mut rng);
        assert!((got - 0.5).abs() < 0.04, "{got}");
        // e = -0.5 maps to 0.325, nearer the right row; unmapped it is nearer the left one.
        let mut v = e;
        to_decoded(Some(&map), &mut v);
        assert!((v[0] - 0.325).abs() < 1e-6 && (v[1] - 0.3).abs() < 1e-6, "{v:?}");
        assert_eq!(two_nearest(t.view(), &v).0, 1);
        assert_eq!(two_nearest(t.view(), &e).0, 0);
    }

    /// A push of either sign in equal measure is no pull under plain DPG and a pull inwards
    /// after inverting gradients: at a = 0.5, +1 shrinks to 0.25 and -1 grows to -0.75.
    #[test]
    fn inward_push_measures_the_pull_towards_the_centre() {
        let a = array![[0.5f32, 0.0], [0.5, 0.0]];
        let g = array![[1.0f32, 0.0], [-1.0, 0.0]];
        assert_eq!(inward_push(g.view(), a.view()), 0.0);
        let mut gi = g.clone();
        invert_gradients(gi.view_mut(), a.view(), -1.0, 1.0);
        assert_eq!(gi, array![[0.25f32, 0.0], [-0.75, 0.0]]);
        // -mean(<g, a>/|a|) / mean |g| = -(0.25 - 0.75)/2 / 0.5.
        assert!((inward_push(gi.view(), a.view()) - 0.5).abs() < 1e-12);
        // All outward, all inward, all tangential; nothing to measure.
        assert_eq!(
            inward_push(array![[2.0f32, 0.0]].view(), array![[0.5f32, 0.0]].view()),
            -1.0
        );
        assert_eq!(
            inward_push(array![[0.0f32, -3.0]].view(), array![[0.0f32, 0.2]].view()),
            1.0
        );
        assert_eq!(
            inward_push(array![[0.0f32, 1.0]].view(), array![[0.7f32, 0.0]].view()),
            0.0
        );
        assert_eq!(
            inward_push(array![[0.0f32, 0.0]].view(), array![[0.7f32, 0.0]].view()),
            0.0
        );
        // At the origin there is no inward, only the push's size.
        assert_eq!(
            inward_push(array![[1.0f32, 0.0]].view(), array![[0.0f32, 0.0]].view()),
            0.0
        );
    }

    #[test]
    fn spread_takes_nearest_rank_percentiles() {
        // 15 values: the ranks 1.5, 7.5 and 13.5 round up.
        let v: Vec<f64> = (1..=15).rev().map(f64::from).collect();
        let s = Spread::of(&v);
        assert_eq!((s.min, s.p10, s.median, s.p90, s.max), (1.0, 2.0, 8.0, 14.0, 15.0));
        assert!((s.mean - 8.0).abs() < 1e-12);
        let one = Spread::of(&[4.0]);
        assert_eq!(
            (one.min, one.p10, one.median, one.p90, one.max, one.mean),
            (4.0, 4.0, 4.0, 4.0, 4.0, 4.0)
        );
    }

    #[test]
    fn bad_settings_are_typed_errors_naming_the_option() {
        let ok = GeometrySettings::default();
        ok.check().unwrap();
        for (bad, name) in [
            (
                GeometrySettings {
                    samples: 0,
                    ..ok.clone()
                },
                "--samples",
            ),
            (GeometrySettings { draws: 0, ..ok.clone() }, "--draws"),
            (
                GeometrySettings {
                    sigmas: vec![0.1, -0.1],
                    ..ok.clone()
                },
                "--sigma",
            ),
            (
                GeometrySettings {
                    sigmas: vec![f64::NAN],
                    ..ok.clone()
                },
                "--sigma",
            ),
        ] {
            let err = bad.check().unwrap_err().to_string();
            assert!(err.contains(name), "{err}");
        }
    }
}
