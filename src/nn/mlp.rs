//! Multi-layer perceptron: ReLU hidden layers and an identity or tanh (or any) output.

use super::error::{NnError as Error, Result};
use crate::float::Float;
use crate::nn::activation::Activation;
use crate::nn::linear::Linear;

use crate::rng::Rng;
use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

/// A stack of dense layers.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Mlp<T: Float> {
    /// The layers, input first.
    pub layers: Vec<Linear<T>>,
}

impl<T: Float> Mlp<T> {
    /// `sizes` = [inputs, hidden..., outputs]; hidden layers use ReLU, the last `output`.
    pub fn new(name: &str, sizes: &[usize], output: Activation, rng: &mut Rng) -> Result<Self> {
        if sizes.len() < 2 {
            return Err(Error::config(name, "an MLP needs at least an input and an output size"));
        }
        let n = sizes.len() - 1;
        let layers = (0..n)
            .map(|i| {
                let act = if i + 1 == n { output } else { Activation::Relu };
                Linear::new(&format!("{name}.l{i}"), sizes[i], sizes[i + 1], act, rng)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Mlp { layers })
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers[0].inputs()
    }
    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1].outputs()
    }

    /// The forward pass of a batch (rows), cached for the backward.
    pub fn forward(&mut self, x: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.layers[0].forward(x)?;
        // Deeper layers read their input from the previous layer's output buffer.
        for i in 1..self.layers.len() {
            let (done, rest) = self.layers.split_at_mut(i);
            rest[0].forward_borrowed(done[i - 1].output())?;
        }
        Ok(self.output())
    }

    /// The output of the last forward.
    pub fn output(&self) -> ArrayView2<'_, T> {
        self.layers[self.layers.len() - 1].output()
    }

    /// Backward through every layer but the first, which the caller finishes.
    fn backward_upper(&mut self, dy: ArrayView2<T>, params: bool) -> Result<()> {
        let n = self.layers.len();
        if n == 1 {
            return Ok(());
        }
        {
            let (lo, hi) = self.layers.split_at_mut(n - 1);
            if params {
                hi[0].backward_given(dy, lo[n - 2].output())?;
            } else {
                hi[0].backward_input(dy)?;
            }
        }
        for i in (1..n - 1).rev() {
            let (lo, hi) = self.layers.split_at_mut(i + 1);
            let g = hi[0].input_grad();
            let (below, this) = lo.split_at_mut(i);
            if params {
                this[0].backward_given(g, below[i - 1].output())?;
            } else {
                this[0].backward_input(g)?;
            }
        }
        Ok(())
    }

    /// Accumulate every parameter gradient and return dL/dx.
    pub fn backward(&mut self, dy: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        if self.layers.len() == 1 {
            return self.layers[0].backward(dy);
        }
        self.backward_upper(dy, true)?;
        let (lo, hi) = self.layers.split_at_mut(1);
        lo[0].backward(hi[0].input_grad())
    }

    /// Accumulate every parameter gradient; skip dL/dx (the input is data, not a variable).
    pub fn backward_params(&mut self, dy: ArrayView2<T>) -> Result<()> {
        if self.layers.len() == 1 {
            return self.layers[0].backward_params(dy);
        }
        self.backward_upper(dy, true)?;
        let (lo, hi) = self.layers.split_at_mut(1);
        lo[0].backward_params(hi[0].input_grad())
    }

    /// dL/dx only, parameter gradients untouched.
    pub fn backward_input(&mut self, dy: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        if self.layers.len() == 1 {
            return self.layers[0].backward_input(dy);
        }
        self.backward_upper(dy, false)?;
        let (lo, hi) = self.layers.split_at_mut(1);
        lo[0].backward_input(hi[0].input_grad())
    }
}

crate::impl_module!(Mlp { layers });

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::param::grads_of;
    use ndarray::Array2;

    /// For one, two and three layers: `backward_params` accumulates exactly `backward`'s
    /// parameter gradients, `backward_input` returns exactly its dL/dx and leaves every
    /// parameter gradient at zero.
    #[test]
    fn partial_backwards_give_their_part_of_the_full_one() {
        for sizes in [&[3, 2][..], &[3, 5, 2], &[3, 6, 4, 2]] {
            let mut rng = Rng::new(12);
            let net = Mlp::<f64>::new("m", sizes, Activation::Tanh, &mut rng).unwrap();
            assert_eq!((net.inputs(), net.outputs(), net.layers.len()), (3, 2, sizes.len() - 1));
            let x = Array2::from_shape_fn((7, 3), |_| rng.normal());
            let dy = Array2::from_shape_fn((7, 2), |_| rng.normal());
            let mut full = net.clone();
            full.forward(x.view()).unwrap();
            let dx = full.backward(dy.view()).unwrap().to_owned();
            assert!(grads_of(&full).iter().all(|g| g.iter().any(|&v| v != 0.0)), "{sizes:?}");

            let mut params = net.clone();
            params.forward(x.view()).unwrap();
            params.backward_params(dy.view()).unwrap();
            assert_eq!(grads_of(&params), grads_of(&full), "{sizes:?} backward_params");

            let mut input = net.clone();
            input.forward(x.view()).unwrap();
            assert_eq!(input.backward_input(dy.view()).unwrap(), dx, "{sizes:?} backward_input");
            assert!(
                grads_of(&input).iter().all(|g| g.iter().all(|&v| v == 0.0)),
                "{sizes:?}"
            );
        }
    }

    /// Layers are named after the net, hidden ones ReLU and the last the given activation; a
    /// net needs two sizes.
    #[test]
    fn layers_are_named_and_activated_in_order() {
        let net = Mlp::<f32>::new("critic", &[4, 8, 8, 1], Activation::Identity, &mut Rng::new(1)).unwrap();
        let names: Vec<_> = net.layers.iter().map(|l| (l.name().to_string(), l.act)).collect();
        assert_eq!(
            names,
            [
                ("critic.l0".to_string(), Activation::Relu),
                ("critic.l1".to_string(), Activation::Relu),
                ("critic.l2".to_string(), Activation::Identity)
            ]
        );
        assert!(Mlp::<f32>::new("critic", &[4], Activation::Identity, &mut Rng::new(1)).is_err());
    }
}
