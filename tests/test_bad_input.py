"""Bad input raises a ValueError subclass that names the problem; nothing reaches Python as
a PanicException, whatever the input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from _uam import ENV_IDS

import uam_gym
from uam_gym import ConfigError, _core
from uam_gym.sb3 import UAMSB3VecEnv

RES, GAINS, DIRECT = ENV_IDS
NAN, INF = math.nan, math.inf


@pytest.mark.parametrize(
    ("env_id", "kwargs", "message"),
    [
        (RES, {"foo": 1}, "foo: unknown keyword: allowed 'scenario', 'controller', 'estimator'"),
        (RES, {"gain_range": [2, 2, 2]}, "gain_range: unknown keyword"),
        (GAINS, {"authority": [1] * 8}, "authority: unknown keyword"),
        (RES, {"scenario": "windy"}, "scenario: got 'windy': allowed 'paper', 'randomized'"),
        (RES, {"scenario": 3}, "scenario: got int: allowed 'paper', 'randomized', 'delayed', "
         "'limited', 'actuated', 'realistic', 'underactuated', 'hard' or a scenario"),
        (RES, {"estimator": "kfr"}, "estimator.kind: unknown variant `kfr`, expected one"),
        (RES, {"post_ta": "later"}, "controller.post_ta: unknown variant `later`"),
        (RES, {"agent_period": -0.01}, "agent_period = -0.01 is out of range: allowed (0, inf)"),
        (RES, {"agent_period": 0.0105}, "agent_period: 0.0105 s is not an integer multiple"),
        (RES, {"agent_period": 1e-4}, "agent_period = 0.0001 is out of range: allowed [sim.dt"),
        (RES, {"agent_period": "fast"}, "agent_period: got str: allowed a number"),
        (RES, {"agent_period": NAN}, "agent_period = NaN is not finite"),
        (RES, {"reward_weights": {"eps3": 1}}, "reward_weights.eps3: unknown field `eps3`"),
        (RES, {"reward_weights": {"eps1": -1}}, "reward_weights.eps1 = -1 is out of range"),
        (RES, {"reward_weights": {"action": INF}}, "reward_weights.action = inf is not finite"),
        (RES, {"reward_weights": [1, 2]}, "reward_weights: unexpected type: 'list'"),
        (RES, {"authority": [1, 2]}, "authority: expected sequence of length 8, got 2"),
        (RES, {"authority": [1, 1, 1, 0, 1, 1, 1, 1]}, "authority[3] = 0 is out of range"),
        (RES, {"authority": ["a"] * 8}, "authority[0]: got str: allowed a number"),
        (
            GAINS,
            {"gain_range": [[0.5, 3], [1.5, 3], [0.1, 3]]},
            "gain_range[1, 0] = 1.5 is out of range: allowed (0, 1]",
        ),
        (GAINS, {"gain_range": [3, 3, 10]}, "gain_range[0]: unexpected type"),
        (GAINS, {"gain_range": [[1, 1], [1, NAN], [1, 1]]}, "gain_range[1, 1] = NaN is not finite"),
        (RES, {"disturbance": "strong"}, "disturbance: unexpected type: 'str'"),
        (RES, {"disturbance": {"wind": {}}}, "disturbance.wind: unknown field `wind`"),
        (RES, {"disturbance": {"gusts": {"rate": 1}}}, "disturbance.gusts.rate: unknown field"),
        (
            RES,
            {"disturbance": {"gusts": {"rate_hz": -1}}},
            "disturbance.gusts.rate_hz = -1 is out of range: allowed [0,",
        ),
        (
            RES,
            {"disturbance": {"noise": {"std": [NAN] * 8}}},
            "disturbance.noise.std[0] = NaN is not finite: allowed a finite number",
        ),
        (
            RES,
            {"disturbance": {"noise": {"std": [0.1] * 3}}},
            "disturbance.noise.std: expected sequence of length 8, got 3",
        ),
        (
            RES,
            {"disturbance": {"multisine": {"amplitude": [[0, 1]] * 3}}},
            "disturbance.multisine.amplitude: expected sequence of length 8, got 3",
        ),
        (
            RES,
            {"disturbance": {"multisine": {"n_components": 2.5}}},
            "disturbance.multisine.n_components: got float: allowed an integer",
        ),
        (RES, {"disturbance": {"paper": "yes"}}, "disturbance.paper: invalid type: string"),
        (RES, {"scenario": {"sim": {"dt": -1}}}, "sim.dt = -1 is out of range: allowed (0, inf)"),
        # Python's number conversions take True for 1: only a bool field takes a bool.
        (RES, {"scenario": {"sim": {"dt": True}}}, "sim.dt: got True, a bool: allowed a number"),
        (RES, {"scenario": {"controller": {"rho_1": True}}}, "controller.rho_1: got True, a bool"),
        (RES, {"scenario": {"sim": {"control_divisor": True}}}, "sim.control_divisor: got True"),
        (RES, {"authority": [1, 1, 1, False, 1, 1, 1, 1]}, "authority[3]: got False, a bool"),
        (
            RES,
            {"disturbance": {"noise": {"std": [0.1] * 7 + [True]}}},
            "disturbance.noise.std[7]: got True",
        ),
        (RES, {"scenario": {"controller": {"t_a": "x"}}}, "controller.t_a: got str: allowed a"),
        (RES, {"scenario": {"simulation": {}}}, "simulation: unknown field `simulation`"),
        (RES, {"scenario": {"seed": -1}}, "seed: got -1: allowed an integer in [0, 2^64"),
        (RES, {"render_mode": "ansi"}, "render_mode: got 'ansi': allowed None, 'rgb_array'"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode:UserWarning")
def test_bad_keywords_raise_config_error_naming_the_field(env_id, kwargs, message):
    with pytest.raises(ConfigError) as err:
        gym.make(env_id, **kwargs)
    assert isinstance(err.value, ValueError)
    assert str(err.value).startswith(message), str(err.value)
    field = message.split(" = ")[0].split(": ")[0]
    assert err.value.field == field
    # The location as data: the text form parses back to the tuple.
    assert all(isinstance(p, str | int) for p in err.value.loc)


def test_a_bool_field_still_takes_a_bool():
    env = gym.make(RES, disturbance={"paper": False}, scenario={"sim": {"duration": 1.0}})
    env.reset(seed=0)
    assert env.unwrapped.scenario()["disturbance"]["paper"] is False


def test_bad_reset_options_raise_config_error():
    env = gym.make(RES)
    with pytest.raises(ConfigError, match=r"^scenario: got 'windy'"):
        env.reset(seed=0, options={"scenario": "windy"})
    with pytest.raises(ConfigError, match=r"^seed: unknown keyword: allowed 'scenario'"):
        env.reset(options={"seed": 3})


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.full(8, NAN, np.float32), r"^action\[0\] = NaN is not finite"),
        (np.array([0, 0, 0, INF, 0, 0, 0, 0]), r"^action\[3\] = inf is not finite"),
        (np.zeros(3, np.float32), r"^action: has shape \(3,\): allowed \(8,\)"),
        (np.zeros((1, 8), np.float32), r"^action: has shape \(1, 8\): allowed \(8,\)"),
        (0.5, r"^action: has shape \(\): allowed \(8,\)"),
        (np.array(["a"] * 8), r"^action: has dtype <U1: allowed real numbers"),
        (np.zeros(8, complex), r"^action: has dtype complex128: allowed real numbers"),
        (np.zeros(8, bool), r"^action: has dtype bool: allowed real numbers"),
        ([None] * 8, r"^action: has dtype object: allowed real numbers"),
        ([[1.0], [1.0, 2.0]], r"^action: is not an array of real numbers"),
        ("forward", r"^action: has dtype <U7"),
    ],
)
def test_bad_actions_raise_value_error(action, message):
    env = gym.make(RES).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    # Nothing moved: the next valid step is the episode's first.
    env.step(np.zeros(8, np.float32))
    assert env.t == pytest.approx(0.01)


def test_real_actions_of_any_float_or_int_dtype_are_accepted():
    env = gym.make(GAINS).unwrapped
    env.reset(seed=0)
    for a in (np.zeros(3, np.float16), np.zeros(3, np.int64), [0, 0, 0], (0.1, 0.2, 0.3)):
        env.step(a)


def test_bad_vector_actions_and_sizes():
    venv = gym.make_vec(RES, 3, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"^actions: has shape \(3, 3\): allowed \(3, 8\)"):
        venv.step(np.zeros((3, 3), np.float32))
    a = np.zeros((3, 8), np.float32)
    a[1, 2] = NAN
    with pytest.raises(ValueError, match=r"^actions\[1, 2\] = NaN is not finite"):
        venv.step(a)
    with pytest.raises(ConfigError, match=r"^num_envs: a batch needs at least one"):
        gym.make_vec(RES, 0, vectorization_mode="vector_entry_point")
    with pytest.raises(ConfigError, match=r"^num_envs: got '2'"):
        uam_gym.UAMResidualVectorEnv(num_envs="2")
    with pytest.raises(ConfigError, match=r"^foo: unknown keyword"):
        gym.make_vec(RES, 2, vectorization_mode="vector_entry_point", foo=3)
    with pytest.raises(ConfigError, match=r"^env_id: got 'CartPole-v1'"):
        UAMSB3VecEnv("CartPole-v1", 2)
    sb3 = UAMSB3VecEnv(GAINS, 2, seed=0)
    sb3.reset()
    with pytest.raises(ValueError, match=r"^actions: has shape \(2, 8\): allowed \(2, 3\)"):
        sb3.step(np.zeros((2, 8), np.float32))


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: uam_gym.plant.mass_matrix(np.zeros(7)), ValueError, r"^xi: has shape \(7,\)"),
        (
            lambda: uam_gym.plant.coriolis(np.zeros(8), [NAN] * 8),
            ValueError,
            r"^xi_dot\[0\] = NaN is not finite",
        ),
        (
            lambda: uam_gym.plant.forward_dynamics(np.zeros(8), np.zeros(8), np.zeros(9)),
            ValueError,
            r"^f: has shape \(9,\)",
        ),
        (
            lambda: uam_gym.plant.gravity(np.zeros(8), {"m_u": -1}),
            ConfigError,
            r"^params\.m_u = -1 is out of range: allowed \(0, inf\)",
        ),
        (
            lambda: uam_gym.plant.gravity(np.zeros(8), {"mass": 1}),
            ConfigError,
            r"^params\.mass: unknown field `mass`, expected one of `m_u`, `i_b`",
        ),
        (
            lambda: uam_gym.plant.energy(np.zeros(8), np.zeros(8), {"i_b": [1, 2]}),
            ConfigError,
            r"^params\.i_b: expected sequence of length 3, got 2",
        ),
        (
            lambda: uam_gym.plant.mass_matrix(np.zeros(8), {"m_u": "heavy"}),
            ConfigError,
            r"^params\.m_u: got str: allowed a number",
        ),
        (
            lambda: _core.mass_matrix(np.zeros(8), "paper"),
            ConfigError,
            r"^params: got str: allowed a dict",
        ),
        (lambda: _core.default_scenario("windy"), ConfigError, r"^scenario: unknown scenario"),
        (lambda: _core.run_scenario("{"), ConfigError, r"^scenario: got '{': allowed 'paper'"),
        (
            lambda: _core.AgentConfig({"mode": "dance"}),
            ConfigError,
            r"^mode: unknown variant `dance`, expected one of `residual`, `gains`, `direct`",
        ),
    ],
)
def test_bad_core_input_raises_value_errors(call, error, message):
    with pytest.raises(error, match=message) as err:
        call()
    assert isinstance(err.value, ValueError)


HOSTILE = [
    None,
    "",
    "x" * 10_000,
    -1,
    2**70,
    NAN,
    -INF,
    1e308,
    [],
    [[]],
    {},
    {"m_u": 1e-300, "g": 1e300},
    object(),
    np.array([]),
    np.zeros((8, 8)),
    np.full(8, 1e308),
    np.full(8, -1e-320),
    np.arange(8, dtype=np.uint8),
    np.zeros(8, np.float32)[::2],
    np.zeros(16)[::2],
    b"bytes",
    '{"sim": {"dt": 1e-300, "duration": 1e300}}',
]


def _no_panic(call, *args):
    try:
        call(*args)
    except Exception:
        pass  # any ordinary exception is fine; a PanicException is a BaseException


def test_no_public_call_panics_on_hostile_input():
    env = gym.make(RES).unwrapped
    env.reset(seed=0)
    venv = uam_gym.UAMResidualVectorEnv(num_envs=2)
    venv.reset(seed=0)
    core_env = _core.AgentEnv(_core.AgentConfig({"mode": "residual"}), env._settings.scenario)
    calls = [
        *(lambda v, f=f: f(v) for f in (
            uam_gym.plant.mass_matrix, uam_gym.plant.gravity, _core.default_scenario,
            _core.Scenario, _core.AgentConfig, _core.run_scenario, env.step, venv.step,
        )),
        lambda v: uam_gym.plant.mass_matrix(np.zeros(8), v),
        lambda v: uam_gym.plant.coriolis(v, v, v),
        lambda v: uam_gym.plant.forward_dynamics(np.full(8, 1e300), np.zeros(8), v),
        lambda v: _core.AgentConfig({"mode": "residual", "agent_period": v, "authority": v}),
        lambda v: _core.AgentConfig({"mode": v}),
        lambda v: _core.Scenario("paper", v),
        lambda v: _core.Scenario({"initial": {"xi": v}}),
        lambda v: _core.AgentEnv(v, v),
        lambda v: _core.AgentBatch(v, v, v),
        lambda v: _core.AgentBatch(_core.AgentConfig({"mode": "gains"}),
                                   env._settings.scenario, v),
        lambda v: core_env.reset(v),
        lambda v: core_env.reset(0, v),
        lambda v: core_env.reference_path(v),
        lambda v: core_env.step(v),
        lambda v: venv._core.take_end(v),
        lambda v: venv._core.xi(v),
        lambda v: venv._core.step(v, v, v, v, v, v, v, v, v),
        lambda v: venv.reset(seed=v),
        lambda v: env.reset(options={"scenario": v}),
        lambda v: gym.make(RES, scenario=v),
        lambda v: gym.make(RES, disturbance={"gusts": v}),
        lambda v: gym.make(RES, agent_period=v),
        lambda v: gym.make(GAINS, gain_range=v),
        lambda v: UAMSB3VecEnv(RES, v),
    ]  # fmt: skip
    for call in calls:
        for v in HOSTILE:
            _no_panic(call, v)
    # Extreme but valid: a whole episode in one agent step, a huge plant.
    long = gym.make(RES, scenario={"sim": {"duration": 0.05}}, agent_period=0.05)
    long.reset(seed=0)
    assert long.step(np.ones(8, np.float32))[3]
    heavy = {"m_u": 1e12, "i_b": [1e-9, 1e9, 1.0], "l_1": 1e6}
    assert np.all(np.isfinite(uam_gym.plant.mass_matrix(np.full(8, 1e3), heavy)))


def test_a_rust_panic_would_surface_as_runtime_error_not_panic_exception():
    # No input is known to panic the core (that would be a bug); the guard is checked by
    # the type of what crosses the boundary on a misuse path instead.
    env = _core.AgentEnv({"mode": "residual"}, "paper")
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(np.zeros(8))
