//! Dense layer y = act(x W + b), batch-first: x is B x in, W is in x out, b is 1 x out.
//!
//! `forward` keeps its input and output (what backward needs); `backward` takes dL/dy,
//! ACCUMULATES dL/dW and dL/db into the gradient buffers and returns dL/dx. All buffers are
//! reused across calls.

use super::error::{NnError as Error, Result};
use crate::float::Float;
use crate::nn::activation::Activation;
use crate::nn::buf::Buf;
use crate::nn::kernels::{self, Path};
use crate::nn::par;
use crate::nn::param::Param;
use crate::rng::Rng;
use ndarray::{Array2, ArrayView2, Axis};
use ndarray_rand::RandomExt;
use rand_distr::Uniform;
use serde::{Deserialize, Serialize};

/// A dense layer y = act(x W + b) with its forward cache and gradients.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Linear<T: Float> {
    name: String,
    /// in x out
    pub w: Param<T>,
    /// 1 x out
    pub b: Param<T>,
    /// Its activation.
    pub act: Activation,
    #[serde(skip)]
    x: Buf<T>,
    #[serde(skip)]
    y: Buf<T>,
    #[serde(skip)]
    dpre: Buf<T>,
    #[serde(skip)]
    dx: Buf<T>,
    #[serde(skip, default = "auto_path")]
    path: Path,
}

fn auto_path() -> Path {
    Path::Auto
}

/// PyTorch's default `nn.Linear` initialisation: W and b ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
pub fn torch_default_init<T: Float>(rows: usize, cols: usize, fan_in: usize, rng: &mut Rng) -> Array2<T> {
    let bound = T::from_f64(1.0 / (fan_in as f64).sqrt());
    Array2::random_using(
        (rows, cols),
        Uniform::new_inclusive(-bound, bound).expect("finite bound"),
        rng,
    )
}

impl<T: Float> Linear<T> {
    /// A layer with PyTorch default initialisation.
    pub fn new(name: &str, inputs: usize, outputs: usize, act: Activation, rng: &mut Rng) -> Result<Self> {
        if inputs == 0 || outputs == 0 {
            return Err(Error::config(
                name,
                format!("a linear layer needs at least one input and one output (got {inputs} -> {outputs})"),
            ));
        }
        let w = torch_default_init(inputs, outputs, inputs, rng);
        let b = torch_default_init(1, outputs, inputs, rng);
        Ok(Self::from_weights(name, w, b, act))
    }

    /// A layer with the given weights (in x out) and bias (1 x out).
    pub fn from_weights(name: &str, w: Array2<T>, b: Array2<T>, act: Activation) -> Self {
        assert_eq!(b.dim(), (1, w.ncols()), "{name}: bias must be 1 x out");
        Linear {
            name: name.to_string(),
            w: Param::new(format!("{name}.w"), w),
            b: Param::new(format!("{name}.b"), b),
            act,
            x: Buf::new(),
            y: Buf::new(),
            dpre: Buf::new(),
            dx: Buf::new(),
            path: Path::Auto,
        }
    }

    /// Its name (the prefix of its tensors' names).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Input width.
    pub fn inputs(&self) -> usize {
        self.w.value.nrows()
    }
    /// Output width.
    pub fn outputs(&self) -> usize {
        self.w.value.ncols()
    }

    /// Force the general matrix-multiply path (the reference the narrow kernels are checked against).
    pub fn set_path(&mut self, path: Path) {
        self.path = path;
    }

    /// y = act(x W + b); the returned view is the layer's output buffer.
    pub fn forward(&mut self, x: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.forward_impl(x, true)
    }

    /// As `forward` but without keeping x: the caller keeps it alive unchanged and hands it
    /// back to the `*_given` backward (an MLP passes the previous layer's output).
    pub fn forward_borrowed(&mut self, x: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.forward_impl(x, false)
    }

    fn forward_impl(&mut self, x: ArrayView2<T>, keep: bool) -> Result<ArrayView2<'_, T>> {
        let (b, i) = x.dim();
        if i != self.inputs() {
            return Err(Error::shape(
                &self.name,
                format!("B x {}", self.inputs()),
                format!("{b} x {i}"),
            ));
        }
        let y = self.y.rows(b, self.outputs());
        let (w, bias) = (self.w.value.view(), self.b.value.view());
        if keep {
            self.x.rows(b, i).assign(&x);
            kernels::dense(self.x.view(), w, bias, self.act, y, self.path);
        } else {
            kernels::dense(x, w, bias, self.act, y, self.path);
        }
        Ok(self.y.view())
    }

    /// The output of the last forward call.
    pub fn output(&self) -> ArrayView2<'_, T> {
        self.y.view()
    }

    /// dL/dx of the last backward call.
    pub fn input_grad(&self) -> ArrayView2<'_, T> {
        self.dx.view()
    }

    /// The input of the last `forward` call (not kept by `forward_borrowed`).
    pub fn input(&self) -> ArrayView2<'_, T> {
        self.x.view()
    }

    fn backward_impl(&mut self, dy: ArrayView2<T>, x: Option<ArrayView2<T>>, params: bool, input: bool) -> Result<()> {
        let expected = (self.y.len(), self.outputs());
        if dy.dim() != expected || self.y.is_empty() {
            return Err(Error::shape(
                &self.name,
                format!("dL/dy of {} x {} (the last forward batch)", expected.0, expected.1),
                format!("{} x {}", dy.nrows(), dy.ncols()),
            ));
        }
        // dL/d(pre-activation), row by row; the bias gradient is its column sum. Split into
        // blocks of columns over the caller's rayon pool (`nn::par`): each column's sum keeps
        // its order over the rows.
        let dpre = self.dpre.rows(expected.0, expected.1);
        let y = self.y.view();
        let gb = self.b.grad.as_slice_mut().expect("bias is contiguous");
        let act = self.act;
        let blocks = backward_blocks(expected.0, expected.1);
        par::for_column_blocks(dpre, gb, blocks, &|off, mut dpre, gb| {
            let cols = off..off + dpre.ncols();
            for (r, mut d) in dpre.axis_iter_mut(Axis(0)).enumerate() {
                let d = d.as_slice_mut().expect("buffer rows are contiguous");
                let yr = &y.row(r).to_slice().expect("buffer rows are contiguous")[cols.clone()];
                match dy.row(r).to_slice() {
                    Some(g) => act.backward_slice(&g[cols.clone()], yr, d),
                    None => {
                        // Strided dL/dy rows: element by element.
                        for (j, o) in d.iter_mut().enumerate() {
                            *o = dy[[r, off + j]] * act.derivative(yr[j]);
                        }
                    }
                }
                if params {
                    kernels::axpy(T::one(), d, gb);
                }
            }
        });
        if params {
            let x = x.unwrap_or_else(|| self.x.view());
            if x.dim() != (expected.0, self.inputs()) {
                return Err(Error::shape(&self.name, "the forward input", format!("{:?}", x.dim())));
            }
            kernels::weight_grad(x, self.dpre.view(), self.w.grad.view_mut(), self.path);
        }
        if input {
            let dx = self.dx.rows(expected.0, self.inputs());
            kernels::input_grad(self.dpre.view(), self.w.value.view(), dx, self.path);
        }
        Ok(())
    }

    /// Accumulate parameter gradients and return dL/dx.
    pub fn backward(&mut self, dy: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.backward_impl(dy, None, true, true)?;
        Ok(self.dx.view())
    }

    /// dL/dx only; parameter gradients untouched (e.g. dQ/da for the actor step).
    pub fn backward_input(&mut self, dy: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.backward_impl(dy, None, false, true)?;
        Ok(self.dx.view())
    }

    /// Parameter gradients only (a first layer whose input needs no gradient).
    pub fn backward_params(&mut self, dy: ArrayView2<T>) -> Result<()> {
        self.backward_impl(dy, None, true, false)
    }

    /// `backward` after `forward_borrowed`, with that forward's input `x`.
    pub fn backward_given(&mut self, dy: ArrayView2<T>, x: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.backward_impl(dy, Some(x), true, true)?;
        Ok(self.dx.view())
    }
}

crate::impl_module!(Linear { w, b });

/// How many column blocks a backward's dL/dpre pass over `rows x cols` splits into on the
/// caller's pool (`nn::par`): at most one per thread, each at least `par::MIN_ELEMENTS` elements
/// and 16 columns. The split never changes the bits, so only this count says it happens.
fn backward_blocks(rows: usize, cols: usize) -> usize {
    par::blocks(rows * cols, par::MIN_ELEMENTS, cols, 16)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::s;

    /// dL/dy given as strided rows (a column slice of a wider gradient) takes the
    /// element-by-element branch; it must give the contiguous rows' gradients exactly, for
    /// every activation (its `derivative` against `backward_slice`).
    #[test]
    fn strided_and_contiguous_output_gradients_agree_for_every_activation() {
        let acts = [
            Activation::Identity,
            Activation::Relu,
            Activation::Tanh,
            Activation::Clamp { lo: -0.3, hi: 0.4 },
        ];
        for act in acts {
            let mut rng = Rng::new(7);
            let mut a = Linear::<f64>::new("l", 4, 6, act, &mut rng).unwrap();
            let mut b = a.clone();
            let x = Array2::from_shape_fn((5, 4), |(i, j)| ((i * 4 + j) as f64 * 0.37).sin());
            let wide = Array2::from_shape_fn((5, 12), |(i, j)| ((i * 12 + j) as f64 * 0.61).cos());
            let strided = wide.slice(s![.., ..;2]);
            assert!(strided.row(0).as_slice().is_none(), "the rows must be strided");
            let contiguous = strided.to_owned();
            a.forward(x.view()).unwrap();
            b.forward(x.view()).unwrap();
            let dx_a = a.backward(contiguous.view()).unwrap().to_owned();
            let dx_b = b.backward(strided).unwrap().to_owned();
            assert_eq!(dx_a, dx_b, "{act:?} dL/dx");
            assert_eq!(a.w.grad, b.w.grad, "{act:?} dL/dW");
            assert_eq!(a.b.grad, b.b.grad, "{act:?} dL/db");
            // Not trivially equal: the gradient reaches the weights.
            assert!(a.w.grad.iter().any(|g| g.abs() > 1e-3), "{act:?}");
        }
    }

    /// PyTorch's default init: weights and bias uniform on +-1/sqrt(fan_in), spread over the
    /// whole range; the layer keeps its name and sizes.
    #[test]
    fn init_is_uniform_within_one_over_root_fan_in() {
        let l = Linear::<f64>::new("critic.l1", 64, 300, Activation::Relu, &mut Rng::new(4)).unwrap();
        assert_eq!((l.name(), l.inputs(), l.outputs()), ("critic.l1", 64, 300));
        let bound = 1.0 / 8.0;
        for (what, v) in [("w", &l.w.value), ("b", &l.b.value)] {
            let (lo, hi) = v
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
            let mean = v.mean().unwrap();
            assert!(-bound <= lo && hi <= bound, "{what} in [{lo}, {hi}]");
            assert!(lo < -0.9 * bound && hi > 0.9 * bound, "{what} spread over [{lo}, {hi}]");
            assert!(mean.abs() < 0.1 * bound, "{what} mean {mean}");
        }
    }

    /// `Path::General` routes the forward through matrixmultiply: y = act(x w + b) with the
    /// reference product's bits.
    #[test]
    fn general_path_is_the_reference_product() {
        let mut rng = Rng::new(6);
        let mut l = Linear::<f64>::new("l", 200, 40, Activation::Tanh, &mut rng).unwrap();
        let x = Array2::from_shape_fn((32, 200), |_| rng.normal());
        let mut want = Array2::zeros((32, 40));
        ndarray::linalg::general_mat_mul(1.0, &x, &l.w.value, 0.0, &mut want);
        let b = l.b.value.as_slice().unwrap().to_vec();
        for mut row in want.rows_mut() {
            Activation::Tanh.apply_slice_with_bias(row.as_slice_mut().unwrap(), &b);
        }
        l.set_path(Path::General);
        assert_eq!(l.forward(x.view()).unwrap(), want);
    }

    /// Inside a pool the backward's dL/dpre and bias gradient are cut into column blocks (here
    /// two of 64): the gradients keep the bits of one thread, for contiguous and strided dL/dy.
    #[test]
    fn backward_split_over_a_pool_keeps_the_bits() {
        let mut rng = Rng::new(8);
        let layer = Linear::<f64>::new("l", 32, 128, Activation::Tanh, &mut rng).unwrap();
        let x = Array2::from_shape_fn((128, 32), |_| rng.normal());
        let wide = Array2::from_shape_fn((128, 256), |_| rng.normal());
        let pool = par::pool(2).unwrap();
        let in_pool = |rows, cols| pool.install(|| backward_blocks(rows, cols));
        assert_eq!(in_pool(128, 128), 2, "two blocks of 64 columns");
        assert_eq!(backward_blocks(128, 128), 1, "outside a pool: one");
        assert_eq!(in_pool(1024, 24), 1, "under 2 x 16 columns: one");
        assert_eq!(in_pool(16, 128), 1, "under 2 x MIN_ELEMENTS: one");
        let grads = |strided: bool| {
            let mut l = layer.clone();
            l.forward(x.view()).unwrap();
            let dy = if strided {
                wide.slice(s![.., ..;2])
            } else {
                wide.slice(s![.., ..128])
            };
            let dx = l.backward(dy).unwrap().to_owned();
            (dx, l.w.grad.clone(), l.b.grad.clone())
        };
        for strided in [false, true] {
            let one = grads(strided);
            let two = pool.install(|| grads(strided));
            assert!(one == two, "strided {strided}");
        }
    }
}
