//! A parameter tensor with its gradient, and the visitor trait every module implements so that
//! optimisers, clipping, target updates and checkpoints treat all networks alike.

use crate::float::Float;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// A trainable tensor with its gradient.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Param<T: Float> {
    /// Dotted path naming the tensor, e.g. `encoder.l1.w`.
    pub name: String,
    /// The value.
    pub value: Array2<T>,
    /// The accumulated gradient (not in checkpoints).
    #[serde(skip)]
    pub grad: Array2<T>,
}

impl<T: Float> Param<T> {
    /// A tensor `value` named `name`, gradient zero.
    pub fn new(name: impl Into<String>, value: Array2<T>) -> Self {
        let grad = Array2::zeros(value.raw_dim());
        Param {
            name: name.into(),
            value,
            grad,
        }
    }

    /// After deserialisation the gradient buffer is empty; size it to the value.
    pub fn restore_grad(&mut self) {
        if self.grad.raw_dim() != self.value.raw_dim() {
            self.grad = Array2::zeros(self.value.raw_dim());
        }
    }
}

/// A single tensor is the smallest module (optimiser tests and benchmarks step one directly).
impl<T: Float> Module<T> for Param<T> {
    fn visit(&self, f: &mut dyn FnMut(&Param<T>)) {
        f(self)
    }
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<T>)) {
        f(self)
    }
    fn visit_pair(&mut self, other: &Self, f: &mut dyn FnMut(&mut Param<T>, &Param<T>)) {
        f(self, other)
    }
}

/// A list of modules (an MLP's layers) visits them in order.
impl<T: Float, M: Module<T>> Module<T> for Vec<M> {
    fn visit(&self, f: &mut dyn FnMut(&Param<T>)) {
        self.iter().for_each(|m| m.visit(f));
    }
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<T>)) {
        self.iter_mut().for_each(|m| m.visit_mut(f));
    }
    fn visit_pair(&mut self, other: &Self, f: &mut dyn FnMut(&mut Param<T>, &Param<T>)) {
        for (a, b) in self.iter_mut().zip(other) {
            a.visit_pair(b, f);
        }
    }
}

/// An optional module (a second critic, a cascaded head) visits its tensors when present;
/// a pair visits them when both are.
impl<T: Float, M: Module<T>> Module<T> for Option<M> {
    fn visit(&self, f: &mut dyn FnMut(&Param<T>)) {
        if let Some(m) = self {
            m.visit(f);
        }
    }
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<T>)) {
        if let Some(m) = self {
            m.visit_mut(f);
        }
    }
    fn visit_pair(&mut self, other: &Self, f: &mut dyn FnMut(&mut Param<T>, &Param<T>)) {
        if let (Some(a), Some(b)) = (self, other) {
            a.visit_pair(b, f);
        }
    }
}

/// [`Module`] for a struct from its parameter-holding fields, in visiting order: the three
/// visitors written once. `impl_module!(Encoder { cond, input, body })` for a struct generic
/// over its float `T`; `impl_module!(LogStd: f32 { p })` for a concrete one.
#[macro_export]
macro_rules! impl_module {
    ($ty:ident { $($field:ident),+ $(,)? }) => {
        impl<T: $crate::Float> $crate::nn::Module<T> for $ty<T> {
            $crate::impl_module!(@body T; $($field),+);
        }
    };
    ($ty:ident : $t:ty { $($field:ident),+ $(,)? }) => {
        impl $crate::nn::Module<$t> for $ty {
            $crate::impl_module!(@body $t; $($field),+);
        }
    };
    (@body $t:ty; $($field:ident),+) => {
        fn visit(&self, f: &mut dyn FnMut(&$crate::nn::Param<$t>)) {
            $($crate::nn::Module::visit(&self.$field, f);)+
        }
        fn visit_mut(&mut self, f: &mut dyn FnMut(&mut $crate::nn::Param<$t>)) {
            $($crate::nn::Module::visit_mut(&mut self.$field, f);)+
        }
        fn visit_pair(&mut self, o: &Self, f: &mut dyn FnMut(&mut $crate::nn::Param<$t>, &$crate::nn::Param<$t>)) {
            $($crate::nn::Module::visit_pair(&mut self.$field, &o.$field, f);)+
        }
    };
}

/// Anything holding parameters. The visiting order is fixed, so two modules of the same
/// structure (online and target networks) visit corresponding tensors in step.
pub trait Module<T: Float> {
    /// Every tensor, in the module's fixed order.
    fn visit(&self, f: &mut dyn FnMut(&Param<T>));
    /// Every tensor, writable, in the same order.
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<T>));
    /// Visit this module's tensors beside the matching tensors of `other`.
    fn visit_pair(&mut self, other: &Self, f: &mut dyn FnMut(&mut Param<T>, &Param<T>));

    /// Zero every gradient.
    fn zero_grad(&mut self) {
        self.visit_mut(&mut |p| {
            let g = p.grad.as_slice_memory_order_mut().expect("gradients are contiguous");
            crate::nn::par::for_ranges(g, &|g: &mut [T]| g.fill(T::zero()));
        });
    }

    /// Size the gradient buffers again after deserialisation (checkpoints do not store them).
    fn restore_grads(&mut self) {
        self.visit_mut(&mut |p| p.restore_grad());
    }

    /// Total number of scalar parameters.
    fn num_params(&self) -> usize {
        let mut n = 0;
        self.visit(&mut |p| n += p.value.len());
        n
    }

    /// True when every parameter value is finite.
    fn all_finite(&self) -> bool {
        let mut ok = true;
        self.visit(&mut |p| ok &= p.value.iter().all(|v| v.is_finite()));
        ok
    }
}

/// Copies of every tensor's values, in visiting order (unit tests compare modules with it).
#[cfg(test)]
pub(crate) fn values_of<T: Float, M: Module<T>>(m: &M) -> Vec<Array2<T>> {
    let mut out = Vec::new();
    m.visit(&mut |p| out.push(p.value.clone()));
    out
}

/// Copies of every tensor's gradient, in visiting order.
#[cfg(test)]
pub(crate) fn grads_of<T: Float, M: Module<T>>(m: &M) -> Vec<Array2<T>> {
    let mut out = Vec::new();
    m.visit(&mut |p| out.push(p.grad.clone()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::par;

    /// A module of every kind the visitors cover: a tensor, a list and two optional ones.
    #[derive(Clone, Debug, Serialize, Deserialize)]
    #[serde(bound = "")]
    struct Net<T: Float> {
        one: Param<T>,
        list: Vec<Param<T>>,
        some: Option<Param<T>>,
        none: Option<Param<T>>,
    }
    crate::impl_module!(Net { one, list, some, none });

    fn net(fill: f64) -> Net<f64> {
        let p = |name: &str, r: usize, c: usize| Param::new(name, Array2::from_elem((r, c), fill));
        Net {
            one: p("one", 2, 3),
            list: vec![p("list.0", 1, 4), p("list.1", 128, 130)],
            some: Some(p("some", 3, 1)),
            none: None,
        }
    }

    fn names(m: &Net<f64>) -> Vec<String> {
        let mut n = Vec::new();
        m.visit(&mut |p| n.push(p.name.clone()));
        n
    }

    /// Every tensor visited once, in field order (a list in its order, an absent option
    /// skipped) by each visitor; the pair visitor matches tensors by position.
    #[test]
    fn visitors_reach_every_tensor_in_order() {
        let order = ["one", "list.0", "list.1", "some"];
        let mut a = net(1.0);
        assert_eq!(names(&a), order);
        assert_eq!(a.num_params(), 6 + 4 + 128 * 130 + 3);
        let mut seen = Vec::new();
        a.visit_mut(&mut |p| {
            seen.push(p.name.clone());
            p.value.fill(2.0);
        });
        assert_eq!(seen, order);
        let b = net(5.0);
        let mut pairs = Vec::new();
        a.visit_pair(&b, &mut |t, o| {
            pairs.push((t.name.clone(), o.name.clone()));
            t.value += &o.value;
        });
        assert_eq!(pairs, order.map(|n| (n.to_string(), n.to_string())));
        a.visit(&mut |p| assert!(p.value.iter().all(|&v| v == 7.0), "{}", p.name));
    }

    /// zero_grad clears every gradient, a large one split over a pool too; all_finite sees a
    /// NaN in any tensor.
    #[test]
    fn zero_grad_and_all_finite_cover_every_tensor() {
        let mut a = net(1.0);
        a.visit_mut(&mut |p| p.grad.fill(3.0));
        par::pool(2).unwrap().install(|| a.zero_grad());
        a.visit(&mut |p| assert!(p.grad.iter().all(|&g| g == 0.0), "{}", p.name));
        assert!(a.all_finite());
        for at in 0..4 {
            let mut b = net(1.0);
            let mut i = 0;
            b.visit_mut(&mut |p| {
                if i == at {
                    p.value[[0, 0]] = f64::NAN;
                }
                i += 1;
            });
            assert!(!b.all_finite(), "NaN in tensor {at}");
        }
    }

    /// A checkpoint stores no gradients: restore_grads sizes them (zeros) after loading, and
    /// leaves a gradient that already has its size as it is.
    #[test]
    fn restore_grads_sizes_the_gradients_after_loading() {
        let a = net(1.5);
        let mut loaded: Net<f64> = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        loaded.visit(&mut |p| assert_eq!(p.grad.len(), 0, "{}", p.name));
        loaded.restore_grads();
        loaded.visit(&mut |p| {
            assert_eq!(p.grad.dim(), p.value.dim(), "{}", p.name);
            assert!(p.grad.iter().all(|&g| g == 0.0));
        });
        loaded.visit_mut(&mut |p| p.grad.fill(4.0));
        loaded.restore_grads();
        loaded.visit(&mut |p| assert!(p.grad.iter().all(|&g| g == 4.0), "{} kept", p.name));
    }
}
