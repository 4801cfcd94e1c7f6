//! PyO3 bindings: the extension module `uam_gym._core` (feature `python`).
//!
//! Everything the Python package needs and nothing more, by concept:
//! - [`errors`]: the exception classes (a Rust error's [`Category`](crate::error::Category)
//!   picks the class; `.loc` and `.field` carry its location) and the panic guard;
//! - [`conversions`]: Python objects to and from the typed serde structs (read once,
//!   located errors), arrays, the metrics dict;
//! - [`plant`]: `M`, `C xi_dot`, `G` for cross-checks;
//! - [`scenario`]: `Scenario` (validated once, at construction), `run_scenario`;
//! - [`env`]: `AgentConfig`, `AgentEnv`; [`batch`]: `AgentBatch`;
//! - [`reproduce`]: the paper's reproduction (`uam-gym reproduce`);
//! - [`actuation`]: the rotor geometry and the rotor model driven open loop
//!   (`rotor_geometry`, `rotor_open_loop`, for cross-checks);
//! - the constants below: every name and number the Python layer uses comes from here.
//!
//! Robustness: every entry point runs inside [`errors::guard`], which turns a Rust panic into
//! a `RuntimeError`, so no `PanicException` reaches Python; user input is checked before it
//! is used, so a panic would be a bug.

pub mod actuation;
pub mod batch;
pub mod conversions;
pub mod env;
pub mod errors;
pub mod plant;
pub mod reproduce;
pub mod scenario;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::actuation::MAX_ROTORS;
use crate::agent::{
    ActionMode, AgentConfig, ACT_FLAGS, ACT_INFO_LAYOUT, ACT_INFO_LEN,
    DEFAULT_ACTION_HISTORY_ACTUATED, DEFAULT_AUTHORITY, DEFAULT_GAIN_RANGE, DIRECT_FORCE_BOX,
    D_HAT_SCALE, EPS1_SCALE, EPS2_SCALE, ERR_CLIP, HARDWARE_REWARD, INFO_KEYS, INFO_ROWS,
    LEGACY_REWARD, LEVEL_AUTHORITY, MAX_ACTION_HISTORY, OBS_ACTUATION_LEN, OBS_ATTITUDE_LEN,
    OBS_CLIP, OBS_DIM, OBS_LAYOUT, PRIV_LAYOUT, PRIV_LEN,
};
use crate::controller::{ControllerConfig, Law, PostTa};
use crate::estimator::{EstimatorKind, DEFAULT_GAMMA, PAPER_GAMMA};
use crate::scenario::Scenario;
use crate::types::{NDOF, STATE_NAMES};

/// The names and numbers the Python layer reads instead of repeating them.
fn constants(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("OBS_DIM", OBS_DIM)?;
    let layout = PyDict::new(py);
    for (name, start, stop) in OBS_LAYOUT {
        layout.set_item(name, (start, stop))?;
    }
    m.add("OBS_LAYOUT", layout)?;
    m.add("INFO_ROWS", INFO_ROWS)?;
    m.add("INFO_KEYS", INFO_KEYS.to_vec())?;
    m.add("NDOF", NDOF)?;
    m.add("MAX_ROTORS", MAX_ROTORS)?;
    m.add("ACT_INFO_LEN", ACT_INFO_LEN)?;
    m.add("ACT_FLAGS", ACT_FLAGS)?;
    let act_layout = PyDict::new(py);
    for (name, start, stop) in ACT_INFO_LAYOUT {
        act_layout.set_item(name, (start, stop))?;
    }
    m.add("ACT_INFO_LAYOUT", act_layout)?;
    m.add("STATE_NAMES", STATE_NAMES.to_vec())?;
    m.add("EPS1_SCALE", EPS1_SCALE)?;
    m.add("EPS2_SCALE", EPS2_SCALE)?;
    m.add("D_HAT_SCALE", D_HAT_SCALE)?;
    m.add("OBS_CLIP", OBS_CLIP)?;
    m.add("ERR_CLIP", ERR_CLIP)?;
    m.add("ACTION_MODES", ["residual", "gains", "direct"].to_vec())?;
    // The modes whose dimension is fixed (the direct one's is the scenario's rotors + 2).
    m.add("ACTION_DIMS", {
        let d = PyDict::new(py);
        for (name, mode) in [
            ("residual", ActionMode::Residual),
            ("gains", ActionMode::Gains),
        ] {
            d.set_item(name, mode.fixed_act_dim())?;
        }
        d
    })?;
    m.add("DEFAULT_AUTHORITY", DEFAULT_AUTHORITY.to_vec())?;
    let level_authority = PyDict::new(py);
    for (name, a) in LEVEL_AUTHORITY {
        level_authority.set_item(name, a.to_vec())?;
    }
    m.add("LEVEL_AUTHORITY", level_authority)?;
    m.add("DIRECT_FORCE_BOX", DIRECT_FORCE_BOX.to_vec())?;
    m.add("OBS_ACTUATION_LEN", OBS_ACTUATION_LEN)?;
    m.add("OBS_ATTITUDE_LEN", OBS_ATTITUDE_LEN)?;
    m.add("MAX_ACTION_HISTORY", MAX_ACTION_HISTORY)?;
    m.add(
        "DEFAULT_ACTION_HISTORY_ACTUATED",
        DEFAULT_ACTION_HISTORY_ACTUATED,
    )?;
    let priv_layout = PyDict::new(py);
    for (name, start, stop) in PRIV_LAYOUT {
        priv_layout.set_item(name, (start, stop))?;
    }
    m.add("PRIV_LAYOUT", priv_layout)?;
    m.add("PRIV_LEN", PRIV_LEN)?;
    m.add(
        "LEGACY_REWARD_WEIGHTS",
        conversions::write(py, &LEGACY_REWARD.as_weights())?,
    )?;
    m.add(
        "HARDWARE_REWARD_WEIGHTS",
        conversions::write(py, &HARDWARE_REWARD.as_weights())?,
    )?;
    m.add(
        "DEFAULT_GAIN_RANGE",
        DEFAULT_GAIN_RANGE.map(|r| r.to_vec()).to_vec(),
    )?;
    // The ideal levels' reward (the hardware levels': HARDWARE_REWARD_WEIGHTS).
    m.add(
        "DEFAULT_REWARD_WEIGHTS",
        conversions::write(py, &LEGACY_REWARD.as_weights())?,
    )?;
    m.add(
        "DEFAULT_AGENT_CONFIG",
        conversions::write(py, &AgentConfig::default())?,
    )?;
    let episode = Scenario::paper().sim.n_steps() as f64 * Scenario::paper().sim.dt
        / AgentConfig::default().agent_period;
    // Agent steps of an episode of either preset at the default period (both run 40 s).
    m.add("EPISODE_STEPS", episode.round() as u64)?;
    m.add(
        "ESTIMATORS",
        EstimatorKind::ALL.map(|k| k.as_str()).to_vec(),
    )?;
    m.add("POST_TA", PostTa::ALL.map(|p| p.as_str()).to_vec())?;
    m.add("LAWS", Law::ALL.map(|l| l.as_str()).to_vec())?;
    // The other laws' default gains, as their scenario tables (a default table is left out
    // when a scenario is written, so `default_scenario` does not show them; the paper's are
    // PAPER_GAINS).
    let gains = PyDict::new(py);
    let cfg = ControllerConfig::default();
    gains.set_item("pd", conversions::write(py, &cfg.pd)?)?;
    gains.set_item("geometric", conversions::write(py, &cfg.geometric)?)?;
    gains.set_item("mpc", conversions::write(py, &cfg.mpc)?)?;
    m.add("DEFAULT_LAW_GAINS", gains)?;
    m.add(
        "DISTURBANCE_FAMILIES",
        [
            "paper",
            "multisine",
            "gusts",
            "noise",
            "mismatch",
            "payload",
        ]
        .to_vec(),
    )?;
    m.add(
        "PAPER_GAINS",
        conversions::write(py, &ControllerConfig::default())?,
    )?;
    m.add("PAPER_GAMMA", PAPER_GAMMA.to_vec())?;
    m.add("DEFAULT_GAMMA", DEFAULT_GAMMA.to_vec())?;
    Ok(())
}

/// The extension module. Each submodule registers its own classes and functions; a new one
/// (e.g. `python/reproduce.rs`) adds one `register` line here.
#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    plant::register(m)?;
    scenario::register(m)?;
    env::register(m)?;
    batch::register(m)?;
    actuation::register(m)?;
    reproduce::register(m)?;
    constants(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
