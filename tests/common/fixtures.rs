//! Ready-made models and filled buffers at the benchmark shapes, shared by the criterion
//! benchmarks and the tests (each includes this file with `#[path]`), so they measure the same
//! thing. Built on the crate's public API only; not part of it.
// Each including crate uses its own part of it.
#![allow(dead_code)]

use hyar::agents::{LatentBatch, LatentDims, LatentReplay, LatentTransition, Rsc, Td3, Td3Config};
use hyar::float::Float;
use hyar::repr::{ActionRepr, LatentBounds, ReprBatch, ReprConfig, ReprDims};
use hyar::rng::Rng;
use ndarray::{Array1, Array2};

/// Shapes of one benchmark environment.
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    pub name: &'static str,
    pub state_dim: usize,
    pub num_actions: usize,
    pub param_dim: usize,
    pub embed_dim: usize,
    pub latent_dim: usize,
}

impl Shape {
    pub const PLATFORM: Shape = Shape {
        name: "platform",
        state_dim: 9,
        num_actions: 3,
        param_dim: 1,
        embed_dim: 6,
        latent_dim: 6,
    };
    pub const HARD_MOVE_10: Shape = Shape {
        name: "hard_move_10",
        state_dim: 4,
        num_actions: 1024,
        param_dim: 1,
        embed_dim: 6,
        latent_dim: 6,
    };

    /// The state width and parameter width that go with K discrete actions in the decode
    /// benchmark (Platform K = 3, Hard Goal K = 11, Hard Move otherwise).
    pub fn for_actions(k: usize) -> Shape {
        match k {
            3 => Shape::PLATFORM,
            11 => Shape {
                name: "hard_goal",
                state_dim: 17,
                num_actions: 11,
                param_dim: 2,
                embed_dim: 6,
                latent_dim: 6,
            },
            _ => Shape {
                name: "hard_move",
                num_actions: k,
                ..Shape::HARD_MOVE_10
            },
        }
    }

    pub fn repr_dims(&self) -> ReprDims {
        ReprDims {
            state_dim: self.state_dim,
            num_actions: self.num_actions,
            param_dim: self.param_dim,
        }
    }

    pub fn repr_config(&self) -> ReprConfig {
        ReprConfig::sized(self.embed_dim, self.latent_dim)
    }

    pub fn dims(&self) -> LatentDims {
        LatentDims {
            state: self.state_dim,
            param: self.param_dim,
            embed: self.embed_dim,
            latent: self.latent_dim,
        }
    }
}

fn uniform<T: Float>(rng: &mut Rng, r: usize, c: usize) -> Array2<T> {
    Array2::from_shape_fn((r, c), |_| T::from_f64(rng.uniform() * 2.0 - 1.0))
}

/// Everything one HyAR-TD3 training call needs, with a replay buffer of random transitions.
pub struct UpdateFixture<T: Float> {
    pub repr: ActionRepr<T>,
    pub agent: Td3<T>,
    pub bounds: LatentBounds<T>,
    pub d_ref: f64,
    pub replay: LatentReplay<T>,
    pub batch: LatentBatch<T>,
    pub rng: Rng,
}

impl<T: Float> UpdateFixture<T> {
    pub fn new(shape: Shape, batch: usize, seed: u64) -> Self {
        let mut rng = Rng::new(seed);
        let repr = ActionRepr::new(shape.repr_dims(), shape.repr_config(), &mut rng).expect("valid shapes");
        let agent = Td3::new(
            Td3Config::default(),
            shape.state_dim,
            shape.embed_dim,
            shape.latent_dim,
            &mut rng,
        )
        .expect("valid config");
        let mut replay = LatentReplay::new(4096, shape.dims()).expect("capacity");
        for _ in 0..4096 {
            let s: Array1<T> = uniform(&mut rng, 1, shape.state_dim).row(0).to_owned();
            let s2: Array1<T> = uniform(&mut rng, 1, shape.state_dim).row(0).to_owned();
            let x = uniform(&mut rng, 1, shape.param_dim);
            let e = uniform(&mut rng, 1, shape.embed_dim);
            let z = uniform(&mut rng, 1, shape.latent_dim);
            replay
                .push(LatentTransition {
                    s: s.view(),
                    k: rng.below(shape.num_actions),
                    x: x.row(0),
                    e: e.row(0),
                    z: z.row(0),
                    r: T::from_f64(rng.uniform()),
                    s_next: s2.view(),
                    terminal: rng.uniform() < 0.05,
                })
                .expect("dims match");
        }
        // LSC bounds and D_ref from an LSC pass over 1024 samples, as the agent computes them
        // after pre-training. On these random transitions no row's error reaches 5 x D_ref, so
        // D_ref is scaled by 0.4: RSC then relabels 1.4 % (Platform) / 5.6 % (Hard Move n = 10)
        // of z, within what training logs (`rsc_continuous` 0.3-5 %).
        let mut repr = repr;
        let mut big = LatentBatch::zeros(1024, shape.dims());
        replay.sample(&mut rng, &mut big).expect("non-empty");
        let lsc = ReprBatch {
            s: big.s.view(),
            k: &big.k,
            x: big.x.view(),
            delta: big.delta.view(),
        };
        let (bounds, d_ref) = repr.latent_bounds(lsc, 96.0, &mut rng).expect("finite");
        let d_ref = 0.4 * d_ref;
        UpdateFixture {
            repr,
            agent,
            bounds,
            d_ref,
            replay,
            batch: LatentBatch::zeros(batch, shape.dims()),
            rng,
        }
    }

    /// Sample a batch and run one representation (VAE) step on it; returns the total loss.
    pub fn vae_step(&mut self) -> f64 {
        self.replay.sample(&mut self.rng, &mut self.batch).expect("non-empty");
        let batch = ReprBatch {
            s: self.batch.s.view(),
            k: &self.batch.k,
            x: self.batch.x.view(),
            delta: self.batch.delta.view(),
        };
        self.repr.train_step(batch, &mut self.rng).expect("finite loss").total
    }

    /// Sample a batch and run one training call.
    pub fn step(&mut self) -> hyar::agents::TrainStats {
        self.replay.sample(&mut self.rng, &mut self.batch).expect("non-empty");
        self.agent
            .train(
                &self.batch,
                Some(Rsc {
                    repr: &mut self.repr,
                    bounds: &self.bounds,
                    e_bounds: None,
                    d_ref: self.d_ref,
                }),
                &mut self.rng,
            )
            .expect("finite losses")
    }
}

/// Inputs for decoding a batch of latent actions.
pub struct DecodeFixture<T: Float> {
    pub repr: ActionRepr<T>,
    pub bounds: LatentBounds<T>,
    pub s: Array2<T>,
    pub e: Array2<T>,
    pub z: Array2<T>,
    pub k: Vec<usize>,
}

impl<T: Float> DecodeFixture<T> {
    pub fn new(shape: Shape, batch: usize, seed: u64) -> Self {
        let mut rng = Rng::new(seed);
        let repr = ActionRepr::new(shape.repr_dims(), shape.repr_config(), &mut rng).expect("valid shapes");
        DecodeFixture {
            repr,
            bounds: LatentBounds::identity(shape.latent_dim),
            s: uniform(&mut rng, batch, shape.state_dim),
            e: uniform(&mut rng, batch, shape.embed_dim),
            z: uniform(&mut rng, batch, shape.latent_dim),
            k: vec![0; batch],
        }
    }

    pub fn decode(&mut self) -> T {
        let x = self
            .repr
            .decode(self.s.view(), self.e.view(), self.z.view(), &self.bounds, &mut self.k)
            .expect("shapes match");
        x[[0, 0]]
    }
}
