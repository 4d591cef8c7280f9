//! The surface every algorithm exposes to the one training loop (`experiment::run`):
//! act -> observe -> update, with hooks at episode boundaries and an optional warm-up.

use crate::error::Result;

/// One env step as the agent sees it. `x` holds the executed parameters of action `k`.
#[derive(Clone, Copy, Debug)]
pub struct Experience<'a> {
    /// The observation the action was chosen on.
    pub s: &'a [f64],
    /// The executed discrete action.
    pub k: usize,
    /// Its executed parameters (P_k values in [-1, 1]).
    pub x: &'a [f64],
    /// The env's reward.
    pub r: f64,
    /// The next observation.
    pub s_next: &'a [f64],
    /// No bootstrapping through s' (terminal, or a truncation the CODE treats as terminal).
    pub terminal: bool,
    /// The episode ended here (terminal or truncated).
    pub done: bool,
}

/// What every algorithm implements for the one training loop (`experiment::run`).
pub trait HybridAgent {
    /// The hybrid action for an observation; `explore` adds the training-time noise (and lets
    /// the next `observe` store what the agent needs about this action).
    fn act(&mut self, obs: &[f64], explore: bool) -> Result<(usize, &[f64])>;
    /// Store a transition of the last explored action.
    fn observe(&mut self, e: &Experience) -> Result<()>;
    /// Called after every env step with the RL step count; may train.
    fn update(&mut self, total_steps: u64) -> Result<Option<TrainStats>>;
    /// Called at every episode start, before the first step.
    fn episode_start(&mut self, _total_steps: u64) -> Result<Option<TrainStats>> {
        Ok(None)
    }
    /// Called after every training episode (with the count of finished episodes); returns a
    /// representation loss if one was trained.
    fn episode_end(&mut self, _episodes: u64) -> Result<Option<f64>> {
        Ok(None)
    }
    /// Random-policy warm-up episodes the agent wants before RL (HyAR's embedding data).
    fn warmup_episodes(&self) -> u64 {
        0
    }
    /// Store a transition of the random warm-up (HyAR: into its embedding buffer only).
    fn observe_warmup(&mut self, _e: &Experience) -> Result<()> {
        Ok(())
    }
    /// After the warm-up: HyAR pre-trains its representation here.
    fn finish_warmup(&mut self, _progress: &mut dyn FnMut(&str, u64, u64)) -> Result<()> {
        Ok(())
    }
    /// Rebuild what checkpoints do not store (gradient buffers, caches).
    fn restore(&mut self);
    /// How evaluation episodes choose actions, for final.json's description.
    fn eval_policy(&self) -> &'static str {
        "greedy"
    }
}

/// Losses of one training call, as every agent's `update` reports them (the training loop
/// averages them per episode into progress.csv).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrainStats {
    /// The critic's (or Q network's) loss.
    pub critic_loss: f64,
    /// -mean Q1(s, actor(s)) when the actor stepped.
    pub actor_loss: Option<f64>,
    /// HyAR's RSC: latents of the batch whose discrete part was relabelled.
    pub discrete_relabelled: usize,
    /// HyAR's RSC: latents of the batch whose continuous part was relabelled.
    pub continuous_relabelled: usize,
}
