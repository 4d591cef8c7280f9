//! Fusion of condition features c and input features h: element-wise product (paper Table 5,
//! after Tang et al. 2021) or concatenation (Table 8 ablation).

use crate::float::Float;
use crate::nn::Buf;
use crate::repr::config::Fusion;
use ndarray::{ArrayView2, Zip, s};

/// Width of the fused features for hidden width h.
pub fn width(f: Fusion, h: usize) -> usize {
    match f {
        Fusion::Product => h,
        Fusion::Concat => 2 * h,
    }
}

/// u = fuse(c, h) into `out` (product or concatenation).
pub fn forward<T: Float>(f: Fusion, c: ArrayView2<T>, h: ArrayView2<T>, out: &mut Buf<T>) {
    let (b, n) = c.dim();
    let mut o = out.rows(b, width(f, n));
    match f {
        Fusion::Product => Zip::from(&mut o).and(&c).and(&h).for_each(|o, &c, &h| *o = c * h),
        Fusion::Concat => {
            o.slice_mut(s![.., ..n]).assign(&c);
            o.slice_mut(s![.., n..]).assign(&h);
        }
    }
}

/// From dL/du to dL/dc and dL/dh (product: dc = du * h, dh = du * c).
pub fn backward<T: Float>(
    f: Fusion,
    du: ArrayView2<T>,
    c: ArrayView2<T>,
    h: ArrayView2<T>,
    dc: &mut Buf<T>,
    dh: &mut Buf<T>,
) {
    let (b, n) = c.dim();
    let mut gc = dc.rows(b, n);
    let mut gh = dh.rows(b, n);
    match f {
        Fusion::Product => {
            Zip::from(&mut gc).and(&du).and(&h).for_each(|g, &d, &h| *g = d * h);
            Zip::from(&mut gh).and(&du).and(&c).for_each(|g, &d, &c| *g = d * c);
        }
        Fusion::Concat => {
            gc.assign(&du.slice(s![.., ..n]));
            gh.assign(&du.slice(s![.., n..]));
        }
    }
}
