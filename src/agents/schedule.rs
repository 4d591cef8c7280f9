//! The exploration schedules: HyAR's Gaussian std (algorithms spec 6.3) and PDQN's epsilon
//! (algorithms spec 8.3) both decay linearly per episode, then stay at their end value.

/// `start` -> `end` linearly over `over` episodes, then `end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearDecay {
    /// The value at episode 0.
    pub start: f64,
    /// The value from episode `over` on.
    pub end: f64,
    /// Episodes the decay takes (0: `end` from the start).
    pub over: u64,
}

impl LinearDecay {
    /// The value after `episodes` finished episodes.
    pub fn at(&self, episodes: u64) -> f64 {
        if episodes >= self.over {
            self.end
        } else {
            self.start - (self.start - self.end) * episodes as f64 / self.over as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decays_linearly_then_holds_its_end() {
        let d = LinearDecay {
            start: 1.0,
            end: 0.1,
            over: 1000,
        };
        assert_eq!(d.at(0), 1.0);
        assert!((d.at(500) - 0.55).abs() < 1e-15);
        assert!((d.at(999) - 0.1009).abs() < 1e-12);
        assert_eq!(d.at(1000), 0.1);
        assert_eq!(d.at(5000), 0.1);
        assert_eq!(LinearDecay { over: 0, ..d }.at(0), 0.1);
    }
}
