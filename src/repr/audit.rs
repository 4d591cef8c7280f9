//! The representation model's gradient audit, shared by the test suite and `hyar audit`:
//! every tensor of L_HyAR (embedding, encoder, decoder, dynamics head) against fourth-order
//! central differences in f64.

use crate::nn::gradcheck::{GradReport, check_params};
use crate::nn::{Linear, Module};
use crate::repr::{ActionRepr, ReprBatch};
use ndarray::ArrayView2;

/// Step of the finite differences: with every ReLU kept away from its kink it can be large,
/// which keeps rounding noise far below the tolerance.
pub const VAE_STEP: f64 = 1e-3;

/// Raise the biases of the ReLU layers until every unit's pre-activation on the batch is at
/// least 0.5. A difference across a kink, or an element whose gradient is below the
/// difference's rounding noise (about 1e-16 |L| / h), says nothing about the backward pass;
/// dead units are covered by the Linear and Mlp audits and by the log_std clamp audit.
pub fn keep_relus_active(repr: &mut ActionRepr<f64>, batch: ReprBatch<f64>, eps: ArrayView2<f64>) {
    for _ in 0..50 {
        repr.loss_backward(batch, eps).expect("audit batch fits the model");
        let mut changed = false;
        let e = &mut repr.encoder;
        let d = &mut repr.decoder;
        for l in [&mut e.cond, &mut e.input, &mut d.cond, &mut d.latent] {
            let x = l.input().to_owned();
            changed |= lift(l, x.view());
        }
        for body in [&mut e.body, &mut d.body] {
            let x = body.layers[0].input().to_owned();
            changed |= lift(&mut body.layers[0], x.view());
            // Deeper layers read the previous layer's output.
            for i in 1..body.layers.len() {
                let x = body.layers[i - 1].output().to_owned();
                changed |= lift(&mut body.layers[i], x.view());
            }
        }
        if let Some(m3) = &mut d.dyn_hidden {
            let x = m3.input().to_owned();
            changed |= lift(m3, x.view());
        }
        if !changed {
            return;
        }
    }
    panic!("could not lift every ReLU unit above 0.5");
}

/// Raise biases so every unit's pre-activation on `x` is at least 0.5; true if any moved.
fn lift(l: &mut Linear<f64>, x: ArrayView2<f64>) -> bool {
    let pre = x.dot(&l.w.value) + &l.b.value;
    let mut changed = false;
    for (j, col) in pre.columns().into_iter().enumerate() {
        let m = col.iter().copied().fold(f64::INFINITY, f64::min);
        if m < 0.5 {
            l.b.value[[0, j]] += 0.6 - m;
            changed = true;
        }
    }
    changed
}

/// Audit every tensor of the model on one batch with fixed noise `eps`.
pub fn audit(repr: &mut ActionRepr<f64>, batch: ReprBatch<f64>, eps: ArrayView2<f64>) -> Vec<GradReport> {
    keep_relus_active(repr, batch, eps);
    repr.zero_grad();
    repr.loss_backward(batch, eps).expect("audit batch fits the model");
    check_params(repr, VAE_STEP, |r| {
        // The embedding's tanh cache must follow the perturbed table.
        r.embedding.refresh();
        r.loss_backward(batch, eps).expect("audit batch").total
    })
}
