//! N independent simulations stepped in parallel (rayon). Each simulation owns all of its
//! state and draws no shared randomness, so a batch is bit-identical to stepping each
//! member alone, on any thread count.

use rayon::prelude::*;

use crate::controller::Overrides;
use crate::error::ConfigError;
use crate::scenario::Scenario;
use crate::sim::Sim;

/// A batch of simulations of one scenario.
#[derive(Debug, Clone)]
pub struct Batch {
    sims: Vec<Sim>,
}

impl Batch {
    /// `seeds.len()` simulations of `scenario`, member `k` with episode seed `seeds[k]`.
    pub fn new(scenario: &Scenario, seeds: &[u64]) -> Result<Self, ConfigError> {
        if seeds.is_empty() {
            return Err(ConfigError::invalid(
                "num_envs",
                "a batch needs at least one simulation: allowed >= 1",
            ));
        }
        let first = Sim::with_seed(scenario, seeds[0])?;
        let mut sims = Vec::with_capacity(seeds.len());
        for &s in &seeds[1..] {
            let mut sim = first.clone();
            sim.reset(s);
            sims.push(sim);
        }
        sims.insert(0, first);
        Ok(Batch { sims })
    }

    /// Number of simulations.
    pub fn len(&self) -> usize {
        self.sims.len()
    }

    /// Always false: a batch has at least one member.
    pub fn is_empty(&self) -> bool {
        self.sims.is_empty()
    }

    /// The members.
    pub fn sims(&self) -> &[Sim] {
        &self.sims
    }

    /// The members, mutably (to reset one).
    pub fn sims_mut(&mut self) -> &mut [Sim] {
        &mut self.sims
    }

    /// Advances every member by up to `n` physics steps, member `k` with `overrides[k]`, in
    /// parallel. Every override is validated before anything moves.
    pub fn step(&mut self, n: u64, overrides: &[Overrides]) -> Result<(), ConfigError> {
        if overrides.len() != self.sims.len() {
            return Err(ConfigError::invalid(
                "overrides",
                format!(
                    "got {} overrides for {} simulations: allowed exactly one per simulation",
                    overrides.len(),
                    self.sims.len()
                ),
            ));
        }
        for o in overrides {
            o.validate()?;
        }
        self.sims
            .par_iter_mut()
            .zip(overrides.par_iter())
            .try_for_each(|(sim, ov)| sim.step(n, ov).map(|_| ()))
    }

    /// As [`Batch::step`], then calls `f(k, sim)` on every member, in parallel: the place to
    /// write observations into caller-owned buffers without a second pass.
    pub fn step_then<F>(&mut self, n: u64, overrides: &[Overrides], f: F) -> Result<(), ConfigError>
    where
        F: Fn(usize, &mut Sim) + Sync,
    {
        self.step(n, overrides)?;
        self.sims
            .par_iter_mut()
            .enumerate()
            .for_each(|(k, s)| f(k, s));
        Ok(())
    }
}
