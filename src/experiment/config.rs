//! A run's full configuration: `data/configs/<env>.toml` (the CODE's per-env values,
//! algorithms spec 1 and 6) overlaid with command-line `--set key=value` overrides. Every key of the
//! paper-vs-code list (algorithms spec 11) and every Table 8 ablation is a field here.

use crate::agents::hhqn::HhqnConfig;
use crate::agents::hppo::HppoConfig;
pub use crate::agents::hyar::HyarConfig;
use crate::agents::pa::{PaConfig, paddpg_default, patd3_default};
use crate::agents::pdqn::PdqnConfig;
pub use crate::agents::registry::Algo;
use crate::agents::registry::{AgentContext, Section, Sections};
use crate::agents::{DdpgConfig, Td3Config};
use crate::envs::{EnvId, EnvOptions};
use crate::error::{Error, Result};
pub use crate::repr::ReprConfig;
use crate::validate::Keys;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where evaluation episodes run (algorithms spec 7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalEnv {
    /// A separate env seeded from the run seed (default).
    Separate,
    /// The CODE's behaviour: the training env; the interrupted training episode is finished
    /// greedily (not stored, no updates) before evaluating, and then ends.
    Shared,
}

/// The training loop's settings, shared by every algorithm (algorithms spec 7); HyAR's own
/// loop settings are its `[hyar]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainSettings {
    /// RL env steps (HyAR's warm-up excluded).
    pub total_steps: u64,
    /// Evaluate every this many env steps ...
    pub eval_every: u64,
    /// ... over this many episodes.
    pub eval_episodes: usize,
    /// Where evaluation episodes run.
    pub eval_env: EvalEnv,
    /// final.json: mean of the metric over the last this many evaluations.
    pub final_evals: usize,
    /// Checkpoint at the first episode end after this many seconds (0: only at the end).
    pub checkpoint_secs: u64,
    /// ... or after this many episodes (0: off); deterministic, used by tests.
    pub checkpoint_episodes: u64,
    /// Also keep the checkpoint of the first episode end at or past every multiple of this
    /// many env steps (and the one after warm-up and pre-training, at step 0), as
    /// `checkpoints/step-<multiple>.bin`, for `hyar fork --at` to continue from (0: off).
    /// Changes no number of the run.
    pub keep_checkpoint_every: u64,
}

/// Keys of HyAR's `[hyar]` section that older configs (checkpoints and `config.toml` files
/// before format 6) kept in `[train]`; [`RunConfig::from_toml`] moves them.
const MOVED_TO_HYAR: [&str; 10] = [
    "warmup_episodes",
    "rl_buffer",
    "rl_buffer_ddpg",
    "embed_buffer",
    "batch_size",
    "learning_starts",
    "update_at_episode_start",
    "sigma_start",
    "sigma_end",
    "sigma_decay_episodes",
];

impl TrainSettings {
    /// Every value usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("train");
        k.at_least_one("total_steps", self.total_steps)?;
        k.at_least_one("eval_every", self.eval_every)?;
        k.require(
            "eval_every",
            self.eval_every <= self.total_steps,
            format_args!(
                "{} exceeds train.total_steps ({}): the run would end without an evaluation to score",
                self.eval_every, self.total_steps
            ),
        )?;
        k.size("eval_episodes", self.eval_episodes)?;
        k.size("final_evals", self.final_evals)
    }
}

impl Default for TrainSettings {
    fn default() -> Self {
        TrainSettings {
            total_steps: 200_000,
            eval_every: 500,
            eval_episodes: 100,
            eval_env: EvalEnv::Separate,
            final_evals: 10,
            checkpoint_secs: 300,
            checkpoint_episodes: 0,
            keep_checkpoint_every: 0,
        }
    }
}

/// A run's whole configuration: the env, the algorithm, the seed and every section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The env.
    pub env: EnvId,
    /// The algorithm.
    pub algo: Algo,
    /// The run seed (every stream of the run derives from it).
    pub seed: u64,
    /// The env's options (noise, caps, variants; environments spec).
    #[serde(default)]
    pub env_options: EnvOptions,
    /// The training loop's settings.
    #[serde(default)]
    pub train: TrainSettings,
    /// HyAR's loop settings (warm-up, buffers, batch, exploration schedule).
    #[serde(default)]
    pub hyar: HyarConfig,
    /// HyAR's representation.
    #[serde(default)]
    pub repr: ReprConfig,
    /// HyAR-TD3's latent TD3.
    #[serde(default)]
    pub td3: Td3Config,
    /// HyAR-DDPG's latent DDPG.
    #[serde(default)]
    pub ddpg: DdpgConfig,
    /// The off-policy baselines' loop settings (exploration noise, batch, buffer).
    #[serde(default)]
    pub baseline: PaConfig,
    /// PADDPG's DDPG (its own defaults: the CODE's PADDPG script).
    #[serde(default = "paddpg_default")]
    pub paddpg: DdpgConfig,
    /// PATD3's TD3 (its own defaults: the CODE's PATD3 script).
    #[serde(default = "patd3_default")]
    pub patd3: Td3Config,
    /// PDQN, PDQN-TD3 and MP-DQN.
    #[serde(default)]
    pub pdqn: PdqnConfig,
    /// HHQN and HHQN-TD3.
    #[serde(default)]
    pub hhqn: HhqnConfig,
    /// HPPO.
    #[serde(default)]
    pub hppo: HppoConfig,
}

/// The dotted keys at which two TOML tables differ, in key order.
fn table_differences(a: &toml::Table, b: &toml::Table) -> Vec<String> {
    fn walk(prefix: &str, a: &toml::Table, b: &toml::Table, out: &mut Vec<String>) {
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        for k in keys {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match (a.get(k), b.get(k)) {
                (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => walk(&key, x, y, out),
                (x, y) if x != y => out.push(key),
                _ => {}
            }
        }
    }
    let mut out = Vec::new();
    walk("", a, b, &mut out);
    out
}

impl RunConfig {
    /// Load `<dir>/<env stem>.toml` over the shipped config of the env ([`shipped_config`]: a
    /// key the file leaves out keeps its shipped value), set env/algo/seed, then apply
    /// `key=value` overrides
    /// (dotted keys, TOML values; a bare word is taken as a string). The override
    /// `profile=NAME` first merges `<dir>/profiles/NAME/<algo>.toml` and then
    /// `<algo>.<env stem>.toml` (`paper`: the paper's table values where they differ from the
    /// code's; `release`: the baselines' release bugs switched back on, algorithms spec 8); a
    /// `dir` without `profiles/NAME` takes the built-in profile of that name.
    pub fn load(config_dir: &Path, env: EnvId, algo: Algo, seed: u64, overrides: &[String]) -> Result<Self> {
        Self::load_from(Some(config_dir), env, algo, seed, overrides)
    }

    /// As [`RunConfig::load`] from the configs and profiles built into the binary (the
    /// `data/configs/` of its source), so a run needs no files beside it.
    pub fn load_builtin(env: EnvId, algo: Algo, seed: u64, overrides: &[String]) -> Result<Self> {
        Self::load_from(None, env, algo, seed, overrides)
    }

    /// [`RunConfig::load`] from `config_dir`, or from the built-in configs if `None`.
    pub fn load_from(
        config_dir: Option<&Path>,
        env: EnvId,
        algo: Algo,
        seed: u64,
        overrides: &[String],
    ) -> Result<Self> {
        // The file goes over the shipped one: a key it leaves out keeps the env's shipped (CODE)
        // value, never an algorithm's generic default.
        let mut table: toml::Table = shipped_config(env).parse().expect("the shipped configs parse");
        // Where each value came from, for errors: the env's file, then the profile's files.
        let mut sources: Vec<(String, toml::Table)> = Vec::new();
        if let Some(dir) = config_dir {
            let path = dir.join(format!("{}.toml", env.config_stem()));
            let text = std::fs::read_to_string(&path)
                .map_err(|e| Error::config("config", format!("cannot read {}: {e}", path.display())))?;
            let given: toml::Table = text
                .parse()
                .map_err(|e| Error::config("config", format!("{}: {e}", path.display())))?;
            merge(&mut table, given.clone());
            sources.push((path.display().to_string(), given));
        }
        table.insert("env".into(), toml::Value::String(env.to_string()));
        table.insert("algo".into(), toml::Value::String(algo.to_string()));
        table.insert("seed".into(), toml::Value::Integer(seed as i64));
        let (profiles, overrides): (Vec<&String>, Vec<&String>) =
            overrides.iter().partition(|o| o.trim_start().starts_with("profile="));
        for p in profiles {
            let name = p.trim_start()["profile=".len()..].trim();
            for (file, text) in profile_files(config_dir, name, algo, env)? {
                let extra: toml::Table = text
                    .parse()
                    .map_err(|e| Error::config("profile", format!("{file}: {e}")))?;
                sources.push((file, extra.clone()));
                merge(&mut table, extra);
            }
        }
        apply_overrides(table, &overrides, &sources)
    }

    /// This config with `overrides` (`key=value`, as `--set` takes them) applied over it, and
    /// checked: the config of a fork ([`RunDir::fork_from`](super::run_dir::RunDir::fork_from)).
    /// The env, algorithm and seed are the run's and stay; `profile=` is refused too (a
    /// profile's keys are given one by one).
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self> {
        if let Some(p) = overrides.iter().find(|o| o.trim_start().starts_with("profile=")) {
            return Err(Error::config(
                "--set",
                format!("{p:?}: a profile cannot be merged over a run's config; give its keys with --set"),
            ));
        }
        for o in overrides {
            let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
            if ["env", "algo", "seed"].contains(&key) {
                return Err(Error::config("--set", format!("{o:?}: a fork keeps its run's {key}")));
            }
        }
        let table = toml::Table::try_from(self).expect("a run config always serialises");
        apply_overrides(table, &overrides.iter().collect::<Vec<_>>(), &[])
    }

    /// The config of a run on a custom env named `name` ([`EnvId::custom`]; the name its
    /// [`HybridEnv::name`](crate::envs::HybridEnv::name) gives): every section's defaults (the
    /// CODE's Platform values: 5000 warm-up episodes, 200k steps, an evaluation of 100 episodes
    /// every 500 steps), then `<config_dir>/<name>.toml` if a directory is given, then
    /// `overrides` as [`RunConfig::load`] takes them (`profile=NAME` included).
    pub fn for_custom(
        config_dir: Option<&Path>,
        name: &str,
        algo: Algo,
        seed: u64,
        overrides: &[String],
    ) -> Result<Self> {
        Self::load_from(config_dir, EnvId::custom(name)?, algo, seed, overrides)
    }

    /// A config.toml as written by [`RunConfig::to_toml`] (older layouts migrate), checked.
    pub fn from_toml(text: &str) -> Result<Self> {
        let table = text
            .parse::<toml::Table>()
            .map_err(|e| Error::config("config.toml", e.to_string()))?;
        Self::from_table(table)
    }

    fn from_table(mut table: toml::Table) -> Result<Self> {
        // An older config's HyAR keys in [train] (and `--set train.warmup_episodes=..`, as the
        // docs of earlier versions wrote it) go to [hyar], overriding what it holds.
        if let Some(toml::Value::Table(train)) = table.get_mut("train") {
            let moved: Vec<(String, toml::Value)> = MOVED_TO_HYAR
                .iter()
                .filter_map(|k| train.remove(*k).map(|v| (k.to_string(), v)))
                .collect();
            if !moved.is_empty() {
                let hyar = table
                    .entry("hyar")
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                let Some(hyar) = hyar.as_table_mut() else {
                    return Err(Error::config("hyar", "must be a table"));
                };
                hyar.extend(moved);
            }
        }
        // PADDPG's and PATD3's sections default to their own values, not to HyAR-DDPG's and
        // HyAR-TD3's: a partly given table is completed from them, key by key, before serde
        // would fill the rest from the shared struct's defaults.
        let own = [
            ("paddpg", toml::Table::try_from(paddpg_default())),
            ("patd3", toml::Table::try_from(patd3_default())),
        ];
        for (key, defaults) in own {
            if let Some(toml::Value::Table(given)) = table.get(key) {
                let mut full = defaults.expect("a section's defaults always serialise");
                merge(&mut full, given.clone());
                table.insert(key.into(), toml::Value::Table(full));
            }
        }
        let cfg: RunConfig = match toml::Value::Table(table.clone()).try_into() {
            Ok(cfg) => cfg,
            Err(e) => return Err(type_error(&table, &e)),
        };
        cfg.check()?;
        Ok(cfg)
    }

    /// A value to fill in before the real config is restored (checkpoint loading).
    pub fn placeholder() -> Self {
        RunConfig {
            env: EnvId::Platform,
            algo: Algo::HyarTd3,
            seed: 0,
            env_options: EnvOptions::default(),
            train: TrainSettings::default(),
            hyar: HyarConfig::default(),
            repr: ReprConfig::default(),
            td3: Td3Config::default(),
            ddpg: DdpgConfig::default(),
            baseline: PaConfig::default(),
            paddpg: paddpg_default(),
            patd3: patd3_default(),
            pdqn: PdqnConfig::default(),
            hhqn: HhqnConfig::default(),
            hppo: HppoConfig::default(),
        }
    }

    /// What makes two configs the same run: every section the algorithm reads
    /// ([`Algo::reads`]), with the checkpoint cadence and the checkpoints kept (which change no
    /// number) and the sections it never reads reset to their defaults. A checkpoint resumes
    /// under any config of the same identity.
    pub fn identity(&self) -> toml::Table {
        let table = |c: &RunConfig| toml::Table::try_from(c).expect("a run config always serialises");
        let d = RunConfig::placeholder();
        let mut id = self.clone();
        id.train.checkpoint_secs = d.train.checkpoint_secs;
        id.train.checkpoint_episodes = d.train.checkpoint_episodes;
        id.train.keep_checkpoint_every = d.train.keep_checkpoint_every;
        let (mut id, defaults) = (table(&id), table(&d));
        for sec in Section::ALL.into_iter().filter(|s| !self.algo.reads().contains(s)) {
            let key = sec.key();
            id.insert(key.into(), defaults[key].clone());
        }
        id
    }

    /// The dotted keys at which two configs' identities differ (empty: the same run).
    pub fn differences(&self, other: &RunConfig) -> Vec<String> {
        table_differences(&self.identity(), &other.identity())
    }

    /// The dotted keys at which `other` differs from this config in sections this config's
    /// algorithm does not read: settings that would change nothing of its run (a fork refuses
    /// them, so that a mistyped section is not a silent no-op).
    pub fn unread_differences(&self, other: &RunConfig) -> Vec<String> {
        let table = |c: &RunConfig| toml::Table::try_from(c).expect("a run config always serialises");
        let unread: Vec<&str> = Section::ALL
            .into_iter()
            .filter(|s| !self.algo.reads().contains(s))
            .map(|s| s.key())
            .collect();
        table_differences(&table(self), &table(other))
            .into_iter()
            .filter(|k| unread.contains(&k.split('.').next().unwrap_or_default()))
            .collect()
    }

    /// The config as TOML (a run directory's config.toml).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run config always serialises")
    }

    /// What the agent is built from: the env's sizes, the seed and this config's sections.
    pub fn agent_context<'a>(&'a self, state_dim: usize, param_sizes: &'a [usize]) -> AgentContext<'a> {
        AgentContext {
            algo: self.algo,
            state_dim,
            param_sizes,
            seed: self.seed,
            sections: self.sections(),
        }
    }

    /// The algorithms' sections, as the agents read them.
    pub fn sections(&self) -> Sections<'_> {
        Sections {
            hyar: &self.hyar,
            repr: &self.repr,
            td3: &self.td3,
            ddpg: &self.ddpg,
            baseline: &self.baseline,
            paddpg: &self.paddpg,
            patd3: &self.patd3,
            pdqn: &self.pdqn,
            hhqn: &self.hhqn,
            hppo: &self.hppo,
        }
    }

    /// The capacity of the algorithm's replay buffer (HPPO: its rollout length).
    pub fn rl_buffer(&self) -> usize {
        match self.algo {
            Algo::HyarTd3 => self.hyar.rl_buffer,
            Algo::HyarDdpg => self.hyar.rl_buffer_ddpg,
            Algo::Paddpg | Algo::Patd3 => self.baseline.rl_buffer,
            Algo::Pdqn | Algo::PdqnTd3 | Algo::Mpdqn => self.pdqn.rl_buffer,
            Algo::Hhqn | Algo::HhqnTd3 => self.hhqn.rl_buffer,
            Algo::Hppo => self.hppo.rollout_steps,
        }
    }

    /// Every section's values usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        self.train.check()?;
        self.hyar.check()?;
        self.repr.check()?;
        self.td3.check("td3")?;
        self.ddpg.check("ddpg")?;
        self.baseline.check()?;
        self.paddpg.check("paddpg")?;
        self.patd3.check("patd3")?;
        self.hhqn.check()?;
        self.hppo.check()
    }
}

/// One entry of [`BUILTIN_PROFILES`]: the file's text built in.
macro_rules! builtin_profile {
    ($profile:literal, $file:literal) => {
        (
            $profile,
            $file,
            include_str!(concat!("../../data/configs/profiles/", $profile, "/", $file)),
        )
    };
}

/// The env's config as shipped in `data/configs/`, built into the binary.
pub fn shipped_config(env: EnvId) -> &'static str {
    match env {
        EnvId::Platform => include_str!("../../data/configs/platform.toml"),
        EnvId::Goal => include_str!("../../data/configs/goal.toml"),
        EnvId::HardGoal => include_str!("../../data/configs/hard_goal.toml"),
        EnvId::CatchPoint => include_str!("../../data/configs/catch_point.toml"),
        EnvId::HardMove(_) => include_str!("../../data/configs/hard_move.toml"),
        // A custom env starts from every section's defaults (the CODE's Platform values).
        EnvId::Custom(_) => "",
    }
}

/// The profiles built into the binary: (profile, file name, text), every file of
/// `data/configs/profiles/` (a test checks the list against the directory).
pub const BUILTIN_PROFILES: &[(&str, &str, &str)] = &[
    builtin_profile!("ablation-concat", "hyar-td3.toml"),
    builtin_profile!("ablation-dim-12", "hyar-td3.toml"),
    builtin_profile!("ablation-dim-3", "hyar-td3.toml"),
    builtin_profile!("ablation-lsc-100", "hyar-td3.toml"),
    builtin_profile!("ablation-lsc-80", "hyar-td3.toml"),
    builtin_profile!("ablation-lsc-90", "hyar-td3.toml"),
    builtin_profile!("ablation-no-dynamics", "hyar-td3.toml"),
    builtin_profile!("ablation-no-rsc", "hyar-td3.toml"),
    builtin_profile!("ablation-parallel-head", "hyar-td3.toml"),
    builtin_profile!("dpg-actor", "hyar-td3.toml"),
    builtin_profile!("paper", "hhqn.toml"),
    builtin_profile!("paper", "hppo.toml"),
    builtin_profile!("paper", "hyar-ddpg.toml"),
    builtin_profile!("paper", "hyar-td3.toml"),
    builtin_profile!("paper", "mpdqn.toml"),
    builtin_profile!("paper", "paddpg.toml"),
    builtin_profile!("paper", "pdqn-td3.toml"),
    builtin_profile!("paper", "pdqn.toml"),
    builtin_profile!("paper-ddpg-tau", "hyar-ddpg.toml"),
    builtin_profile!("release", "hhqn-td3.toml"),
    builtin_profile!("release", "hhqn.toml"),
    builtin_profile!("release", "hppo.goal.toml"),
    builtin_profile!("release", "hppo.toml"),
    builtin_profile!("release", "pdqn-td3.toml"),
    builtin_profile!("release", "pdqn.goal.toml"),
    builtin_profile!("release", "pdqn.hard_goal.toml"),
    builtin_profile!("release", "pdqn.platform.toml"),
    builtin_profile!("twin-critic", "hyar-ddpg.toml"),
    builtin_profile!("twin-critic-dpg", "hyar-ddpg.toml"),
    builtin_profile!("twin-critic-dpg-delay", "hyar-ddpg.toml"),
];

/// The names of the built-in profiles, each once, in order.
pub fn builtin_profile_names() -> Vec<&'static str> {
    let mut names: Vec<&str> = BUILTIN_PROFILES.iter().map(|(p, ..)| *p).collect();
    names.dedup();
    names
}

/// The files profile `name` merges for `algo` on `env`, in order (the algorithm's, then its
/// env-specific one), each with where it came from: `<dir>/profiles/<name>/` if that folder
/// exists, else the built-in profile.
fn profile_files(dir: Option<&Path>, name: &str, algo: Algo, env: EnvId) -> Result<Vec<(String, String)>> {
    let plain = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if name.is_empty() || !plain {
        return Err(Error::config(
            "profile",
            format!("{name:?} is not a profile name (letters, digits, - and _ only)"),
        ));
    }
    let wanted = [format!("{algo}.toml"), format!("{algo}.{}.toml", env.config_stem())];
    if let Some(folder) = dir.map(|d| d.join("profiles").join(name)).filter(|f| f.is_dir()) {
        let mut out = Vec::new();
        for file in wanted.iter().map(|w| folder.join(w)) {
            match std::fs::read_to_string(&file) {
                Ok(text) => out.push((file.display().to_string(), text)),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::config("profile", format!("cannot read {}: {e}", file.display()))),
            }
        }
        return Ok(out);
    }
    if !builtin_profile_names().contains(&name) {
        let looked = match dir {
            Some(d) => format!("not under {} nor built in", d.join("profiles").display()),
            None => "not built in".to_string(),
        };
        return Err(Error::config(
            "profile",
            format!(
                "no profile {name:?} ({looked}; built in: {})",
                builtin_profile_names().join(", ")
            ),
        ));
    }
    Ok(wanted
        .iter()
        .filter_map(|w| {
            BUILTIN_PROFILES
                .iter()
                .find(|(p, f, _)| *p == name && f == w)
                .map(|(_, f, text)| (format!("built-in profile {name}/{f}"), text.to_string()))
        })
        .collect())
}

/// A value of the wrong type (or an unknown key) as an error naming its dotted key: the merged
/// table is written out and parsed again as text, whose error carries the offending span.
fn type_error(table: &toml::Table, e: &toml::de::Error) -> Error {
    let text = toml::to_string(table).unwrap_or_default();
    let located = toml::from_str::<RunConfig>(&text).err().and_then(|e2| {
        let at = e2.span()?.start;
        Some((key_at(&text, at)?, e2.message().to_string()))
    });
    match located {
        Some((key, message)) => Error::config(key, message),
        None => Error::config("config", e.message().to_string()),
    }
}

/// The dotted key of the TOML line holding byte `at` of `text` (the key of `key = value`
/// under the last `[section]` header before it, or that header).
fn key_at(text: &str, at: usize) -> Option<String> {
    let upto = text.get(..at)?;
    let line_start = upto.rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("");
    let section = upto[..line_start]
        .lines()
        .rev()
        .find_map(|l| l.trim().strip_prefix('[').and_then(|l| l.strip_suffix(']')));
    let key = line.split_once('=').map(|(k, _)| k.trim().trim_matches('"'));
    match (line.trim().strip_prefix('['), section, key) {
        (Some(header), _, _) => Some(header.trim_end_matches(']').to_string()),
        (None, Some(sec), Some(k)) => Some(format!("{sec}.{k}")),
        (None, None, Some(k)) => Some(k.to_string()),
        _ => None,
    }
}

/// Whether the dotted `key` is set in `table`.
fn sets(table: &toml::Table, key: &str) -> bool {
    let mut node = table;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, p) in parts.iter().enumerate() {
        match node.get(*p) {
            Some(toml::Value::Table(t)) if i + 1 < parts.len() => node = t,
            Some(_) => return i + 1 == parts.len(),
            None => return false,
        }
    }
    true
}

/// `overrides` applied over `table`, then parsed and checked; an invalid value's error names
/// the `--set` that gave it, else the file of `sources` (the latest first) that set it.
fn apply_overrides(
    mut table: toml::Table,
    overrides: &[&String],
    sources: &[(String, toml::Table)],
) -> Result<RunConfig> {
    for o in overrides {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        if let Some(flag) = [("env", "--env"), ("algo", "--algo"), ("seed", "--seed")]
            .iter()
            .find_map(|&(k, flag)| (key == k).then_some(flag))
        {
            return Err(Error::config(
                "--set",
                format!("{o:?}: the run's {key} is given by {flag}, not by --set"),
            ));
        }
        apply_override(&mut table, o)?;
    }
    RunConfig::from_table(table).map_err(|e| match e {
        Error::Config { field, reason } => {
            let set = overrides
                .iter()
                .rev()
                .find(|o| o.split_once('=').is_some_and(|(k, _)| k.trim() == field));
            let from = match set {
                Some(o) => format!("--set {o}"),
                None => match sources.iter().rev().find(|(_, t)| sets(t, &field)) {
                    Some((file, _)) => file.clone(),
                    None => return Error::Config { field, reason },
                },
            };
            Error::Config {
                reason: format!("{reason} (from {from})"),
                field,
            }
        }
        other => other,
    })
}

/// Deep merge: tables merge key by key, anything else is replaced.
fn merge(into: &mut toml::Table, from: toml::Table) {
    for (k, v) in from {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

/// `a.b.c=value`: value parsed as a TOML value, else taken as a string.
fn apply_override(table: &mut toml::Table, spec: &str) -> Result<()> {
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| Error::config("--set", format!("{spec:?} is not key=value")))?;
    let key = key.trim();
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(Error::config("--set", format!("bad key {key:?}")));
    }
    let mut node = table;
    for p in &parts[..parts.len() - 1] {
        node = node
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| Error::config("--set", format!("{key}: {p} is not a table")))?;
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A config written before HyAR's keys had their own section (a `config.toml` of
    /// `results/runs`, a `--set train.warmup_episodes=..`) still loads, its keys in `[hyar]`,
    /// and is the same run as the config written today.
    #[test]
    fn older_configs_keep_hyars_keys_in_train_and_load_as_the_same_run() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/configs");
        let old = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("results/runs/hard-move-8/hyar-td3/seed0/config.toml"),
        )
        .unwrap();
        assert!(old.contains("[train]") && old.contains("warmup_episodes = 5000") && !old.contains("[hyar]"));
        let cfg = RunConfig::from_toml(&old).unwrap();
        assert_eq!(cfg.hyar.warmup_episodes, 5000);
        assert_eq!(cfg.hyar.rl_buffer, 1_000_000);
        let now = RunConfig::load(&dir, EnvId::HardMove(8), Algo::HyarTd3, 0, &[]).unwrap();
        assert_eq!(cfg.differences(&now), Vec::<String>::new());
        // Both spellings of an override reach [hyar]; the old one overrides the file's value.
        for key in ["train.warmup_episodes", "hyar.warmup_episodes"] {
            let c = RunConfig::load(&dir, EnvId::Platform, Algo::HyarTd3, 0, &[format!("{key}=7")]).unwrap();
            assert_eq!(c.hyar.warmup_episodes, 7, "{key}");
        }
        // A baseline does not read [hyar]: another warm-up is the same baseline run.
        let a = RunConfig::load(&dir, EnvId::Platform, Algo::Pdqn, 0, &[]).unwrap();
        let b = RunConfig::load(&dir, EnvId::Platform, Algo::Pdqn, 0, &["hyar.warmup_episodes=7".into()]).unwrap();
        assert!(a.differences(&b).is_empty());
        let h = RunConfig::load(
            &dir,
            EnvId::Platform,
            Algo::HyarDdpg,
            0,
            &["hyar.warmup_episodes=7".into()],
        )
        .unwrap();
        let h0 = RunConfig::load(&dir, EnvId::Platform, Algo::HyarDdpg, 0, &[]).unwrap();
        assert_eq!(h.differences(&h0), vec!["hyar.warmup_episodes".to_string()]);
    }

    /// The built-in profiles are exactly the files of `data/configs/profiles/`, and the built-in
    /// configs and profiles give the same run as the directory, for every env, algorithm and
    /// profile; a folder without `profiles/` takes the built-in profiles.
    #[test]
    fn built_in_configs_and_profiles_are_the_shipped_files() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/configs");
        let mut on_disk = Vec::new();
        for p in std::fs::read_dir(root.join("profiles")).unwrap() {
            let p = p.unwrap().path();
            for f in std::fs::read_dir(&p).unwrap() {
                let f = f.unwrap().path();
                let name = |q: &Path| q.file_name().unwrap().to_str().unwrap().to_string();
                on_disk.push((name(&p), name(&f), std::fs::read_to_string(&f).unwrap()));
            }
        }
        on_disk.sort();
        let mut built: Vec<(String, String, String)> = BUILTIN_PROFILES
            .iter()
            .map(|(p, f, t)| (p.to_string(), f.to_string(), t.to_string()))
            .collect();
        built.sort();
        assert_eq!(
            built, on_disk,
            "BUILTIN_PROFILES must list every file of data/configs/profiles"
        );
        assert_eq!(
            builtin_profile_names(),
            [
                "ablation-concat",
                "ablation-dim-12",
                "ablation-dim-3",
                "ablation-lsc-100",
                "ablation-lsc-80",
                "ablation-lsc-90",
                "ablation-no-dynamics",
                "ablation-no-rsc",
                "ablation-parallel-head",
                "dpg-actor",
                "paper",
                "paper-ddpg-tau",
                "release",
                "twin-critic",
                "twin-critic-dpg",
                "twin-critic-dpg-delay"
            ]
        );

        let bare = std::env::temp_dir().join(format!("hyar-bare-configs-{}", std::process::id()));
        std::fs::create_dir_all(&bare).unwrap();
        for env in [
            EnvId::Platform,
            EnvId::Goal,
            EnvId::HardGoal,
            EnvId::CatchPoint,
            EnvId::HardMove(6),
        ] {
            std::fs::copy(
                root.join(format!("{}.toml", env.config_stem())),
                bare.join(format!("{}.toml", env.config_stem())),
            )
            .unwrap();
            for algo in Algo::ALL {
                for profile in std::iter::once(None).chain(builtin_profile_names().into_iter().map(Some)) {
                    let set: Vec<String> = profile.map(|p| format!("profile={p}")).into_iter().collect();
                    let dir = RunConfig::load(&root, env, algo, 3, &set).unwrap();
                    let built = RunConfig::load_builtin(env, algo, 3, &set).unwrap();
                    let no_profiles = RunConfig::load(&bare, env, algo, 3, &set).unwrap();
                    assert_eq!(dir, built, "{env} {algo} {profile:?}");
                    assert_eq!(dir, no_profiles, "{env} {algo} {profile:?}");
                }
            }
        }
        // A profile is really merged (release switches PDQN's bug on), and an unknown one is an
        // error listing the built-in names.
        let set = ["profile=release".to_string()];
        assert!(
            RunConfig::load_builtin(EnvId::Platform, Algo::Pdqn, 0, &set)
                .unwrap()
                .pdqn
                .release_bug_always_random
        );
        let e = RunConfig::load_builtin(EnvId::Platform, Algo::Pdqn, 0, &["profile=papr".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("\"papr\"") && e.contains("paper, paper-ddpg-tau, release"),
            "{e}"
        );
        std::fs::remove_dir_all(&bare).unwrap();
    }

    /// `dpg-actor` is the CODE with one switch, HyAR-TD3's actor step, and `twin-critic-dpg`
    /// the `twin-critic` profile with the same switch for HyAR-DDPG: on Table 2's eight envs, and no other
    /// algorithm's run changes.
    #[test]
    fn the_dpg_profiles_change_only_the_latent_actor_step() {
        let profiles: [(&str, Algo, &[&str]); 3] = [
            ("dpg-actor", Algo::HyarTd3, &["td3.actor_update"]),
            (
                "twin-critic-dpg",
                Algo::HyarDdpg,
                &["ddpg.actor_update", "ddpg.twin_critic"],
            ),
            (
                "twin-critic-dpg-delay",
                Algo::HyarDdpg,
                &["ddpg.actor_update", "ddpg.policy_freq", "ddpg.twin_critic"],
            ),
        ];
        for env in EnvId::TABLE2 {
            for (profile, changed, keys) in profiles {
                let set = [format!("profile={profile}")];
                for algo in Algo::ALL {
                    let code = RunConfig::load_builtin(env, algo, 0, &[]).unwrap();
                    let cfg = RunConfig::load_builtin(env, algo, 0, &set).unwrap();
                    let want: &[&str] = if algo == changed { keys } else { &[] };
                    assert_eq!(code.differences(&cfg), want, "{profile} {env} {algo}");
                }
            }
            let dpg = crate::agents::ActorUpdate::Dpg;
            let td3 = RunConfig::load_builtin(env, Algo::HyarTd3, 0, &["profile=dpg-actor".into()]).unwrap();
            assert_eq!(td3.td3.actor_update, dpg, "{env}");
            let load = |p: &str| RunConfig::load_builtin(env, Algo::HyarDdpg, 0, &[format!("profile={p}")]).unwrap();
            let (twin, twin_dpg) = (load("twin-critic"), load("twin-critic-dpg"));
            assert_eq!(twin.differences(&twin_dpg), ["ddpg.actor_update"], "{env}");
            assert_eq!(twin_dpg.ddpg.actor_update, dpg, "{env}");
            let delay = load("twin-critic-dpg-delay");
            assert_eq!(twin_dpg.differences(&delay), ["ddpg.policy_freq"], "{env}");
            assert_eq!(delay.ddpg.as_twin_td3().policy_freq, 2, "{env}");
        }
    }

    /// A new config section must be registered (and so named in some algorithm's `reads`),
    /// or the identity check would never see it.
    #[test]
    fn every_config_section_is_a_registered_section() {
        let t = toml::Table::try_from(RunConfig::placeholder()).unwrap();
        let mut got: Vec<&str> = t
            .iter()
            .filter(|(k, v)| v.is_table() && k.as_str() != "env_options")
            .map(|(k, _)| k.as_str())
            .collect();
        let mut want: Vec<&str> = Section::ALL.iter().map(|s| s.key()).collect();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want);
        for s in Section::ALL {
            assert!(
                Algo::ALL.iter().any(|a| a.reads().contains(&s)),
                "{s:?} is read by no algorithm"
            );
        }
    }
}
