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
