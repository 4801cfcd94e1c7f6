//! The agent's view of a simulation, as the Gymnasium environments of `uam_gym` present it:
//! actions mapped to controller [`Overrides`], the observation, the reward and the episode
//! end. Pure Rust (no Python) so that the single environment, the vector environment and the
//! SB3 adapter share one implementation, and so that [`AgentBatch`] can step N environments
//! in parallel without the interpreter.
//!
//! # Actions
//! Every action component lives in `[-1, 1]`; values outside are clipped, non-finite values
//! are an error.
//! - [`ActionMode::Residual`] (8 components): a generalised force added to E16,
//!   `residual_i = authority_i a_i` (N on x, y, z; N m on the other channels). The zero
//!   action is the paper's controller.
//! - [`ActionMode::Gains`] (3 components): factors on `rho_1`, `rho_2` and the `Gamma`
//!   scale, `hi^a` for `a >= 0` and `lo^(-a)` below, with `[lo, hi] = gain_range[k]` (see
//!   [`AgentConfig::gain_range`] for the measured default box). The zero action gives the
//!   scenario's nominal gains exactly.
//!
//! # Observation ([`OBS_DIM`] = 36 `f32`, each in `[-OBS_CLIP, OBS_CLIP]`)
//! | index | feature |
//! |---|---|
//! | 0–7 | `symlog(eps1 / EPS1_SCALE)`, true errors at the end of the step |
//! | 8–15 | `symlog(eps2 / EPS2_SCALE)` |
//! | 16–23 | `symlog(d_hat / D_HAT_SCALE)`, the estimate of the last control update |
//! | 24 | time to go `clip((t_a - t) / (t_a - t_0), 0, 1)` |
//! | 25 | episode progress `clip(t / T, 0, 1)` |
//! | 26–35 | `sin, cos` of the reference phases: x, y, q1, q2, yaw |
//!
//! `symlog(x) = sign(x) ln(1 + |x|)`, then clipped to `OBS_CLIP`; NaN maps to 0, so the
//! observation is always finite.
//!
//! # Reward
//! `r = -(w_eps1 |eps1|^2 + w_eps2 |eps2|^2 + w_action |a|^2) - w_termination [terminated]`,
//! with the SI errors at the end of the step clipped to `ERR_CLIP` = 10 per component (so the
//! reward is finite even on a diverged run) and `a` the clipped action.
//!
//! The module has two parts: [`env`] (one environment: configuration, action maps,
//! observation, reward) and [`batch`] (N environments stepped in parallel, with Gymnasium's
//! and SB3's autoreset), which knows nothing about the environment's logic.

pub mod authority;
pub mod batch;
pub mod env;

pub use authority::{law_gap, LawGap};
pub use batch::{
    ActuationOut, AgentBatch, Autoreset, BatchBuffers, BatchOut, BufferSpec, EpisodeEnd, Lent,
    BATCH_OUTPUTS, OBS_BUFFERS,
};
pub use env::*;
