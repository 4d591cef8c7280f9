//! Config validation, declared once per key. A section's `check()` is one line per key naming
//! its rule; a violation is an [`Error::Config`] naming the dotted key and the value given.

use crate::error::{Error, Result};
use std::fmt::Display;

/// The rules for the keys of one config section (`Keys::new("td3")` checks `td3.*`).
#[derive(Clone, Copy, Debug)]
pub struct Keys<'a> {
    section: &'a str,
}

impl<'a> Keys<'a> {
    /// Rules for the keys under `section` (a dotted prefix, e.g. `"td3.rsc"`).
    pub fn new(section: &'a str) -> Self {
        Keys { section }
    }

    /// The rules of a nested section, `<section>.<sub>`, e.g. the RSC settings inside `[td3]`.
    pub fn nested(&self, sub: &str) -> String {
        format!("{}.{sub}", self.section)
    }

    fn fail(&self, key: &str, reason: String) -> Error {
        Error::config(format!("{}.{key}", self.section), reason)
    }

    /// A count or size: at least 1.
    pub fn at_least_one<T: Into<u128> + Copy>(&self, key: &str, v: T) -> Result<()> {
        if v.into() == 0 {
            return Err(self.fail(key, "must be at least 1, got 0".into()));
        }
        Ok(())
    }

    /// A size given as `usize` (widened for [`Keys::at_least_one`]).
    pub fn size(&self, key: &str, v: usize) -> Result<()> {
        self.at_least_one(key, v as u64)
    }

    /// A rate or scale: finite and > 0.
    pub fn positive(&self, key: &str, v: f64) -> Result<()> {
        if !(v.is_finite() && v > 0.0) {
            return Err(self.fail(key, format!("must be positive, got {}", show(v))));
        }
        Ok(())
    }

    /// A std, weight or margin: finite and >= 0.
    pub fn non_negative(&self, key: &str, v: f64) -> Result<()> {
        if !(v.is_finite() && v >= 0.0) {
            return Err(self.fail(key, format!("must be finite and >= 0, got {}", show(v))));
        }
        Ok(())
    }

    /// A discount, soft-update rate or probability: in [0, 1].
    pub fn fraction(&self, key: &str, v: f64) -> Result<()> {
        if !(0.0..=1.0).contains(&v) {
            return Err(self.fail(key, format!("must lie in [0, 1], got {}", show(v))));
        }
        Ok(())
    }

    /// A value in the half-open interval (lo, hi].
    pub fn above_at_most(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
        if !(v > lo && v <= hi) {
            return Err(self.fail(key, format!("must lie in ({lo}, {hi}], got {}", show(v))));
        }
        Ok(())
    }

    /// Any other rule: `ok`, or the error naming the key with `reason`.
    pub fn require(&self, key: &str, ok: bool, reason: impl Display) -> Result<()> {
        if !ok {
            return Err(self.fail(key, reason.to_string()));
        }
        Ok(())
    }
}

/// A float as the user would have written it in TOML.
fn show(v: f64) -> String {
    if v.is_nan() { "nan".into() } else { v.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_rule_names_the_key_and_the_value_given() {
        let k = Keys::new("td3");
        let msg = |r: Result<()>| r.unwrap_err().to_string();
        assert_eq!(
            msg(k.positive("actor_lr", -1e-4)),
            "invalid configuration: td3.actor_lr: must be positive, got -0.0001"
        );
        assert!(msg(k.positive("actor_lr", f64::NAN)).ends_with("got nan"));
        assert!(msg(k.positive("actor_lr", f64::INFINITY)).contains("td3.actor_lr"));
        assert!(k.positive("actor_lr", 1e-4).is_ok());
        assert!(msg(k.non_negative("policy_noise", -0.2)).contains("td3.policy_noise: must be finite and >= 0"));
        assert!(k.non_negative("policy_noise", 0.0).is_ok());
        assert!(msg(k.fraction("tau", 1.5)).contains("td3.tau: must lie in [0, 1], got 1.5"));
        assert!(k.fraction("tau", 1.0).is_ok() && k.fraction("tau", 0.0).is_ok());
        assert!(msg(k.at_least_one("policy_freq", 0u64)).contains("td3.policy_freq: must be at least 1"));
        assert!(k.size("hidden", 1).is_ok());
        let r = Keys::new("repr");
        assert!(msg(r.above_at_most("lsc_range_pct", 0.0, 0.0, 100.0)).contains("(0, 100], got 0"));
        assert!(r.above_at_most("lsc_range_pct", 100.0, 0.0, 100.0).is_ok());
        let nested = Keys::new("td3").nested("rsc");
        assert_eq!(nested, "td3.rsc");
        assert!(msg(Keys::new(&nested).non_negative("threshold_mult", -1.0)).contains("td3.rsc.threshold_mult"));
        assert!(msg(k.require("x", false, "because")).ends_with("td3.x: because"));
    }
}
