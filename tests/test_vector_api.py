"""The Gymnasium and SB3 details users hit: episode length and ``max_episode_steps`` (with
``TimeLimit``, ``TimeAwareObservation``, ``make_vec`` and the SB3 adapter), the vector envs'
``call`` / ``get_attr`` / ``set_attr`` (SB3: ``env_method``, ``env_is_wrapped``, ``indices``)
against ``SyncVectorEnv`` / ``DummyVecEnv``, closed envs, ``num_envs`` checks, SB3's
``make_vec_env`` with ``SubprocVecEnv``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _uam import ENV_IDS, actions, assert_info_equal, short_randomized
from gymnasium.error import ClosedEnvironmentError
from gymnasium.wrappers import TimeAwareObservation, TimeLimit
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import uam_gym
from uam_gym.sb3 import UAMSB3VecEnv

RESIDUAL, GAINS, _DIRECT = ENV_IDS


def episode_length(env, act_dim):
    """Steps until the episode ends, with the last step's outputs."""
    n = 0
    while True:
        n += 1
        obs, _, terminated, truncated, info = env.step(np.zeros(act_dim, np.float32))
        if terminated or truncated:
            return n, obs, terminated, truncated, info


# --- episode length, max_episode_steps ----------------------------------------------------


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"agent_period": 0.05},
        {"scenario": short_randomized(0.1)},
        {"scenario": short_randomized(0.1), "agent_period": 0.003},
    ],
)
def test_spec_max_episode_steps_is_the_scenario_duration_over_the_agent_period(kw):
    sc = kw.get("scenario", uam_gym.default_scenario("randomized"))
    period = kw.get("agent_period", 0.01)
    # ceil(T / period) agent steps (the last one shorter when they do not divide: 0.1 / 0.003).
    expected = int(np.ceil(round(sc["sim"]["duration"] / period, 9)))
    env = gym.make(RESIDUAL, **kw)
    assert env.spec.max_episode_steps == expected
    if sc["sim"]["duration"] <= 0.1:
        env.reset(seed=0)
        n, *_ = episode_length(env, 8)
        assert n == expected


def test_the_default_episode_is_4000_steps_in_the_spec():
    assert gym.make(GAINS).spec.max_episode_steps == 4000  # 40 s / 0.01 s


def test_time_aware_observation_works_and_reaches_one_at_the_end():
    env = TimeAwareObservation(
        gym.make(RESIDUAL, scenario=short_randomized(0.1)), normalize_time=True
    )
    obs, _ = env.reset(seed=0)
    assert obs.shape == (37,) and obs[-1] == 0.0
    for k in range(1, 11):
        obs, _, _, truncated, _ = env.step(np.zeros(8, np.float32))
        assert obs[-1] == pytest.approx(k / 10)
        # The environment's own progress channel agrees with the wrapper's clock.
        assert obs[25] == pytest.approx(k / 10, rel=1e-6)
    assert truncated
    assert TimeAwareObservation(gym.make(RESIDUAL)).max_timesteps == 4000


@pytest.mark.parametrize("n", [7, 25])
def test_make_max_episode_steps_sets_the_episode_length_with_metrics(n):
    # The scenario lasts 10 steps; 7 is shorter, 25 longer: both are honoured by the core.
    env = gym.make(RESIDUAL, scenario=short_randomized(0.1), max_episode_steps=n)
    assert env.spec.max_episode_steps == n
    for _ in range(2):  # and again after a reset
        env.reset(seed=1)
        steps, obs, terminated, truncated, info = episode_length(env, 8)
        assert (steps, terminated, truncated) == (n, False, True)
        assert info["metrics"]["t_end"] == pytest.approx(n * 0.01)
        assert obs[25] == 1.0  # progress t / T with T = n agent periods
    assert env.unwrapped.max_episode_steps == n


def test_a_time_limit_wrapped_by_hand_is_honoured_too():
    env = TimeLimit(uam_gym.UAMResidualEnv(scenario=short_randomized(0.1)), 4)
    env.reset(seed=0)
    steps, _, _, truncated, info = episode_length(env, 8)
    assert (steps, truncated, info["metrics"]["t_end"]) == (4, True, pytest.approx(0.04))
    # Nested limits: the shortest ends the episode.
    env = TimeLimit(gym.make(RESIDUAL, scenario=short_randomized(0.1), max_episode_steps=6), 9)
    env.reset(seed=0)
    assert episode_length(env, 8)[0] == 6
    # Without a TimeLimit around it, reset gives the scenario's own length back.
    env.unwrapped.reset(seed=0)
    assert episode_length(env.unwrapped, 8)[0] == 10


def test_max_episode_steps_applies_to_a_reset_option_scenario():
    env = gym.make(RESIDUAL, max_episode_steps=5)
    env.reset(seed=0, options={"scenario": "paper"})
    assert env.unwrapped.scenario()["name"] == "paper"
    steps, _, _, _, info = episode_length(env, 8)
    assert (steps, info["metrics"]["t_end"]) == (5, pytest.approx(0.05))


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("n", [6, 23])
def test_make_vec_max_episode_steps_equals_sync(env_id, n):
    kw = {"scenario": short_randomized(0.1), "max_episode_steps": n}
    ours = gym.make_vec(env_id, 3, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, 3, vectorization_mode="sync", **kw)
    assert ours.unwrapped.max_episode_steps == n
    o1, i1 = ours.reset(seed=2)
    o2, i2 = sync.reset(seed=2)
    np.testing.assert_array_equal(o1, o2)
    assert_info_equal(i1, i2)
    since = np.zeros(3, int)  # agent steps of each member's episode
    done = np.zeros(3, bool)
    truncations = 0
    for a in actions(env_id, 2 * n + 3, 3, seed=4):
        r1, r2 = ours.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert_info_equal(r1[4], r2[4])
        since = np.where(done, 0, since + 1)  # NEXT_STEP: a done member resets instead
        terminated, truncated = r1[2], r1[3]
        np.testing.assert_array_equal(truncated, (since == n) & ~terminated)
        if truncated.any():
            assert r1[4]["_metrics"][truncated].all()
        truncations += truncated.sum()
        done = terminated | truncated
    assert truncations >= 2


@pytest.mark.parametrize("n", [6, 23])
def test_sb3_adapter_max_episode_steps_equals_dummy_vec_env_of_gym_make(n):
    kw = {"scenario": short_randomized(0.1)}
    ours = UAMSB3VecEnv(RESIDUAL, 2, max_episode_steps=n, **kw)
    dummy = DummyVecEnv([lambda: gym.make(RESIDUAL, max_episode_steps=n, **kw)] * 2)
    ours.seed(5)
    dummy.seed(5)
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    dones = []
    for a in actions(RESIDUAL, 2 * n + 1, 2, seed=6):
        o1, r1, d1, infos1 = ours.step(a)
        o2, r2, d2, infos2 = dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for x, y in zip(infos1, infos2, strict=True):
            assert_info_equal(x, y)
        dones.append(d1.all())
    assert np.flatnonzero(dones).tolist() == [n - 1, 2 * n - 1]
    assert ours.get_attr("max_episode_steps") == [n, n]


def test_async_vector_env_honours_max_episode_steps_like_sync():
    kw = {"scenario": short_randomized(0.1), "max_episode_steps": 4}
    sync = gym.make_vec(RESIDUAL, 2, vectorization_mode="sync", **kw)
    asyn = gym.make_vec(RESIDUAL, 2, vectorization_mode="async", **kw)
    try:
        np.testing.assert_array_equal(sync.reset(seed=1)[0], asyn.reset(seed=1)[0])
        for a in actions(RESIDUAL, 6, 2):
            x, y = sync.step(a), asyn.step(a)
            for p, q in zip(x[:4], y[:4], strict=True):
                np.testing.assert_array_equal(p, q)
        assert x[3].tolist() == [False, False]  # truncated at step 4, reset at 5, 1 step in
    finally:
        asyn.close()


def test_a_pickled_env_keeps_its_episode_length():
    import pickle

    env = gym.make(RESIDUAL, scenario=short_randomized(0.1), max_episode_steps=15)
    env.reset(seed=2)
    for _ in range(12):
        env.step(np.zeros(8, np.float32))
    copy = pickle.loads(pickle.dumps(env))
    for e in (env, copy):
        steps, _, _, truncated, info = episode_length(e, 8)
        assert (steps, truncated, info["metrics"]["t_end"]) == (3, True, pytest.approx(0.15))


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "10"])
def test_bad_max_episode_steps_names_the_keyword(bad):
    with pytest.raises(uam_gym.ConfigError, match=r"^max_episode_steps"):
        gym.make_vec(RESIDUAL, 2, vectorization_mode="vector_entry_point", max_episode_steps=bad)
    with pytest.raises(uam_gym.ConfigError, match=r"^max_episode_steps"):
        UAMSB3VecEnv(RESIDUAL, 2, max_episode_steps=bad)


def test_max_episode_steps_minus_one_keeps_the_scenario_length():
    # gym.make reads -1 as "no TimeLimit"; the vector envs read it the same way.
    kw = {"scenario": short_randomized(0.1), "max_episode_steps": -1}
    venv = gym.make_vec(RESIDUAL, 2, vectorization_mode="vector_entry_point", **kw)
    assert venv.unwrapped.max_episode_steps == 10
    assert gym.make(RESIDUAL, **kw).spec.max_episode_steps == 10


# --- call / get_attr / set_attr ------------------------------------------------------------


def pair(n=3):
    kw = {"scenario": short_randomized(0.1)}
    ours = gym.make_vec(RESIDUAL, n, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(RESIDUAL, n, vectorization_mode="sync", **kw)
    return ours, sync


def states(gens):
    return [g.bit_generator.state for g in gens]


def test_vector_get_attr_and_call_equal_sync_vector_env():
    ours, sync = pair()
    ours.reset(seed=8)
    sync.reset(seed=8)
    for name in ("episode_seed", "agent_period", "max_episode_steps", "render_mode"):
        assert ours.get_attr(name) == sync.get_attr(name), name
        assert ours.call(name) == sync.call(name), name
    assert isinstance(ours.get_attr("episode_seed"), tuple)
    assert ours.get_attr("action_space") == sync.get_attr("action_space")
    assert ours.get_attr("observation_space") == sync.get_attr("observation_space")
    assert states(ours.get_attr("np_random")) == states(sync.get_attr("np_random"))
    with pytest.raises(AttributeError, match="allowed"):
        ours.get_attr("no_such_attribute")


def test_vector_call_of_member_methods_equals_sync_vector_env():
    ours, sync = pair()
    ours.reset(seed=3, options={"scenario": "paper"})
    sync.reset(seed=3, options={"scenario": "paper"})
    for a in actions(RESIDUAL, 4, 3, seed=1):
        ours.step(a)
        sync.step(a)
    assert ours.get_attr("t") == sync.get_attr("t") == (pytest.approx(0.04),) * 3
    for (xi1, xid1), (xi2, xid2) in zip(ours.call("state"), sync.call("state"), strict=True):
        np.testing.assert_array_equal(xi1, xi2)
        np.testing.assert_array_equal(xid1, xid2)
    assert ours.call("body_params") == sync.call("body_params")
    assert ours.call("scenario") == sync.call("scenario")
    assert ours.call("scenario")[0]["name"] == "paper"


def test_vector_set_attr_np_random_equals_sync_vector_env():
    ours, sync = pair()
    for v in (ours, sync):
        v.reset(seed=0)
        v.set_attr("np_random", [np.random.default_rng(100 + k) for k in range(3)])
    o1, _ = ours.reset()
    o2, _ = sync.reset()
    np.testing.assert_array_equal(o1, o2)
    assert ours.get_attr("episode_seed") == sync.get_attr("episode_seed")
    # One value (not a list) goes to every member: here one shared generator.
    for v in (ours, sync):
        v.set_attr("np_random", np.random.default_rng(7))
    np.testing.assert_array_equal(ours.reset()[0], sync.reset()[0])
    with pytest.raises(ValueError, match="length equal to the number of environments"):
        ours.set_attr("np_random", [np.random.default_rng(0)])
    with pytest.raises(AttributeError, match="np_random"):
        ours.set_attr("agent_period", 0.02)


def test_sb3_get_attr_env_method_set_attr_with_indices_equal_dummy_vec_env():
    kw = {"scenario": short_randomized(0.1)}
    ours = UAMSB3VecEnv(RESIDUAL, 3, seed=4, **kw)
    dummy = DummyVecEnv([lambda: gym.make(RESIDUAL, **kw)] * 3)
    dummy.seed(4)
    ours.reset()
    dummy.reset()
    for indices in (None, 1, [0, 2]):
        for name in ("episode_seed", "agent_period", "max_episode_steps", "render_mode"):
            assert ours.get_attr(name, indices) == dummy.get_attr(name, indices), name
            assert ours.env_method(name, indices=indices) == [
                getattr(e, name) for e in dummy.get_attr("unwrapped", indices)
            ]
        assert states(ours.get_attr("np_random", indices)) == states(
            dummy.get_attr("np_random", indices)
        )
    # set_attr puts one value on every member of indices, as DummyVecEnv does.
    for v in (ours, dummy):
        v.set_attr("np_random", np.random.default_rng(55), indices=[1])
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    assert ours.get_attr("episode_seed") == dummy.get_attr("episode_seed")
    for a in actions(RESIDUAL, 3, 3):
        ours.step(a)
        dummy.step(a)
    for (xi1, xid1), (xi2, xid2) in zip(
        ours.env_method("state", indices=[0, 2]),
        dummy.env_method("state", indices=[0, 2]),
        strict=True,
    ):
        np.testing.assert_array_equal(xi1, xi2)
        np.testing.assert_array_equal(xid1, xid2)
    assert ours.env_method("body_params", indices=1) == dummy.env_method("body_params", indices=1)
    assert ours.get_attr("t") == dummy.get_attr("t")
    assert ours.env_is_wrapped(Monitor) == [False] * 3
    assert ours.env_is_wrapped(Monitor, indices=[0, 2]) == [False, False]
    with pytest.raises(AttributeError, match="allowed"):
        ours.env_method("render")


def test_step_and_reset_after_close_raise():
    venv = gym.make_vec(RESIDUAL, 2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    venv.close()
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        venv.step(np.zeros((2, 8), np.float32))
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        venv.reset()
    sb3 = UAMSB3VecEnv(RESIDUAL, 2, seed=0)
    sb3.reset()
    sb3.close()
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        sb3.step(np.zeros((2, 8), np.float32))
    with pytest.raises(ClosedEnvironmentError, match="closed"):
        sb3.reset()


@pytest.mark.parametrize("bad", [-3, 0, 2.5, True, "2", None])
def test_bad_num_envs_is_a_config_error_naming_num_envs(bad):
    with pytest.raises(uam_gym.ConfigError, match=r"^num_envs: .*allowed (an integer )?>= 1"):
        uam_gym.UAMResidualVectorEnv(num_envs=bad)
    with pytest.raises(uam_gym.ConfigError, match=r"^num_envs: .*allowed (an integer )?>= 1"):
        UAMSB3VecEnv(RESIDUAL, num_envs=bad)


def test_bad_num_envs_through_make_vec():
    with pytest.raises(uam_gym.ConfigError, match=r"^num_envs"):
        gym.make_vec(GAINS, num_envs=-3, vectorization_mode="vector_entry_point")


# --- SB3 make_vec_env with SubprocVecEnv -------------------------------------------------


def test_make_vec_env_with_subproc_vec_env_and_the_module_prefixed_id():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # SB3's default start method (forkserver/spawn) starts workers that never imported
    # uam_gym; "uam_gym:<id>" makes gym.make import it (and so register the ids) there.
    kw = {"env_kwargs": {"scenario": short_randomized(0.05)}, "n_envs": 2, "seed": 3}
    sub = make_vec_env(f"uam_gym:{RESIDUAL}", vec_env_cls=SubprocVecEnv, **kw)
    dummy = make_vec_env(RESIDUAL, **kw)
    try:
        np.testing.assert_array_equal(sub.reset(), dummy.reset())
        ended = 0
        for a in actions(RESIDUAL, 8, 2):
            x, y = sub.step(a), dummy.step(a)
            np.testing.assert_array_equal(x[0], y[0])
            np.testing.assert_array_equal(x[1].astype(np.float32), y[1])  # Dummy: float32
            np.testing.assert_array_equal(x[2], y[2])
            ended += sum("episode" in info for info in x[3])  # Monitor's episode stats
        assert ended == 2
    finally:
        sub.close()


def test_episode_end_infos_are_gymnasiums_add_info_member_by_member():
    # The vector env fills the arrays Gymnasium's VectorEnv._add_info made for the first
    # ended member; the result must be _add_info's, member by member: the same keys, dtypes,
    # values and masks, for nested dicts, optional keys and mixed types.
    from uam_gym.envs.vector import _fill_info

    venv = gym.make_vec(RESIDUAL, 5, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(0)
    for _ in range(20):
        members = rng.permutation(5)[: rng.integers(1, 6)]
        extras = []
        for _ in members:
            extra = {"metrics": {"t_end": float(rng.random()), "n": int(rng.integers(9)),
                                 "rmse": {"x": float(rng.random()), "y": float(rng.random())}}}
            if rng.random() < 0.5:
                extra["terminated_reason"] = "error_bound"
            if rng.random() < 0.3:
                extra["metrics"]["extra_key"] = 1.5
            extras.append(extra)
        want: dict = {}
        got: dict = {}
        for k, extra in zip(members, extras, strict=True):
            want = venv._add_info(want, extra, int(k))
            if not _fill_info(got, extra, int(k)):
                got = venv._add_info(got, extra, int(k))
        assert_info_equal(got, want)
        stack = [(got, want)]
        while stack:
            a, b = stack.pop()
            for key in a:
                if isinstance(a[key], dict):
                    stack.append((a[key], b[key]))
                else:
                    assert a[key].dtype == b[key].dtype, key
