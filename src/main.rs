//! The `hyar` command line.

use clap::{Parser, Subcommand, ValueEnum};
use hyar::nn::gradcheck::REL_TOL;
use hyar::repr::{ActionRepr, DynamicsHead, Fusion, LossWeights, ReprBatch, ReprConfig};
use hyar::rng::Rng;
use ndarray::Array2;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hyar",
    version,
    about = "HyAR (Hybrid Action Representation, ICLR 2022) and its baselines, in pure Rust"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Audit the representation model's backward pass against finite differences (f64).
    Audit(AuditArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum FusionArg {
    Product,
    Concat,
}

#[derive(Clone, Copy, ValueEnum)]
enum HeadArg {
    Cascaded,
    Parallel,
}

#[derive(Clone, Copy, ValueEnum)]
enum LossArg {
    /// 1 dyn + 2 rec + 0.5 KL, per-element means (official code)
    Code,
    /// 10 dyn + 1 rec + 0.5 KL, squared-norm sums (paper Eq. 12, beta = 10)
    Paper,
}

#[derive(clap::Args)]
struct AuditArgs {
    /// Observation dimension of the audited model.
    #[arg(long, default_value_t = 5)]
    state_dim: usize,
    /// Number of discrete actions K.
    #[arg(long, default_value_t = 4)]
    actions: usize,
    /// Parameter width X.
    #[arg(long, default_value_t = 2)]
    param_dim: usize,
    /// Embedding width d1 and latent width d2.
    #[arg(long, default_value_t = 3)]
    latent: usize,
    /// Hidden width (256 in training; small keeps the exhaustive audit fast).
    #[arg(long, default_value_t = 16)]
    hidden: usize,
    /// Batch size of the audited loss.
    #[arg(long, default_value_t = 6)]
    batch: usize,
    #[arg(long, value_enum, default_value_t = FusionArg::Product)]
    fusion: FusionArg,
    #[arg(long, value_enum, default_value_t = HeadArg::Cascaded)]
    head: HeadArg,
    #[arg(long, value_enum, default_value_t = LossArg::Code)]
    loss: LossArg,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn audit(a: &AuditArgs) -> Result<bool, hyar::Error> {
    let mut cfg = ReprConfig::new(a.state_dim, a.actions, a.param_dim, a.latent, a.latent);
    cfg.hidden = a.hidden;
    cfg.fusion = match a.fusion {
        FusionArg::Product => Fusion::Product,
        FusionArg::Concat => Fusion::Concat,
    };
    cfg.dynamics_head = match a.head {
        HeadArg::Cascaded => DynamicsHead::Cascaded,
        HeadArg::Parallel => DynamicsHead::Parallel,
    };
    cfg.loss = match a.loss {
        LossArg::Code => LossWeights::CODE,
        LossArg::Paper => LossWeights::PAPER,
    };
    if a.batch == 0 {
        return Err(hyar::Error::config("--batch", "must be at least 1"));
    }
    let mut rng = Rng::new(a.seed);
    let mut repr = ActionRepr::<f64>::new(cfg, &mut rng)?;
    let b = a.batch;
    let s = Array2::from_shape_fn((b, a.state_dim), |_| rng.normal());
    let k: Vec<usize> = (0..b).map(|_| rng.below(a.actions)).collect();
    let x = Array2::from_shape_fn((b, a.param_dim), |_| rng.uniform() * 2.0 - 1.0);
    let delta = Array2::from_shape_fn((b, a.state_dim), |_| 0.3 * rng.normal());
    let eps = Array2::from_shape_fn((b, a.latent), |_| rng.normal());
    let batch = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: delta.view(),
    };
    let reports = hyar::repr::audit::audit(&mut repr, batch, eps.view());
    let mut ok = true;
    for r in &reports {
        println!("{} {r}", if r.passes() { "ok  " } else { "FAIL" });
        ok &= r.passes();
    }
    println!(
        "{} tensors, tolerance {REL_TOL:e}: {}",
        reports.len(),
        if ok { "all pass" } else { "FAILURES" }
    );
    Ok(ok)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Audit(a) => audit(a),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
