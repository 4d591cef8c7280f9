//! The one list of algorithms. Each entry names an algorithm's CLI name (and aliases), its
//! agent family (the file it lives in), whether it is in Table 2's TD3 half, and the config
//! sections it reads. [`Algo`], its names, its Table 2 order, the CLI's list and what makes two
//! configs the same run (their identity for resume) all come from here; the match arms that
//! build each agent (`experiment::run`) are exhaustive over [`Algo`], so the compiler points to
//! every place a new algorithm needs.

use crate::agents::hhqn::{Hhqn, HhqnConfig};
use crate::agents::hppo::{Hppo, HppoConfig};
use crate::agents::hyar::{HyarAgent, HyarConfig};
use crate::agents::pa::{PaAgent, PaConfig};
use crate::agents::pdqn::{Pdqn, PdqnConfig};
use crate::agents::{DdpgConfig, HybridAgent, Td3Config};
use crate::error::{Error, Result};
use crate::repr::ReprConfig;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// A section of a run's config (`[train]`, `[td3]`, ...), as an algorithm reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Section {
    /// The training loop's settings (every algorithm).
    Train,
    /// HyAR's loop settings (warm-up, buffers, batch, exploration).
    Hyar,
    /// HyAR's representation model.
    Repr,
    /// HyAR-TD3's latent TD3.
    Td3,
    /// HyAR-DDPG's latent DDPG.
    Ddpg,
    /// PADDPG's and PATD3's shared loop settings (noise, batch, buffer).
    Baseline,
    /// PADDPG's DDPG.
    Paddpg,
    /// PATD3's TD3.
    Patd3,
    /// PDQN, PDQN-TD3 and MP-DQN.
    Pdqn,
    /// HHQN and HHQN-TD3.
    Hhqn,
    /// HPPO.
    Hppo,
}

impl Section {
    /// Every section a config has.
    pub const ALL: [Section; 11] = [
        Section::Train,
        Section::Hyar,
        Section::Repr,
        Section::Td3,
        Section::Ddpg,
        Section::Baseline,
        Section::Paddpg,
        Section::Patd3,
        Section::Pdqn,
        Section::Hhqn,
        Section::Hppo,
    ];

    /// The section's TOML key.
    pub fn key(self) -> &'static str {
        match self {
            Section::Train => "train",
            Section::Hyar => "hyar",
            Section::Repr => "repr",
            Section::Td3 => "td3",
            Section::Ddpg => "ddpg",
            Section::Baseline => "baseline",
            Section::Paddpg => "paddpg",
            Section::Patd3 => "patd3",
            Section::Pdqn => "pdqn",
            Section::Hhqn => "hhqn",
            Section::Hppo => "hppo",
        }
    }
}

/// The file (agent type) an algorithm lives in; several algorithms share one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    /// `agents/hyar.rs`: HyAR over a latent TD3 or DDPG.
    Hyar,
    /// `agents/pa.rs`: PADDPG and PATD3.
    Pa,
    /// `agents/pdqn.rs`: PDQN, PDQN-TD3 and MP-DQN.
    Pdqn,
    /// `agents/hhqn.rs`: HHQN and HHQN-TD3.
    Hhqn,
    /// `agents/hppo.rs`.
    Hppo,
}

macro_rules! algorithms {
    ($(
        $(#[$doc:meta])*
        $variant:ident = $name:literal $(| $alias:literal)* {
            family: $family:ident,
            td3: $td3:literal,
            reads: [$($sec:ident),*] $(,)?
        }
    )*) => {
        /// Every algorithm, in Table 2's column order (the paper's nine, then MP-DQN).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum Algo {
            $($(#[$doc])* $variant,)*
        }

        impl Algo {
            /// Every algorithm, in Table 2's column order.
            pub const ALL: [Algo; [$(stringify!($variant)),*].len()] = [$(Algo::$variant),*];

            /// The CLI's list of names, for help texts and errors.
            pub const NAMES: &'static str = names!($($name),*);

            /// The algorithm's CLI name (also its run directory and its value in config.toml).
            pub fn name(self) -> &'static str {
                match self {
                    $(Algo::$variant => $name,)*
                }
            }

            fn from_name(s: &str) -> Option<Algo> {
                match s {
                    $($name $(| $alias)* => Some(Algo::$variant),)*
                    _ => None,
                }
            }

            /// The agent file the algorithm lives in.
            pub fn family(self) -> Family {
                match self {
                    $(Algo::$variant => Family::$family,)*
                }
            }

            /// The right half of Table 2: the algorithms built on TD3.
            pub fn is_td3_based(self) -> bool {
                match self {
                    $(Algo::$variant => $td3,)*
                }
            }

            /// The config sections the algorithm reads; the others do not change its run.
            pub fn reads(self) -> &'static [Section] {
                match self {
                    $(Algo::$variant => &[$(Section::$sec),*],)*
                }
            }
        }
    };
}

/// "a, b, ..., y or z" from the names.
macro_rules! names {
    ($last:literal) => { $last };
    ($a:literal, $b:literal) => { concat!($a, " or ", $b) };
    ($head:literal, $($rest:literal),+) => { concat!($head, ", ", names!($($rest),+)) };
}

algorithms! {
    /// Hybrid PPO: a discrete and a continuous policy head on one value function.
    Hppo = "hppo" { family: Hppo, td3: false, reads: [Train, Hppo] }
    /// Parameterized-action DDPG: one actor outputs every action's score and parameters.
    Paddpg = "paddpg" { family: Pa, td3: false, reads: [Train, Baseline, Paddpg] }
    /// Parameterized DQN: Q over discrete actions given a parameter network's output.
    Pdqn = "pdqn" { family: Pdqn, td3: false, reads: [Train, Pdqn] }
    /// Hierarchical hybrid Q-network (a DDPG-style hierarchy in the release).
    Hhqn = "hhqn" { family: Hhqn, td3: false, reads: [Train, Hhqn] }
    /// HyAR with a latent DDPG policy.
    HyarDdpg = "hyar-ddpg" { family: Hyar, td3: false, reads: [Train, Hyar, Repr, Ddpg] }
    /// PADDPG's actor with TD3's critics.
    Patd3 = "patd3" { family: Pa, td3: true, reads: [Train, Baseline, Patd3] }
    /// PDQN with twin Q networks and TD3's target rules.
    PdqnTd3 = "pdqn-td3" { family: Pdqn, td3: true, reads: [Train, Pdqn] }
    /// HHQN with twin critics.
    HhqnTd3 = "hhqn-td3" { family: Hhqn, td3: true, reads: [Train, Hhqn] }
    /// HyAR with a latent TD3 policy (the paper's main algorithm).
    HyarTd3 = "hyar-td3" { family: Hyar, td3: true, reads: [Train, Hyar, Repr, Td3] }
    /// Multi-pass DQN (Bester et al. 2019): PDQN with one Q pass per discrete action.
    Mpdqn = "mpdqn" | "mp-dqn" { family: Pdqn, td3: false, reads: [Train, Pdqn] }
}

impl Algo {
    /// Table 2's column order: the paper's nine, then MP-DQN.
    pub const TABLE2: [Algo; 10] = Algo::ALL;
    /// HyAR-TD3 and HyAR-DDPG.
    pub const HYAR: [Algo; 2] = [Algo::HyarTd3, Algo::HyarDdpg];

    /// Whether the algorithm learns a hybrid action representation (and wants a warm-up).
    pub fn is_hyar(self) -> bool {
        self.family() == Family::Hyar
    }

    /// PDQN, PDQN-TD3 and MP-DQN: one agent, one `[pdqn]` section.
    pub fn is_pdqn_family(self) -> bool {
        self.family() == Family::Pdqn
    }
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Algo {
    type Err = Error;
    /// A name or alias, in any case, with `_` for `-`.
    fn from_str(s: &str) -> Result<Self> {
        let norm = s.to_ascii_lowercase().replace('_', "-");
        Algo::from_name(&norm).ok_or_else(|| {
            Error::config(
                "algo",
                format!("unknown algorithm {norm:?}; expected one of {}", Algo::NAMES),
            )
        })
    }
}

impl Serialize for Algo {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Algo {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// A run's config sections, as the agents read them (each reads those its
/// `algorithms!` entry names).
#[derive(Clone, Copy, Debug)]
pub struct Sections<'a> {
    /// `[hyar]`: HyAR's loop settings.
    pub hyar: &'a HyarConfig,
    /// `[repr]`: HyAR's representation.
    pub repr: &'a ReprConfig,
    /// `[td3]`: HyAR-TD3's latent TD3.
    pub td3: &'a Td3Config,
    /// `[ddpg]`: HyAR-DDPG's latent DDPG.
    pub ddpg: &'a DdpgConfig,
    /// `[baseline]`: PADDPG's and PATD3's loop settings.
    pub baseline: &'a PaConfig,
    /// `[paddpg]`: PADDPG's DDPG.
    pub paddpg: &'a DdpgConfig,
    /// `[patd3]`: PATD3's TD3.
    pub patd3: &'a Td3Config,
    /// `[pdqn]`: PDQN, PDQN-TD3 and MP-DQN.
    pub pdqn: &'a PdqnConfig,
    /// `[hhqn]`: HHQN and HHQN-TD3.
    pub hhqn: &'a HhqnConfig,
    /// `[hppo]`: HPPO.
    pub hppo: &'a HppoConfig,
}

/// Everything an agent is built from; every agent has the same constructor,
/// [`BuildAgent::from_context`].
#[derive(Clone, Copy, Debug)]
pub struct AgentContext<'a> {
    /// The algorithm to build (a family with several reads its variant from it).
    pub algo: Algo,
    /// Observation dimension.
    pub state_dim: usize,
    /// P_k, the parameter count of every discrete action k.
    pub param_sizes: &'a [usize],
    /// The run seed; each agent derives its streams from it.
    pub seed: u64,
    /// The run's config sections.
    pub sections: Sections<'a>,
}

/// The one constructor signature of every agent family.
pub trait BuildAgent: HybridAgent + Sized {
    /// The agent `ctx.algo` with the sections it reads, or a typed error naming a bad key.
    fn from_context(ctx: &AgentContext) -> Result<Self>;
}

/// Every agent family, for static dispatch and checkpoints (variant order is the checkpoint
/// layout: append, never reorder).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)]
pub enum AnyAgent {
    /// HyAR-TD3 and HyAR-DDPG.
    Hyar(HyarAgent),
    /// PADDPG and PATD3.
    Pa(PaAgent),
    /// PDQN, PDQN-TD3 and MP-DQN.
    Pdqn(Pdqn),
    /// HHQN and HHQN-TD3.
    Hhqn(Hhqn),
    /// HPPO.
    Hppo(Hppo),
}

impl AnyAgent {
    /// The agent `ctx.algo`, built by its family's [`BuildAgent::from_context`].
    pub fn new(ctx: &AgentContext) -> Result<Self> {
        Ok(match ctx.algo.family() {
            Family::Hyar => AnyAgent::Hyar(HyarAgent::from_context(ctx)?),
            Family::Pa => AnyAgent::Pa(PaAgent::from_context(ctx)?),
            Family::Pdqn => AnyAgent::Pdqn(Pdqn::from_context(ctx)?),
            Family::Hhqn => AnyAgent::Hhqn(Hhqn::from_context(ctx)?),
            Family::Hppo => AnyAgent::Hppo(Hppo::from_context(ctx)?),
        })
    }

    /// The agent behind the common interface, read-only.
    pub fn get(&self) -> &dyn HybridAgent {
        match self {
            AnyAgent::Hyar(a) => a,
            AnyAgent::Pa(a) => a,
            AnyAgent::Pdqn(a) => a,
            AnyAgent::Hhqn(a) => a,
            AnyAgent::Hppo(a) => a,
        }
    }

    /// The agent behind the common interface.
    pub fn inner(&mut self) -> &mut dyn HybridAgent {
        match self {
            AnyAgent::Hyar(a) => a,
            AnyAgent::Pa(a) => a,
            AnyAgent::Pdqn(a) => a,
            AnyAgent::Hhqn(a) => a,
            AnyAgent::Hppo(a) => a,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every algorithm builds through its family's one constructor from default sections, and
    /// the PDQN family refuses an algorithm that is not its own instead of building a PDQN.
    #[test]
    fn every_algorithm_builds_from_a_context_and_a_family_refuses_a_stranger() {
        let (hyar, repr, td3, ddpg) = (
            HyarConfig::default(),
            ReprConfig::default(),
            Td3Config::default(),
            DdpgConfig::default(),
        );
        let (baseline, paddpg, patd3) = (
            PaConfig::default(),
            crate::agents::pa::paddpg_default(),
            crate::agents::pa::patd3_default(),
        );
        let (pdqn, hhqn, hppo) = (PdqnConfig::default(), HhqnConfig::default(), HppoConfig::default());
        let sections = Sections {
            hyar: &hyar,
            repr: &repr,
            td3: &td3,
            ddpg: &ddpg,
            baseline: &baseline,
            paddpg: &paddpg,
            patd3: &patd3,
            pdqn: &pdqn,
            hhqn: &hhqn,
            hppo: &hppo,
        };
        let sizes = [1, 1, 1];
        let ctx = |algo| AgentContext {
            algo,
            state_dim: 9,
            param_sizes: &sizes,
            seed: 0,
            sections,
        };
        for algo in Algo::ALL {
            let agent = AnyAgent::new(&ctx(algo)).unwrap_or_else(|e| panic!("{algo}: {e}"));
            let family = match agent {
                AnyAgent::Hyar(_) => Family::Hyar,
                AnyAgent::Pa(_) => Family::Pa,
                AnyAgent::Pdqn(_) => Family::Pdqn,
                AnyAgent::Hhqn(_) => Family::Hhqn,
                AnyAgent::Hppo(_) => Family::Hppo,
            };
            assert_eq!(family, algo.family(), "{algo}");
        }
        let e = Pdqn::from_context(&ctx(Algo::Hppo)).unwrap_err().to_string();
        assert!(e.contains("hppo is not in the PDQN family"), "{e}");
    }

    #[test]
    fn every_algorithm_has_a_name_that_parses_back_and_reads_the_loop() {
        for a in Algo::ALL {
            assert_eq!(a.name().parse::<Algo>().unwrap(), a);
            assert_eq!(
                a.to_string().to_uppercase().replace('-', "_").parse::<Algo>().unwrap(),
                a
            );
            assert!(Algo::NAMES.contains(a.name()), "{a}");
            assert_eq!(a.reads()[0], Section::Train, "{a}");
        }
        assert_eq!("mp-dqn".parse::<Algo>().unwrap(), Algo::Mpdqn);
        let e = "sac".parse::<Algo>().unwrap_err().to_string();
        assert!(
            e.contains("\"sac\"") && e.contains("hppo, paddpg,") && e.ends_with("hyar-td3 or mpdqn"),
            "{e}"
        );
        assert_eq!(Algo::ALL.iter().filter(|a| a.is_hyar()).count(), 2);
        assert_eq!(Algo::ALL.iter().filter(|a| a.is_td3_based()).count(), 4);
        assert_eq!(Algo::ALL.iter().filter(|a| a.is_pdqn_family()).count(), 3);
    }
}
