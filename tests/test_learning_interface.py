"""The learning interface of issue 18: the observation of the actuation, the privileged
block, the direct environment, the per-level authority and the reward that values survival.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uam_gym
from uam_gym import _core
from uam_gym.evaluation import controllers as ctl
from uam_gym.sb3 import UAMSB3VecEnv

DIRECT = uam_gym.DIRECT_ID
RESIDUAL = uam_gym.RESIDUAL_ID


def short(level: str, duration: float = 0.3) -> dict:
    sc = uam_gym.default_scenario(level)
    sc["sim"]["duration"] = duration
    return sc


def run(env, actions, seed=0):
    obs, info = env.reset(seed=seed)
    out = [(obs, None, False, False, info)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("level", ["paper", "randomized"])
def test_ideal_levels_keep_the_36_entry_observation_and_old_reward(level):
    env = gym.make(RESIDUAL, scenario=level)
    assert env.observation_space.shape == (_core.OBS_DIM,) == (36,)
    i = env.unwrapped.interface()
    assert i["reward_weights"] == _core.LEGACY_REWARD_WEIGHTS
    assert i["authority"] == _core.DEFAULT_AUTHORITY
    assert list(env.unwrapped.obs_layout) == list(_core.OBS_LAYOUT)


def test_actuation_observation_equals_the_cores_rotor_and_servo_state():
    sc = short("realistic", 0.2)
    env = gym.make(RESIDUAL, scenario=sc)
    lay = env.unwrapped.obs_layout
    act = uam_gym.default_scenario("realistic")["actuation"]
    tm = act["thrust_max_n"]
    rng = np.random.default_rng(1)
    obs, info = env.reset(seed=3)
    lo, hi = lay["rotor_thrust"]
    assert not obs[lo:hi].any()  # zero before the first control update
    for _ in range(15):
        obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, 8).astype(np.float32))
        assert env.observation_space.contains(obs)
        n = len(info["rotor_thrust"])
        lo, hi = lay["rotor_thrust"]
        np.testing.assert_allclose(obs[lo:lo + n], info["rotor_thrust"] / tm, rtol=1e-6)
        assert not obs[lo + n:hi].any()
        lo, _ = lay["rotor_command"]
        np.testing.assert_allclose(obs[lo:lo + n], info["rotor_command"] / tm, rtol=1e-6)
        lo, hi = lay["servo_command"]
        assert np.all(np.abs(obs[lo:hi]) <= 1.0)
        assert obs[lay["saturated"][0]] == float(info["saturated"])
        if term or trunc:
            break


def test_action_history_holds_the_last_actions_most_recent_first():
    env = gym.make(RESIDUAL, scenario=short("realistic"), action_history=3)
    lo, hi = env.unwrapped.obs_layout["action_history"]
    assert hi - lo == 3 * 8
    obs, _ = env.reset(seed=0)
    assert not obs[lo:hi].any()
    acts = [np.full(8, v, np.float32) for v in (0.1, -0.2, 0.3, 2.0)]
    for k, a in enumerate(acts):
        obs, *_ = env.step(a)
        want = [np.clip(x, -1, 1) for x in acts[: k + 1][::-1][:3]]
        want += [np.zeros(8)] * (3 - len(want))
        np.testing.assert_array_equal(obs[lo:hi], np.concatenate(want).astype(np.float32))


def test_attitude_matrix_is_the_rotation_of_the_true_attitude():
    env = gym.make(RESIDUAL, scenario="randomized", attitude_matrix=True)
    lo, hi = env.unwrapped.obs_layout["attitude_matrix"]
    assert hi == env.observation_space.shape[0] == 36 + 9
    env.reset(seed=2)
    obs, *_ = env.step(np.zeros(8, np.float32))
    phi, th, psi = env.unwrapped.state()[0][3:6]
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    ry = np.array([[c(th), 0, s(th)], [0, 1, 0], [-s(th), 0, c(th)]])
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    np.testing.assert_allclose(obs[lo:hi], (rz @ ry @ rx).ravel(), atol=1e-6)


def test_observation_additions_leave_the_first_36_entries_unchanged():
    a = gym.make(RESIDUAL, scenario=short("realistic"))
    b = gym.make(RESIDUAL, scenario=short("realistic"), observe_actuation=False,
                 action_history=0)
    assert b.observation_space.shape == (36,)
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    for _ in range(10):
        np.testing.assert_array_equal(oa[:36], ob)
        oa, *_ = a.step(np.full(8, 0.3, np.float32))
        ob, *_ = b.step(np.full(8, 0.3, np.float32))


def test_privileged_block_is_the_true_state_and_disturbance():
    env = gym.make(RESIDUAL, scenario=short("realistic"), privileged=True)
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.zeros(8, np.float32))
    p, lay = info["privileged"], _core.PRIV_LAYOUT
    assert p.shape == (_core.PRIV_LEN,)
    xi, xi_dot = env.unwrapped.state()
    np.testing.assert_array_equal(p[slice(*lay["xi"])], xi)
    np.testing.assert_array_equal(p[slice(*lay["xi_dot"])], xi_dot)
    np.testing.assert_array_equal(p[slice(*lay["d"])], info["d"])
    assert p[lay["t"][0]] == pytest.approx(env.unwrapped.t)
    assert np.all(p[slice(*lay["motor_thrust"])][:6] > 0)
    # not asked for: absent
    plain = gym.make(RESIDUAL, scenario=short("realistic"))
    plain.reset(seed=1)
    assert "privileged" not in plain.step(np.zeros(8, np.float32))[4]


def test_privileged_block_of_the_vector_envs_equals_the_single_envs():
    n, steps = 3, 12
    sc = short("realistic", 0.05)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, n, 8)).astype(np.float32)
    venv = gym.make_vec(RESIDUAL, num_envs=n, vectorization_mode="vector_entry_point",
                        scenario=sc, privileged=True)
    singles = [gym.make(RESIDUAL, scenario=sc, privileged=True) for _ in range(n)]
    obs, info = venv.reset(seed=10)
    for k, e in enumerate(singles):
        o, i = e.reset(seed=10 + k)
        np.testing.assert_array_equal(obs[k], o)
        np.testing.assert_array_equal(info["privileged"][k], i["privileged"])
    for t in range(4):
        obs, _, _, _, info = venv.step(acts[t])
        for k, e in enumerate(singles):
            o, _, _, _, i = e.step(acts[t, k])
            np.testing.assert_array_equal(obs[k], o)
            np.testing.assert_array_equal(info["privileged"][k], i["privileged"])
    sb3 = UAMSB3VecEnv(RESIDUAL, num_envs=n, seed=10, scenario=sc, privileged=True)
    sb3.reset()
    _, _, _, infos = sb3.step(acts[0])
    assert infos[0]["privileged"].shape == (_core.PRIV_LEN,)


@pytest.mark.parametrize("level", ["paper", "realistic", "underactuated"])
def test_direct_env_passes_the_gymnasium_checker(level):
    env = gym.make(DIRECT, scenario=short(level, 0.1))
    check_env(env.unwrapped, skip_render_check=True)
    rotors = {"paper": 0, "realistic": 6, "underactuated": 4}[level]
    assert env.action_space.shape == ((rotors + 2) if rotors else 8,)


def test_direct_env_holds_the_rotor_and_servo_commands_of_the_action():
    sc = short("realistic", 0.1)
    act = sc["actuation"]
    env = gym.make(DIRECT, scenario=sc)
    env.reset(seed=0)
    a = np.array([-1, -0.5, 0, 0.25, 0.5, 1, 0.5, -0.25], np.float32)
    _, _, _, _, info = env.step(a)
    want = (a[:6].astype(np.float64) + 1) / 2 * act["thrust_max_n"]
    np.testing.assert_allclose(info["rotor_command"], want, rtol=1e-7)
    lay = env.unwrapped.obs_layout
    obs, _, _, _, info = env.step(a)  # held: the same commands at the next step
    np.testing.assert_allclose(info["rotor_command"], want, rtol=1e-7)
    lo, hi = lay["servo_command"]
    np.testing.assert_allclose(obs[lo:hi], a[6:8], rtol=1e-6)
    assert not info["saturated"]
    # the motors start at the first command (flying at t = 0), then lag a change of it
    np.testing.assert_allclose(info["rotor_thrust"], want, rtol=1e-9)
    b = -a
    _, _, _, _, info = env.step(np.concatenate([b[:6], a[6:]]))
    new = (b[:6].astype(np.float64) + 1) / 2 * act["thrust_max_n"]
    f = info["rotor_thrust"]
    moved = new != want
    assert np.all((f - want) * (new - want) >= 0) and np.all(np.abs(f - new)[moved] > 1e-3)
    # out-of-box actions are clipped to the limits
    _, _, _, _, info = env.step(np.full(8, 5.0, np.float32))
    np.testing.assert_allclose(info["rotor_command"], act["thrust_max_n"])


def test_direct_env_on_the_ideal_plant_applies_the_boxed_force():
    env = gym.make(DIRECT, scenario=short("paper", 0.1))
    env.reset(seed=0)
    a = np.linspace(-1, 1, 8).astype(np.float32)
    _, _, _, _, info = env.step(a)
    box = np.array(_core.DIRECT_FORCE_BOX)
    np.testing.assert_allclose(info["tau"], box * a.astype(np.float64), rtol=1e-7)
    np.testing.assert_array_equal(info["tau_applied"], info["tau"])


@pytest.mark.parametrize("bad, err", [(np.full(8, np.nan), "action"), (np.zeros(5), "shape")])
def test_direct_env_rejects_bad_actions(bad, err):
    env = gym.make(DIRECT, scenario=short("realistic"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=err):
        env.step(bad)


def test_direct_env_refuses_a_reset_onto_another_rotor_count():
    env = gym.make(DIRECT, scenario=short("realistic"))
    with pytest.raises(uam_gym.ConfigError, match="rotors"):
        env.reset(seed=0, options={"scenario": "underactuated"})


@pytest.mark.parametrize("level", ["realistic", "paper"])
def test_direct_vector_and_sb3_envs_equal_the_single_env_bit_for_bit(level):
    n, steps = 3, 30
    sc = short(level, 0.1)
    env = gym.make(DIRECT, scenario=sc)
    dim = env.action_space.shape[0]
    acts = np.random.default_rng(4).uniform(-1, 1, (steps, n, dim)).astype(np.float32)
    venv = gym.make_vec(DIRECT, num_envs=n, vectorization_mode="vector_entry_point",
                        scenario=sc)
    obs_v, _ = venv.reset(seed=7)
    sb3 = UAMSB3VecEnv(DIRECT, num_envs=n, seed=7, scenario=sc)
    obs_s = sb3.reset()
    np.testing.assert_array_equal(obs_v, obs_s)
    singles = [gym.make(DIRECT, scenario=sc) for _ in range(n)]
    for k, e in enumerate(singles):
        np.testing.assert_array_equal(e.reset(seed=7 + k)[0], obs_v[k])
    for t in range(8):
        obs_v, r_v, *_ = venv.step(acts[t])
        obs_s, r_s, _, _ = sb3.step(acts[t])
        np.testing.assert_array_equal(obs_v, obs_s)
        np.testing.assert_array_equal(r_v.astype(np.float32), r_s)
        for k, e in enumerate(singles):
            o, r, *_ = e.step(acts[t, k])
            np.testing.assert_array_equal(o, obs_v[k])
            assert r == r_v[k]


def test_residual_runs_on_every_law_with_the_level_authority():
    for law in uam_gym._config.LAWS:
        env = gym.make(RESIDUAL, scenario=short("realistic", 0.05), controller=law)
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.full(8, 0.1, np.float32))
    env = gym.make(RESIDUAL, scenario="realistic")
    assert env.unwrapped.interface()["authority"] == _core.LEVEL_AUTHORITY["realistic"]
    old = gym.make(RESIDUAL, scenario="realistic", authority=_core.DEFAULT_AUTHORITY)
    assert old.unwrapped.interface()["authority"] == _core.DEFAULT_AUTHORITY


def test_level_authority_expresses_the_measured_law_gap_on_realistic():
    # The authority must cover the typical gap between the tuned PD and the paper's law in
    # the steady state (scripts/law_gap.py measures it over ten seeds).
    path = uam_gym.baselines.for_level("realistic")["tuned-pd"][0][1]
    law, gains = ctl.load_tuned(path)
    sc = ctl.tuned_scenario("realistic", gains, law)
    sc["estimator"]["kind"] = ctl._tuned_estimator(path)
    sc["sim"]["duration"] = 8.0
    g = _core.law_gap(sc, 1000, "paper", uam_gym._config.t_a("realistic"))
    assert g["terminated"] is None and g["updates"] > 0
    assert np.all(np.array(g["p95"]) <= np.array(_core.LEVEL_AUTHORITY["realistic"]))
    assert np.any(np.array(g["p95"]) > np.array(_core.DEFAULT_AUTHORITY))


def worst_running_reward(w: dict, act_dim: int) -> float:
    cost = (w["eps1"] + w["eps2"]) * 8 * _core.ERR_CLIP**2 + (w["action"]
                                                             + 4 * w["action_rate"]) * act_dim
    cap = w.get("cost_cap", np.inf)
    bounded = cap * cost / (cost + cap) if w.get("cap_shape") == "smooth" else min(cost, cap)
    return w["alive"] - bounded


@pytest.mark.parametrize("level", ["actuated", "realistic", "underactuated", "hard"])
def test_hardware_reward_bounds_every_running_step_at_zero_or_above(level):
    for env_id in uam_gym.ENV_IDS:
        i = gym.make(env_id, scenario=level).unwrapped.interface()
        assert worst_running_reward(i["reward_weights"], i["act_dim"]) >= 0.0
    assert worst_running_reward(_core.LEGACY_REWARD_WEIGHTS, 8) < -800


def test_lasting_longer_never_scores_worse_on_a_terminating_episode():
    # The paper's law alone on realistic: it tracks at first, then diverges and terminates.
    sc = short("realistic", 10.0)
    act = np.zeros(8, np.float32)
    rewards = {}
    for name, weights in (("default", None), ("legacy", _core.LEGACY_REWARD_WEIGHTS)):
        env = gym.make(RESIDUAL, scenario=sc, reward_weights=weights)
        steps = run(env, [act] * 1000)
        assert steps[-1][2], "the episode should terminate"
        rewards[name] = np.array([s[1] for s in steps[1:]])
    w = _core.HARDWARE_REWARD_WEIGHTS
    r = rewards["default"]
    running, last = r[:-1], r[-1]
    assert len(running) > 10 and np.all(running >= 0.0) and running.max() > 0.0
    assert last == -w["cost_cap"] - w["termination"]
    # Had the episode terminated at any earlier step k, it would have scored the return of
    # its first k - 1 steps plus the terminating step's -cost_cap - termination: never more
    # than the episode that lasted.
    ended_early = np.concatenate([[0.0], np.cumsum(running)]) + last
    assert np.all(ended_early <= r.sum())
    # The old reward: terminating at the first step would have scored better than lasting.
    legacy = rewards["legacy"]
    assert legacy.sum() < legacy[0] - _core.LEGACY_REWARD_WEIGHTS["termination"]


@pytest.mark.parametrize("level", ["actuated", "realistic", "underactuated", "hard"])
def test_smooth_cap_keeps_every_running_step_at_zero_or_above(level):
    i = gym.make(DIRECT, scenario=level, reward_weights={"cap_shape": "smooth"}).unwrapped
    w = i.interface()["reward_weights"]
    assert w["cap_shape"] == "smooth" and w["cost_cap"] == 1.0
    assert 0.0 <= worst_running_reward(w, i.interface()["act_dim"]) < 1e-2


def test_smooth_cap_is_the_rational_bound_by_hand():
    # The cost of an action-only weighting is |a|^2, known exactly: 8 x 0.5^2 = 2 and
    # 8 x 0.25^2 = 0.5. With cost_cap C = 1: hard min(c, C), smooth C c / (c + C).
    w = {"eps1": 0.0, "eps2": 0.0, "action": 1.0, "action_rate": 0.0, "alive": 1.0,
         "cost_cap": 1.0}
    for a, hard, smooth in ((0.5, 0.0, 1.0 - 2.0 / 3.0), (0.25, 0.5, 1.0 - 0.5 / 1.5)):
        got = {}
        for shape in ("hard", "smooth"):
            env = gym.make(RESIDUAL, scenario=short("realistic"),
                           reward_weights={**w, "cap_shape": shape})
            env.reset(seed=0)
            got[shape] = env.step(np.full(8, a, np.float32))[1]
        assert got["hard"] == pytest.approx(hard, abs=1e-12)
        assert got["smooth"] == pytest.approx(smooth, abs=1e-12)


def test_smooth_cap_without_a_bound_or_an_unknown_shape_is_refused():
    with pytest.raises(uam_gym.ConfigError, match="cost_cap") as e:
        gym.make(RESIDUAL, scenario="paper", reward_weights={"cap_shape": "smooth"})
    assert e.value.loc == ("reward_weights", "cap_shape")
    with pytest.raises(uam_gym.ConfigError, match="soft") as e:
        gym.make(RESIDUAL, scenario="realistic", reward_weights={"cap_shape": "soft"})
    assert e.value.loc[0] == "reward_weights"
    # With a cap the ideal levels take it.
    env = gym.make(RESIDUAL, scenario="paper",
                   reward_weights={"cap_shape": "smooth", "cost_cap": 5.0})
    assert env.unwrapped.interface()["reward_weights"]["cap_shape"] == "smooth"


def test_old_reward_weights_are_reachable_on_hardware_levels():
    a = gym.make(RESIDUAL, scenario=short("realistic"), reward_weights=_core.LEGACY_REWARD_WEIGHTS)
    assert a.unwrapped.interface()["reward_weights"] == _core.LEGACY_REWARD_WEIGHTS
    b = gym.make(RESIDUAL, scenario=short("realistic"), reward_weights={"termination": 2000.0})
    w = b.unwrapped.interface()["reward_weights"]
    assert w["termination"] == 2000.0 and w["alive"] == _core.HARDWARE_REWARD_WEIGHTS["alive"]


def test_action_rate_penalty_charges_the_change_of_action():
    sc = short("randomized")
    w = {**_core.LEGACY_REWARD_WEIGHTS, "action_rate": 1.0}
    plain = gym.make(RESIDUAL, scenario=sc)
    rated = gym.make(RESIDUAL, scenario=sc, reward_weights=w)
    plain.reset(seed=0)
    rated.reset(seed=0)
    prev = np.zeros(8)
    for a in (np.full(8, 0.5), np.full(8, -0.5), np.full(8, -0.5)):
        r0 = plain.step(a.astype(np.float32))[1]
        r1 = rated.step(a.astype(np.float32))[1]
        assert r0 - r1 == pytest.approx(np.sum((a - prev) ** 2), rel=1e-9)
        prev = a


def test_a_shipped_hardware_policy_loads_with_its_training_observation():
    c = ctl.parse_controllers("residual-ppo", "realistic")[0]
    kw = c.env_kwargs("realistic")
    assert kw["observe_actuation"] is False and kw["action_history"] == 0
    assert kw["authority"] == list(_core.DEFAULT_AUTHORITY)
    assert kw["reward_weights"] == ctl.BENCHMARK_REWARD
    sc = short("realistic", 0.05)
    env = gym.make_vec(c.env_id, num_envs=2, vectorization_mode="vector_entry_point",
                       **{**kw, "scenario": sc})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2, 36)
    act = c.policy(obs)
    assert act.shape == (2, 8)
    obs, *_ = env.step(act)
    assert obs.shape == (2, 36)


# --- a learned controller on any law (uam-gym train --base) ---------------------------------

def test_train_base_takes_a_law_an_estimator_or_a_tuned_file():
    from uam_gym import baselines
    from uam_gym.training import train

    assert train.resolve_base("geometric") == {"law": "geometric"}
    assert train.resolve_base("paper:kfri") == {"law": "paper", "estimator": "kfri"}
    tuned = dict(baselines.for_level("realistic")["tuned-pd"])["s0"]
    base = train.resolve_base(tuned)
    assert base["law"] == "pd" and base["estimator"] == "none"
    assert base["gains"] == ctl.load_gains(tuned)
    for bad, what in [("lqr", "not a law"), ("pd:kalman", "estimator 'kalman'")]:
        with pytest.raises(ValueError, match=what):
            train.resolve_base(bad)
    p = train.plan("residual", "ppo", 10, config="ppo-law", base=tuned)
    kw = p.hyperparameters["env_kwargs"]
    assert (kw["controller"], kw["estimator"], p.base["gains"]) == ("pd", "none", base["gains"])
    with pytest.raises(ValueError, match="direct env has no law"):
        train.plan("direct", "ppo", 10, config="ppo-law", base="pd")


def test_a_residual_trained_on_a_tuned_law_is_evaluated_on_that_law():
    # The shipped residual on realistic's tuned PD: its evaluation environment is the tuned
    # PD's own (law, gains, estimator), so its zero action is that controller.
    c = ctl.parse_controllers("residual-law-ppo", "realistic")[0]
    ref = ctl.parse_controller("tuned-pd", "realistic")
    kw, want = c.env_kwargs("realistic"), ref.env_kwargs("realistic")
    assert (c.law, c.estimator) == ("pd", "none")
    assert kw["scenario"] == want["scenario"]
    assert kw["scenario"]["controller"]["pd"] == want["scenario"]["controller"]["pd"]
    assert kw["controller"] == want["controller"] == "pd"
    assert kw["estimator"] == want["estimator"] == "none"
    assert kw["authority"] == [4.0, 4.0, 4.0, 0.5, 0.5, 0.5, 0.5, 0.5]
    # and on underactuated, the geometric cascade with its default gains
    g = ctl.parse_controllers("residual-law-ppo", "underactuated")[0]
    assert (g.law, g.estimator, g.gains) == ("geometric", "none", None)


def test_a_policy_without_its_optimizer_state_acts_the_same_at_a_third_of_the_size(tmp_path):
    from uam_gym import baselines
    from uam_gym.training.train import strip_optimizer

    src = dict(baselines.for_level("realistic")["residual-ppo"])["s0"]
    full = ctl.load_sb3(src)
    assert full.policy.optimizer.state_dict()["state"], "the shipped zip keeps Adam's moments"
    dst = strip_optimizer(src, tmp_path / "p.zip")
    small = ctl.load_sb3(dst)
    assert not small.policy.optimizer.state_dict()["state"]
    assert dst.stat().st_size < 0.45 * src.stat().st_size
    obs = np.random.default_rng(0).normal(size=(16, full.observation_space.shape[0]))
    obs = obs.astype(np.float32)
    a, _ = full.predict(obs, deterministic=True)
    b, _ = small.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, b)


def test_the_shipped_direct_policy_of_seed_0_flies_realistic():
    # PPO on the rotors and servos with no law under it (1 M steps on `actuated`, then 1 M on
    # `realistic`, the smooth cost bound): the whole 40 s on three test seeds, where the
    # same budget on `realistic` alone ends every episode within 20 s (baselines/README.md).
    from uam_gym.evaluation import episodes

    c = next(x for x in ctl.parse_controllers("direct-ppo", "realistic") if x.member == "s0")
    assert c.env_id == DIRECT
    out = episodes.run_episodes(c, "realistic", [2000, 2001, 2002])
    assert [o["terminated_reason"] for o in out] == [None] * 3
    for o in out:
        assert o["metrics"]["t_end"] == pytest.approx(40.0)
        assert o["metrics"]["steady_state_rmse"]["x"] < 50.0  # cm: it tracks, not just floats
