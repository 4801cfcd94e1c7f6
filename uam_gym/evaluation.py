"""Paired, seeded evaluation of controllers: ``uam-gym evaluate``.

Every controller runs on the *same* episodes of each level (scenario preset,
``uam_gym._core.PRESETS``): one episode per seed (an episode is fully determined by its seed,
so controller A's episode 7 and controller B's episode 7 see the same disturbance, mismatch,
sensor noise and initial offset), except on ``paper``, the paper's single deterministic run.
The per-episode figures are the core's docs/model.md §7 metrics (``info["metrics"]`` at the
episode's end) plus a few derived here (:func:`episode_row`); the summary gives means with
95 % t-intervals and, against a reference controller, paired differences with their
intervals (:mod:`uam_gym.stats`), and the protocol of Agarwal et al. (2021): the interquartile
mean (IQM) of the steady-state RMSEs with stratified bootstrap intervals over (training seed ×
test episode), the probability of improvement over the reference, the termination rate with
its Wilson interval, and performance profiles (:func:`table`, ``profiles.png``).

**Terminated episodes.** The means and paired differences leave a terminated episode's RMSE
out (it is counted in *terminated*, and ``(n=k)`` marks a survivors' mean), as before; the
protocol instead scores it +inf, the worst possible: it ranks below every episode that ran to
the end (IQM, probability of improvement: two terminated episodes tie), and it is below no
threshold of a performance profile. Nothing is dropped.

**The evaluation's chunks** are :func:`run_episodes` calls, ``(controller, scenario, seeds)``
(:func:`jobs`): one Rust batch each, whose result :func:`chunk_rows` turns into rows; a
controller of several training seeds is one chunk per seed (``Controller.member``).

Controllers are named by a spec (:func:`parse_controller`):

=================================  ==========================================================
``paper``                           the paper's controller, K-FRI, ``post_ta = hold`` (the
                                    environments' zero action; the usual reference)
``paper:EST[:POST]``                 with estimator ``EST`` in kfri, tsk, none, oracle and
                                    post-``t_a`` mode ``POST`` in hold, literal
``tuned:FILE.json[:EST[:POST]]``     the analytic controller with the gains of a ``uam-gym tune``
                                    result (``rho_1``, ``rho_2``, ``s_hold``, ``gamma_scale``)
``[ALGO:]FILE.zip``                  a Stable-Baselines3 policy (PPO, SAC, TD3; detected from
                                    the zip when ``ALGO`` is omitted) acting on the residual or
                                    the gains environment, whichever its action space fits
``tuned[:EST[:POST]]``               the level's shipped tuned gains (:mod:`uam_gym.baselines`)
``residual-ppo``, ``gains-ppo``      the level's shipped policies; any method shipped for the
                                    level (:func:`uam_gym.baselines.for_level`) is a name, and
                                    one of several training seeds is every seed's policy
``METHOD@LEVEL[:EST[:POST]]``        the baseline shipped for another level (transfer)
``shipped``                          (:func:`plan`) the paper's controller with each estimator
                                    (``paper``, ``paper:tsk``, ``paper:none``,
                                    ``paper:oracle``) and every method shipped for the level
=================================  ==========================================================

Any spec may be given a label as ``LABEL=SPEC``; a shipped name is its own label.
"""

from __future__ import annotations

import csv
import json
import math
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uam_gym import stats

STATES = ("x", "y", "z", "phi", "theta", "psi", "q1", "q2")
ESTIMATORS = ("kfri", "tsk", "none", "oracle")
POST_TA = ("hold", "literal")
SCENARIOS = ("paper", "randomized")
RESIDUAL_ID = "uam_gym/UAMResidual-v0"
GAINS_ID = "uam_gym/UAMGains-v0"
TUNED_KEYS = ("rho_1", "rho_2", "s_hold", "gamma_scale")

Policy = Callable[[np.ndarray], np.ndarray]
"""Observations ``(N, 36)`` → actions ``(N, act_dim)``."""


@dataclass
class Controller:
    """What runs an episode: an environment (id and keywords) and a policy on it (None: the
    zero action, i.e. the analytic controller alone)."""

    name: str
    spec: str
    env_id: str = RESIDUAL_ID
    estimator: str = "kfri"
    post_ta: str = "hold"
    gains: dict[str, float] | None = None
    policy: Policy | None = field(default=None, repr=False)
    member: str = ""
    """The training seed (``s0``, ``s1``, ...) of one policy of a method shipped with several;
    the rows of every member carry the controller's ``name``."""
    action_kwargs: dict[str, Any] = field(default_factory=dict)
    """What the policy's actions mean, as it was trained (:data:`ACTION_KEYS` of its training
    record's ``env_kwargs``); empty: the environment's defaults."""

    def env_kwargs(self, scenario: str) -> dict[str, Any]:
        """The environment keywords of this controller on ``scenario``."""
        sc: Any = scenario
        if self.gains is not None:
            sc = tuned_scenario(scenario, self.gains)
        return {"scenario": sc, "estimator": self.estimator, "post_ta": self.post_ta,
                **self.action_kwargs}


ACTION_KEYS = ("authority", "gain_range", "agent_period")
"""Environment keywords that give a policy's actions their meaning: a policy is evaluated
with the values it was trained with (the reward's weights and the scenario are not among
them: the evaluation's are the benchmark's)."""


def training_action_kwargs(path: str | Path) -> dict[str, Any]:
    """The :data:`ACTION_KEYS` of the training record beside an SB3 zip: ``NAME.json`` (a
    shipped ``s<seed>.zip``'s) or the trainer's ``train.json`` in the same folder; empty when
    there is none."""
    p = Path(path)
    for rec in (p.with_suffix(".json"), p.parent / "train.json"):
        if not rec.is_file():
            continue
        try:
            data = json.loads(rec.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"training record {str(rec)!r} is not JSON ({e})") from None
        kw = (data.get("hyperparameters") or {}).get("env_kwargs") or {}
        return {k: kw[k] for k in ACTION_KEYS if k in kw}
    return {}


def tuned_scenario(scenario: str, gains: Mapping[str, float]) -> dict[str, Any]:
    """The named scenario with a tuned controller: ``rho_1``, ``rho_2`` and ``s_hold`` replace
    the scenario's, and the estimator's ``Gamma`` is multiplied by ``gamma_scale``."""
    from uam_gym import _core

    sc = json.loads(_core.default_scenario(scenario))
    ctrl = sc["controller"]
    for k in ("rho_1", "rho_2", "s_hold"):
        if k in gains:
            ctrl[k] = float(gains[k])
    if "gamma_scale" in gains:
        scale = float(gains["gamma_scale"])
        sc["estimator"]["gamma"] = [g * scale for g in sc["estimator"]["gamma"]]
    return sc


def load_gains(path: str | Path) -> dict[str, float]:
    """The gains of a ``uam-gym tune`` result (``best.json``, or any JSON with the keys
    ``rho_1, rho_2, s_hold, gamma_scale`` at its top or under ``"best_params"``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"tuned gains file {str(path)!r} not found")
    try:
        data = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"tuned gains file {str(path)!r} is not JSON ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"tuned gains file {str(path)!r}: not a JSON object")
    if "best_params" in data:
        data = data["best_params"]
    missing = [k for k in TUNED_KEYS if k not in data]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} (allowed keys: {', '.join(TUNED_KEYS)})")
    return {k: float(data[k]) for k in TUNED_KEYS}


def sb3_algorithm(path: str | Path) -> str:
    """``"ppo"``, ``"sac"`` or ``"td3"``, from the policy class recorded in an SB3 zip."""
    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data"))
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in ("sac", "td3"):
        if f".{algo}." in module:
            return algo
    return "ppo"


ALGOS = ("ppo", "sac", "td3")
POLICY_BLOCK = 16
"""Rows per call of an SB3 policy (zero-padded): each row's action is then the same whatever
the batch (measured with torch 2.15 on x86-64: blocks of 8, 16 and 32 rows are invariant to a
row's position and neighbours; a row alone and in a batch of 30 differ by ~2e-7)."""


def check_policy_file(path: str | Path) -> Path:
    """``path`` if it is a readable SB3 zip (a zip with SB3's ``data`` entry), else a
    ``ValueError`` (``FileNotFoundError`` if it does not exist) saying which."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"policy file {str(path)!r} not found")
    if not zipfile.is_zipfile(p):
        raise ValueError(f"policy file {str(path)!r} is not a zip (an SB3 model.save file)")
    with zipfile.ZipFile(p) as z:
        if "data" not in z.namelist():
            raise ValueError(f"policy file {str(path)!r} is a zip but not an SB3 model "
                             "(no 'data' entry)")
    return p


def load_sb3(path: str | Path, algo: str | None = None):
    """An SB3 model from ``path`` (``PPO.load`` and friends)."""
    algo = (algo or sb3_algorithm(path)).lower()
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}: allowed {', '.join(ALGOS)}")
    import stable_baselines3 as sb3
    import torch

    torch.set_num_threads(1)  # see uam_gym.train: a second thread only slows small MLPs here
    classes = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}
    return classes[algo].load(str(path), device="cpu")


_MODELS: dict[tuple[str, str | None], Any] = {}


def _policy_controller(label: str, spec: str, path: str | Path,
                       algo: str | None, member: str = "") -> Controller:
    key = (str(Path(path).resolve()), algo)
    if key not in _MODELS:  # the same file on several levels is loaded once
        _MODELS[key] = load_sb3(check_policy_file(path), algo)
    model = _MODELS[key]
    dim = int(model.action_space.shape[0])
    env_id = {8: RESIDUAL_ID, 3: GAINS_ID}.get(dim)
    if env_id is None:
        raise ValueError(f"{path}: action dimension {dim} fits neither env (8 or 3)")

    def policy(obs: np.ndarray, _m=model) -> np.ndarray:
        # Fixed blocks of rows: a BLAS matmul's rounding depends on its row count, so an
        # episode's actions would otherwise depend on the batch it shares (and on chunking).
        n = len(obs)
        pad = np.zeros(((-n) % POLICY_BLOCK, *obs.shape[1:]), obs.dtype)
        rows = np.concatenate([obs, pad])
        act = [_m.predict(rows[i:i + POLICY_BLOCK], deterministic=True)[0]
               for i in range(0, len(rows), POLICY_BLOCK)]
        return np.asarray(np.concatenate(act)[:n], dtype=np.float32)

    return Controller(label, spec, env_id=env_id, policy=policy, member=member,
                      action_kwargs=training_action_kwargs(path))


REFERENCES = ("paper", "paper:tsk", "paper:none", "paper:oracle")
"""The paper's controller with each estimator: the reference policies ``shipped`` includes."""
SHIPPED = "shipped"


def parse_controllers(text: str, level: str = "randomized") -> list[Controller]:
    """The :class:`Controller` s of a spec (see the module's docstring) on ``level``: one per
    training seed of a shipped method (``member`` ``s0``, ``s1``, ...), else one."""
    from uam_gym import baselines

    label, sep, spec = text.partition("=")
    if not sep:
        label, spec = text, text
    parts = spec.split(":")
    head, at, source = parts[0], "", ""
    if not (Path(spec).exists() or "/" in head or head.endswith(".zip")):  # not a file name
        head, at, source = head.partition("@")
    if at and not source:
        raise ValueError(f"controller {spec!r}: no level after '@'")
    home = source or level  # whose shipped baseline: the evaluated level's, or METHOD@LEVEL's

    def est_post(rest: Sequence[str]) -> tuple[str, str]:
        if len(rest) > 2:
            raise ValueError(f"controller {spec!r}: too many fields")
        est = rest[0] if rest else "kfri"
        post = rest[1] if len(rest) > 1 else "hold"
        if est in POST_TA and len(rest) == 1:
            est, post = "kfri", est
        if est not in ESTIMATORS:
            raise ValueError(f"controller {spec!r}: estimator {est!r}: allowed {ESTIMATORS}")
        if post not in POST_TA:
            raise ValueError(f"controller {spec!r}: post_ta {post!r}: allowed {POST_TA}")
        return est, post

    def shipped(method: str) -> list[tuple[str, Path]]:
        have = baselines.for_level(home)
        if method not in have:
            where = [lv for lv in _levels() if method in baselines.for_level(lv)]
            raise ValueError(
                f"controller {spec!r}: no shipped {method!r} for level {home!r} (shipped "
                f"there: {', '.join(have) or 'none'}; {method!r} is shipped for "
                f"{', '.join(where) or 'no level'}: {method}@LEVEL takes another level's)")
        return have[method]

    if head == "paper" and not at:
        est, post = est_post(parts[1:])
        return [Controller(label, spec, estimator=est, post_ta=post)]
    if head == "tuned":
        # `tuned` and `tuned:EST[:POST]` are the shipped gains; `tuned:FILE.json[...]` a file.
        if len(parts) == 1 or parts[1] in ESTIMATORS or parts[1] in POST_TA:
            files, rest = shipped("tuned"), parts[1:]
        else:
            files, rest = [("", Path(parts[1]))], parts[2:]
        est, post = est_post(rest)
        return [Controller(label, spec, estimator=est, post_ta=post, gains=load_gains(f),
                           member=tag) for tag, f in files]
    if len(parts) == 1 and (at or _is_method(head)):
        return [_policy_controller(label, spec, f, None, tag) for tag, f in shipped(head)]
    if len(parts) > 1 and head.lower() in ALGOS:
        return [_policy_controller(label, spec, ":".join(parts[1:]), head.lower())]
    if len(parts) > 1 and parts[-1].endswith(".zip") and not Path(spec).exists():
        raise ValueError(f"controller {spec!r}: unknown algorithm {head!r}: allowed "
                         f"{', '.join(ALGOS)}")
    if spec.endswith(".zip") or Path(spec).is_file():
        return [_policy_controller(label, spec, spec, None)]
    raise ValueError(
        f"unknown controller {spec!r}: allowed paper[:EST[:POST]], tuned[:FILE.json][:EST], "
        f"{', '.join(baselines.CONTROLLERS[1:])} (or any method shipped for the level, "
        f"METHOD@LEVEL for another level's), shipped, [ppo|sac|td3:]FILE.zip"
    )


def _levels() -> list[str]:
    from uam_gym import _core

    return list(_core.PRESETS)


def _is_method(name: str) -> bool:
    """A name that is a shipped method on some level (so not a file name)."""
    from uam_gym import baselines

    return not name.endswith(".zip") and any(name in baselines.for_level(lv)
                                             for lv in _levels())


def parse_controller(text: str, level: str = "randomized") -> Controller:
    """The one :class:`Controller` of a spec; a method shipped with several training seeds on
    ``level`` is a ``ValueError`` here (:func:`parse_controllers` gives all of them)."""
    cs = parse_controllers(text, level)
    if len(cs) != 1:
        raise ValueError(f"controller {text!r} has {len(cs)} training seeds on {level!r}: "
                         "use parse_controllers")
    return cs[0]


def plan(specs: Sequence[str], scenarios: Sequence[str]) -> dict[str, list[Controller]]:
    """Every level's controllers, every spec resolved (files read, policies loaded) before any
    episode runs. ``shipped`` is the paper's controller with each estimator
    (:data:`REFERENCES`) and every baseline shipped for the level, by method name, less the
    labels already given; a label must not repeat within a level."""
    from uam_gym import baselines

    given = [t.partition("=")[0] for t in specs if t != SHIPPED]
    if len(set(given)) != len(given):
        raise ValueError(f"controller labels repeat: {given} (label them as LABEL=SPEC)")
    out: dict[str, list[Controller]] = {}
    for level in scenarios:
        chosen: list[str] = []
        for text in specs:
            more = [*REFERENCES, *baselines.for_level(level)] if text == SHIPPED else [text]
            # given by name and again by `shipped`: once, where it was first named
            chosen += [t for t in more if t == text or (t not in given and t not in chosen)]
        out[level] = [c for t in chosen for c in parse_controllers(t, level)]
    return out


# ---------------------------------------------------------------------------------------
# One batch of episodes


def _member(info: Mapping[str, Any], k: int) -> dict[str, Any]:
    """Member ``k`` of a Gymnasium vector info dict (nested dicts of masked arrays)."""
    out: dict[str, Any] = {}
    for key, v in info.items():
        if key.startswith("_"):
            continue
        if isinstance(v, Mapping):
            out[key] = _member(v, k)
        else:
            x = v[k]
            out[key] = x.item() if isinstance(x, np.generic) else x
    return out


def run_episodes(
    controller: Controller,
    scenario: str,
    seeds: Sequence[int],
    progress: Callable[[int], None] | None = None,
    max_episode_steps: int | None = None,
) -> list[dict[str, Any]]:
    """One episode per seed, in one Rust batch; returns per episode ``seed``,
    ``terminated_reason``, ``return`` and the core's ``metrics``. ``max_episode_steps``
    shortens (or lengthens) every episode to that many agent steps (the core runs the
    scenario for that long; default: the scenario's 40 s)."""
    import gymnasium as gym

    import uam_gym  # noqa: F401  (registers the ids)

    n = len(seeds)
    env = gym.make_vec(
        controller.env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        **controller.env_kwargs(scenario),
        **({} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}),
    )
    try:
        obs, _ = env.reset(seed=[int(s) for s in seeds])
        act_dim = int(env.single_action_space.shape[0])
        zero = np.zeros((n, act_dim), np.float32)
        done = np.zeros(n, bool)
        ret = np.zeros(n)
        out: list[dict[str, Any] | None] = [None] * n
        steps = 0
        while not done.all():
            act = zero if controller.policy is None else controller.policy(obs)
            obs, reward, term, trunc, info = env.step(act)
            ret += np.where(done, 0.0, reward)
            ended = (term | trunc) & ~done
            for k in np.flatnonzero(ended):
                m = _member(info["metrics"], int(k))
                reason = None
                if "terminated_reason" in info and info["_terminated_reason"][k]:
                    reason = str(info["terminated_reason"][k])
                out[k] = {"seed": int(seeds[k]), "terminated_reason": reason,
                          "return": float(ret[k]), "metrics": m}
            done |= ended
            steps += 1
            if progress is not None and steps % 100 == 0:
                progress(100 * n)
        return [o for o in out if o is not None]
    finally:
        env.close()


# ---------------------------------------------------------------------------------------
# Per-episode figures


def _norm(values: Sequence[float | None]) -> float:
    v = np.array([math.nan if x is None else x for x in values], dtype=float)
    return float(np.sqrt(np.sum(v * v)))


def _opt(v: float | None) -> float:
    return math.nan if v is None else float(v)


def episode_row(metrics: Mapping[str, Any], t_a: float) -> dict[str, Any]:
    """The flat per-episode record of the summary tables, from the core's §7 ``metrics``.

    Steady-state figures (over ``[t_a, T]``; cm for x, y, z, rad otherwise) of an episode
    that *terminated* are set to NaN: a divergence is counted in ``terminated``, not averaged
    into an RMSE over a truncated window. Group figures are Euclidean norms of the per-state
    ones, i.e. the RMS of the error vector's length: ``pos_rmse_cm = sqrt(x² + y² + z²)``,
    ``att_rmse_rad`` over phi, theta, psi, ``joint_rmse_rad`` over q1, q2; ``peak_*`` the
    largest per-state peak ``|eps1_i|`` after ``t_a``. ``settled_by_ta`` is 1 when
    ``max_i |eps1_i|`` stays below the convergence tolerance from ``t_a`` on (convergence
    time ``<= t_a``). Effort: norms of the per-channel RMS force (N) and torque (N m), also
    NaN for a terminated episode (a diverging run's force says nothing about the controller),
    as is the estimation RMSE (norm over x, y, z of the per-channel RMSE of ``d - d_hat``).
    """
    term = metrics.get("terminated")
    ss = {k: (math.nan if term else metrics["steady_state_rmse"].get(k)) for k in STATES}
    peak = {k: (math.nan if term else metrics["steady_state_peak"].get(k)) for k in STATES}
    conv = metrics.get("convergence_time_s")
    eff = {k: (math.nan if term else metrics["effort_rms"][k]) for k in STATES}
    row: dict[str, Any] = {
        "t_end": float(metrics["t_end"]),
        "terminated": 1 if term else 0,
        "terminated_reason": term or "",
        "pos_rmse_cm": _norm([ss[k] for k in STATES[:3]]),
        "att_rmse_rad": _norm([ss[k] for k in STATES[3:6]]),
        "joint_rmse_rad": _norm([ss[k] for k in STATES[6:]]),
        "peak_pos_after_ta_cm": max((peak[k] for k in STATES[:3]), default=math.nan),
        "peak_joint_after_ta_rad": max((peak[k] for k in STATES[6:]), default=math.nan),
        "settled_by_ta": 1 if (conv is not None and not term and conv <= t_a + 1e-9) else 0,
        "convergence_time_s": math.nan if conv is None else float(conv),
        "max_abs_eps1_at_ta": math.nan if metrics.get("max_abs_eps1_at_ta") is None
        else float(metrics["max_abs_eps1_at_ta"]),
        "effort_force_rms_N": _norm([eff[k] for k in STATES[:3]]),
        "effort_torque_rms_Nm": _norm([eff[k] for k in STATES[3:]]),
        "estimation_rmse_force_N": math.nan if term
        else _norm([metrics["estimation_rmse"][k] for k in STATES[:3]]),
        "rules_added": int(metrics["rules_added"]),
        # Actuation (None on the ideal plant -> NaN): the saturated share of the allocation's
        # updates is kept for a terminated episode too (often why it ended); the power proxy
        # (mean sum f_i^1.5) of a diverging run says nothing, like its effort.
        "actuator_saturation_fraction": _opt(metrics.get("actuator_saturation_fraction")),
        "rotor_power_proxy": math.nan if term else _opt(metrics.get("rotor_power_proxy")),
    }
    for k in STATES:
        v = ss[k]
        row[f"ss_rmse_{k}"] = math.nan if v is None else float(v)
    # Python's max over NaN is order-dependent; make a NaN peak NaN.
    for key in ("peak_pos_after_ta_cm", "peak_joint_after_ta_rad"):
        group = STATES[:3] if "pos" in key else STATES[6:]
        if any(peak[k] is None or not math.isfinite(peak[k]) for k in group):
            row[key] = math.nan
    return row


# ---------------------------------------------------------------------------------------
# The whole evaluation


SUMMARY_COLUMNS = (
    ("pos_rmse_cm", "pos. RMSE (cm)", 3),
    ("att_rmse_rad", "att. RMSE (rad)", 4),
    ("joint_rmse_rad", "joint RMSE (rad)", 4),
    ("peak_pos_after_ta_cm", "peak pos. after t_a (cm)", 2),
    ("peak_joint_after_ta_rad", "peak joint after t_a (rad)", 3),
    ("effort_force_rms_N", "force RMS (N)", 2),
    ("effort_torque_rms_Nm", "torque RMS (N m)", 3),
)
MORE_COLUMNS = (
    ("max_abs_eps1_at_ta", "max |eps1| at t_a (m, rad)", 4),
    ("convergence_time_s", "convergence time (s; episodes that settle)", 2),
    ("estimation_rmse_force_N", "estimation RMSE, force (N)", 2),
    ("rules_added", "rules added", 1),
    ("return", "return", 1),
)
DIFF_COLUMNS = ("pos_rmse_cm", "att_rmse_rad", "joint_rmse_rad", "peak_pos_after_ta_cm",
                "effort_force_rms_N")


def _t_a(scenario: str) -> float:
    from uam_gym import _core

    return float(json.loads(_core.default_scenario(scenario))["controller"]["t_a"])


def jobs(
    controllers: Sequence[Controller] | Mapping[str, Sequence[Controller]],
    seeds: Sequence[int],
    scenarios: Sequence[str] = SCENARIOS,
) -> list[tuple[Controller, str, list[int]]]:
    """The evaluation's chunks ``(controller, scenario, seeds)``, each one
    :func:`run_episodes` call: every controller (every training seed of a method is its own
    controller) on every level, one episode per seed, and on ``paper`` (the paper's
    deterministic run) one episode, its seed the first. ``controllers`` is one list for every
    level or, as :func:`plan` gives, a list per level."""
    out = []
    for sc in scenarios:
        per = controllers[sc] if isinstance(controllers, Mapping) else controllers
        js = list(map(int, seeds)) if sc != "paper" else [int(seeds[0])]
        out += [(c, sc, js) for c in per]
    return out


def evaluate(
    controllers: Sequence[Controller] | Mapping[str, Sequence[Controller]],
    seeds: Sequence[int],
    scenarios: Sequence[str] = SCENARIOS,
    progress: bool = True,
    max_episode_steps: int | None = None,
    ray: str | None = None,
    chunk_size: int | None = None,
) -> list[dict[str, Any]]:
    """Runs the chunks of :func:`jobs` (:func:`run_episodes` each, ``max_episode_steps``
    passed on); returns one flat row per episode (``controller``, ``member``, ``scenario``,
    ``seed``, then :func:`episode_row`).

    ``ray``: run the episodes as Ray tasks of ``chunk_size`` seeds on the cluster at this
    address (``""``: a local Ray, or ``RAY_ADDRESS``; :mod:`uam_gym.distributed`), with the
    same rows as the local run."""
    work = jobs(controllers, seeds, scenarios)
    from uam_gym._core import DEFAULT_AGENT_CONFIG, EPISODE_STEPS

    t_a = {sc: _t_a(sc) for sc in dict.fromkeys(sc for _, sc, _ in work)}
    if max_episode_steps is not None:
        # The figures are over the steady state [t_a, T]: an episode cut before t_a has none.
        for c, sc, _ in work:
            period = float(c.action_kwargs.get("agent_period",
                                               DEFAULT_AGENT_CONFIG["agent_period"]))
            if max_episode_steps * period <= t_a[sc] + 1e-9:
                raise ValueError(
                    f"max_episode_steps = {max_episode_steps} ({max_episode_steps * period:g} "
                    f"s) ends before t_a = {t_a[sc]:g} s of {sc!r}: no steady state to score; "
                    f"allowed > {round(t_a[sc] / period)}")
    total = sum(len(js) for _, _, js in work) * (max_episode_steps or EPISODE_STEPS)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit="step", desc="evaluate", dynamic_ncols=True)
    rows: list[dict[str, Any]] = []

    def local():
        for c, sc, js in work:
            if bar is not None:
                bar.set_postfix_str(f"{c.name}{'/' + c.member if c.member else ''} on {sc}")
            t0 = time.perf_counter()
            eps = run_episodes(c, sc, js, bar.update if bar is not None else None,
                               max_episode_steps)
            yield eps, time.perf_counter() - t0

    try:
        if ray is not None:
            from uam_gym import distributed

            results = distributed.run_jobs(work, ray, chunk_size,
                                           bar.update if bar is not None else None,
                                           max_episode_steps)
        else:
            results = local()
        for (c, sc, _), (eps, wall) in zip(work, results, strict=True):
            rows += chunk_rows(c, sc, eps, t_a[sc], wall)
    finally:
        if bar is not None:
            bar.close()
    return rows


def chunk_rows(c: Controller, scenario: str, episodes: Sequence[Mapping[str, Any]], t_a: float,
               wall_s: float) -> list[dict[str, Any]]:
    """The flat rows of one chunk's :func:`run_episodes` result."""
    rows = []
    for ep in episodes:
        row = {"controller": c.name, "member": c.member, "spec": c.spec, "scenario": scenario,
               "seed": ep["seed"], "return": ep["return"]}
        row.update(episode_row(ep["metrics"], t_a))
        row["_metrics"] = ep["metrics"]
        row["_wall_s"] = wall_s / max(len(episodes), 1)
        rows.append(row)
    return rows


PROTOCOL_KEYS = (("pos_rmse_cm", "pos. RMSE (cm)", 3), ("joint_rmse_rad", "joint RMSE (rad)", 4))
"""The scores of the protocol (IQM, probability of improvement, performance profiles)."""
ACTUATION_KEYS = (("actuator_saturation_fraction", "saturated", 3),
                  ("rotor_power_proxy", "rotor power proxy", 1))


def _matrix(rows: Sequence[Mapping[str, Any]], controller: str, scenario: str, key: str,
            seeds: Sequence[int]) -> tuple[list[str], np.ndarray]:
    """``key`` of ``controller`` on ``scenario``: its members (training seeds) and a
    ``(members, seeds)`` array, NaN where a seed has no row."""
    mine = [r for r in rows if r["controller"] == controller and r["scenario"] == scenario]
    members = list(dict.fromkeys(r.get("member", "") for r in mine))
    col = {s: k for k, s in enumerate(seeds)}
    out = np.full((len(members), len(seeds)), math.nan)
    for r in mine:
        out[members.index(r.get("member", "")), col[r["seed"]]] = r[key]
    return members, out


def _scores(rows: Sequence[Mapping[str, Any]], controller: str, scenario: str, key: str,
            seeds: Sequence[int]) -> np.ndarray:
    """The protocol's scores: ``key`` with a terminated episode as +inf (the worst)."""
    _, v = _matrix(rows, controller, scenario, key, seeds)
    _, term = _matrix(rows, controller, scenario, "terminated", seeds)
    return np.where(term == 1, math.inf, v)


def _ran(*mats: np.ndarray) -> np.ndarray:
    """The seeds (columns) on which every row of every matrix has an episode (NaN: none)."""
    return np.logical_and.reduce([~np.isnan(m).any(axis=0) for m in mats])


def _per_seed(m: np.ndarray) -> np.ndarray:
    """The mean over members (rows) of the finite values per seed; NaN where none is."""
    ok = np.isfinite(m)
    n = ok.sum(axis=0)
    total = np.where(ok, m, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), math.nan)


def summarize(rows: Sequence[Mapping[str, Any]], reference: str, seed: int = 0) -> dict[str, Any]:
    """Per level and controller: means with 95 % t-intervals and paired differences (absolute,
    t-interval; relative, seeded bootstrap) against ``reference`` on the same seeds, as
    before the protocol; and the protocol (``"protocol"``): the termination rate with its
    Wilson interval, the IQM of the position and joint steady-state RMSE with its stratified
    bootstrap interval (and each training seed's own IQM), the probability of improvement
    over ``reference`` with its interval, and the means of the actuation figures.

    A controller of several training seeds (members) enters the means and paired differences
    with every (member, seed) episode, each paired with the reference's episode of that seed
    (its mean over members, if it has several); the protocol's statistics treat the members
    as strata (:func:`uam_gym.stats.stratified_bootstrap`)."""
    out: dict[str, Any] = {"reference": reference, "confidence": stats.CONFIDENCE,
                           "scenarios": {}}
    names = list(dict.fromkeys(r["controller"] for r in rows))
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:  # each (controller, level) once, not a scan of every row per figure
        groups.setdefault((r["controller"], r["scenario"]), []).append(r)
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        seeds = sorted({r["seed"] for r in rows if r["scenario"] == sc})
        here = [n for n in names if (n, sc) in groups]
        if reference not in here:
            raise ValueError(f"reference {reference!r} has no episode on {sc!r}")
        per: dict[str, Any] = {}
        for name in here:
            members, _ = _matrix(groups[name, sc], name, sc, "terminated", seeds)
            k_rows = len(members)

            def col(key: str, _name: str = name, _sc: str = sc, _seeds=seeds) -> np.ndarray:
                return _matrix(groups[_name, _sc], _name, _sc, key, _seeds)[1].ravel()

            def ref(key: str, _sc: str = sc, _seeds=seeds, _k: int = k_rows) -> np.ndarray:
                # the reference's per-seed value, once per member of the controller
                m = _matrix(groups[reference, _sc], reference, _sc, key, _seeds)[1]
                return np.tile(_per_seed(m), _k)

            term = col("terminated")
            n = int(np.isfinite(term).sum())
            entry: dict[str, Any] = {
                "n": n,
                "members": members,
                "terminated": stats.proportion_ci(int(np.nansum(term)), n).as_dict(),
                "settled_by_ta": stats.proportion_ci(int(np.nansum(col("settled_by_ta"))),
                                                     n).as_dict(),
                "mean": {},
                "diff_vs_reference": {},
                "relative_vs_reference": {},
            }
            keys = [k for k, _, _ in SUMMARY_COLUMNS] + [f"ss_rmse_{s}" for s in STATES] + [
                k for k, _, _ in MORE_COLUMNS]
            for key in keys:
                entry["mean"][key] = stats.mean_ci(col(key)).as_dict()
            if name != reference:
                for key in [*DIFF_COLUMNS, *(f"ss_rmse_{s}" for s in STATES)]:
                    a, b = col(key), ref(key)
                    entry["diff_vs_reference"][key] = stats.paired_difference(a, b).as_dict()
                    entry["relative_vs_reference"][key] = stats.paired_relative_change(
                        a, b, seed=seed).as_dict()
                ref_term = _matrix(groups[reference, sc], reference, sc, "terminated", seeds)[1]
                entry["terminations_vs_reference"] = int(np.nansum(term)) - int(
                    np.nansum(ref_term)) * k_rows
            proto: dict[str, Any] = {"iqm": {}, "iqm_per_member": {}, "poi_vs_reference": {}}
            for key, _, _ in PROTOCOL_KEYS:
                x = _scores(groups[name, sc], name, sc, key, seeds)
                # the protocol's strata share their test episodes: the seeds every member ran
                proto["iqm"][key] = stats.iqm_ci(x[:, _ran(x)], seed=seed).as_dict()
                proto["iqm_per_member"][key] = dict(zip(
                    members, (stats.iqm(r[~np.isnan(r)]) for r in x), strict=True))
                if name != reference:
                    y = _scores(groups[reference, sc], reference, sc, key, seeds)
                    both = _ran(x, y)
                    proto["poi_vs_reference"][key] = stats.poi_ci(x[:, both], y[:, both],
                                                                  seed=seed).as_dict()
            for key, _, _ in ACTUATION_KEYS:
                proto[key] = stats.mean_ci(col(key)).as_dict()
            # How long the episodes lasted: where every controller terminates (P(better)
            # ties at 1/2), the time to termination still ranks them.
            lasted = col("t_end")
            lasted = lasted[np.isfinite(lasted)]
            q1, med, q3 = (np.percentile(lasted, [25, 50, 75]) if lasted.size
                           else (math.nan,) * 3)
            proto["lasted_s"] = {"estimate": float(med), "lo": float(q1), "hi": float(q3),
                                 "n": int(lasted.size), "what": "median [Q1, Q3]"}
            if name != reference:
                # The paired ranking by time lasted (the longer, the better: scores -t_end).
                _, x = _matrix(groups[name, sc], name, sc, "t_end", seeds)
                _, y = _matrix(groups[reference, sc], reference, sc, "t_end", seeds)
                both = _ran(x, y)
                proto["poi_lasted_vs_reference"] = stats.poi_ci(-x[:, both], -y[:, both],
                                                                seed=seed).as_dict()
            entry["protocol"] = proto
            per[name] = entry
        out["scenarios"][sc] = {"seeds": seeds, "controllers": per}
    return out


def _iv(d: Mapping[str, Any], digits: int = 4, percent: bool = False,
        total: int | None = None) -> str:
    """An interval cell; ``(n=k)`` is appended when it stands on fewer than ``total`` episodes
    (the others terminated)."""
    text = stats.Interval(d["estimate"], d["lo"], d["hi"], d["n"]).format(digits, percent)
    if total is not None and 0 < d["n"] < total:
        text += f" (n={d['n']})"
    return text


def markdown(summary: Mapping[str, Any], rows: Sequence[Mapping[str, Any]],
             command: str | None = None) -> str:
    """The summary tables as markdown."""
    ref = summary["reference"]
    specs = {r["controller"]: r["spec"] for r in rows}
    lines: list[str] = []
    if command:
        lines += [f"Generated by `{command}`.", ""]
    lines += [
        f"Reference: **{ref}**. Means over episodes with 95 % Student-t intervals; paired "
        "differences are per seed against the reference (t-interval on the mean difference; "
        "relative change `mean(a)/mean(b) - 1` with a seeded paired-bootstrap percentile "
        "interval). Steady-state figures are over `[t_a, T]` and only for episodes that ran "
        "to the end (a terminated episode counts in *terminated*; `(n=k)` marks a figure that "
        "stands on the k episodes, or pairs, that did, so it is biased toward the survivors). "
        "Group RMSEs are the "
        "Euclidean norms of the per-state RMSEs (cm for position, rad otherwise).",
        "",
        "| controller | spec |",
        "|---|---|",
    ]
    lines += [f"| {n} | `{s}` |" for n, s in specs.items()]
    for sc, block in summary["scenarios"].items():
        ctrls = block["controllers"]
        nseeds = len(block["seeds"])
        single = nseeds == 1
        lines += ["", f"## Scenario `{sc}` ({nseeds} episode{'s' if nseeds != 1 else ''}"
                  f"{', seeds ' + _seed_text(block['seeds']) if not single else ''})", ""]
        head = ["controller", "terminated", "settled by t_a"] + [h for _, h, _ in SUMMARY_COLUMNS]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, e in ctrls.items():
            t = e["terminated"]
            s = e["settled_by_ta"]
            cells = [name, f"{round(t['estimate'] * t['n'])}/{t['n']}",
                     f"{round(s['estimate'] * s['n'])}/{s['n']}"]
            cells += [_iv(e["mean"][k], d, total=e["n"]) for k, _, d in SUMMARY_COLUMNS]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", "Steady-state RMSE per state (cm for x, y, z; rad otherwise):", ""]
        head = ["controller", *STATES]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, e in ctrls.items():
            cells = [name] + [_iv(e["mean"][f"ss_rmse_{s}"], 3 if s in STATES[:3] else 4,
                                  total=e["n"]) for s in STATES]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", "The other docs/model.md §7 figures (estimation RMSE: norm over x, y, z "
                  "of the whole run's per-channel RMSE; return: the environment's default "
                  "reward):", ""]
        head = ["controller"] + [h for _, h, _ in MORE_COLUMNS]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, e in ctrls.items():
            cells = [name] + [_iv(e["mean"][k], d, total=e["n"]) for k, _, d in MORE_COLUMNS]
            lines.append("| " + " | ".join(cells) + " |")
        others = [n for n in ctrls if n != ref]
        if others and not single:
            lines += ["", f"Paired difference against **{ref}** (negative = lower than the "
                      "reference), absolute and relative:", ""]
            head = ["controller", "Δ terminated"] + [
                f"Δ {dict((k, h) for k, h, _ in SUMMARY_COLUMNS)[k]}" for k in DIFF_COLUMNS
            ] + ["rel. pos. RMSE", "rel. joint RMSE"]
            lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for name in others:
                e = ctrls[name]
                digits = dict((k, d) for k, _, d in SUMMARY_COLUMNS)
                cells = [name, f"{e['terminations_vs_reference']:+d}"]
                cells += [_iv(e["diff_vs_reference"][k], digits[k], total=e["n"])
                          for k in DIFF_COLUMNS]
                cells += [_iv(e["relative_vs_reference"][k], percent=True, total=e["n"])
                          for k in ("pos_rmse_cm", "joint_rmse_rad")]
                lines.append("| " + " | ".join(cells) + " |")
            lines += ["", "Relative change of the steady-state RMSE per state against "
                      f"**{ref}** (bootstrap 95 % interval):", ""]
            head = ["controller", *STATES]
            lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for name in others:
                e = ctrls[name]
                cells = [name] + [_iv(e["relative_vs_reference"][f"ss_rmse_{s}"], percent=True,
                                      total=e["n"]) for s in STATES]
                lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


TABLE_COLUMNS = ("level", "controller", "training seeds", "episodes", "terminated",
                 "lasted (s)", "P(lasts longer)", "pos. RMSE IQM (cm)", "joint RMSE IQM (rad)",
                 "P(better pos.)", "P(better joint)", "saturated", "rotor power proxy")


SPREAD_COLUMN = "pos. RMSE IQM per training seed"
"""Shown when a controller has several training seeds: the spread the bootstrap leaves out."""


def _cell(d: Mapping[str, Any] | None, digits: int, total: int | None = None) -> str:
    """An interval cell of the table; "—" where the figure does not exist (no reference to
    compare with, no actuation model); an infinite IQM or bound is "∞"."""
    if d is None or d["n"] == 0 or d["estimate"] is None or (
            isinstance(d["estimate"], float) and math.isnan(d["estimate"])):
        return "—"
    return _iv(d, digits, total=total)


def table(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The table across levels × controllers, one record per cell row: the protocol's figures
    of :func:`summarize` (intervals as dicts) plus the markdown cell of each."""
    ref = summary["reference"]
    out = []
    for sc, block in summary["scenarios"].items():
        for name, e in block["controllers"].items():
            p = e["protocol"]
            t = e["terminated"]
            k = round(t["estimate"] * t["n"]) if t["n"] else 0
            rec: dict[str, Any] = {
                "level": sc, "controller": name, "members": e["members"], "episodes": e["n"],
                "terminated": t, "terminated_count": k, "lasted": p["lasted_s"],
                "poi_lasted": p.get("poi_lasted_vs_reference"),
                "pos_rmse_iqm": p["iqm"]["pos_rmse_cm"],
                "joint_rmse_iqm": p["iqm"]["joint_rmse_rad"],
                "poi_pos": p["poi_vs_reference"].get("pos_rmse_cm"),
                "poi_joint": p["poi_vs_reference"].get("joint_rmse_rad"),
                "saturation": p["actuator_saturation_fraction"],
                "rotor_power": p["rotor_power_proxy"],
                "pos_rmse_iqm_per_member": p["iqm_per_member"]["pos_rmse_cm"],
                "joint_rmse_iqm_per_member": p["iqm_per_member"]["joint_rmse_rad"],
            }
            rate = stats.Interval(t["estimate"], t["lo"], t["hi"], t["n"])
            rec["cells"] = dict(zip(TABLE_COLUMNS, [
                f"`{sc}`", name if name != ref else f"**{name}** (reference)",
                ", ".join(m for m in e["members"] if m) or "—", str(e["n"]),
                f"{k}/{t['n']} · {rate.format(percent=True)}" if t["n"] else "—",
                _cell(rec["lasted"], 3) if k else "all", _cell(rec["poi_lasted"], 2),
                _cell(rec["pos_rmse_iqm"], 3), _cell(rec["joint_rmse_iqm"], 4),
                _cell(rec["poi_pos"], 2), _cell(rec["poi_joint"], 2),
                _cell(rec["saturation"], 3, e["n"]), _cell(rec["rotor_power"], 1, e["n"]),
            ], strict=True))
            per = rec["pos_rmse_iqm_per_member"]
            rec["cells"][SPREAD_COLUMN] = " / ".join(
                stats.Interval(v, math.nan, math.nan, 1).format(3) for v in per.values()
            ) if len(per) > 1 else "—"
            out.append(rec)
    return out


def table_markdown(summary: Mapping[str, Any], command: str | None = None) -> str:
    """:func:`table` as markdown, with what each column means."""
    ref = summary["reference"]
    lines = [f"Generated by `{command}`.", ""] if command else []
    lines += [
        f"Per level, every controller on the same test episodes (paired by seed) against "
        f"**{ref}**. *terminated*: count, rate and 95 % Wilson interval. *RMSE IQM*: "
        "interquartile mean of the steady-state RMSE over `[t_a, T]` across every training "
        "seed's test episodes, with a 95 % stratified bootstrap interval (percentile, 2000 "
        "resamples of the test episodes, the training seeds as strata); a terminated episode "
        "is the worst score (+inf), so it is never dropped and an IQM is ∞ once more than a "
        "quarter of the episodes terminated. *P(better)*: probability that the controller's "
        "RMSE is lower than the reference's on the same test episode (ties, e.g. both "
        "terminated, count 1/2), with its bootstrap interval. *lasted*: median [first, third "
        "quartile] of the time the episodes lasted, s (\"all\": none terminated); *P(lasts "
        "longer)*: probability that the controller's episode lasts longer than the "
        "reference's on the same test seed (ties, e.g. both to the end, 1/2), with its "
        "bootstrap interval: the ranking where every controller terminates. "
        "*saturated*: mean share of the allocation's updates that saturated (every episode); "
        "*rotor power proxy*: mean of "
        "`Σ f_i^1.5` (N^1.5) over the episodes that ran to the end; — on the ideal plant, "
        "which has no rotors. `paper` is one deterministic run: no interval.",
    ]
    recs = table(summary)
    cols = list(TABLE_COLUMNS)
    if any(len(r["members"]) > 1 for r in recs):
        cols.insert(cols.index("pos. RMSE IQM (cm)") + 1, SPREAD_COLUMN)
        lines[-1] += (" *per training seed*: each seed's own IQM (the interval resamples test "
                      "episodes, not training seeds).")
    lines += ["", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for rec in recs:
        lines.append("| " + " | ".join(rec["cells"][c] for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _table_csv(summary: Mapping[str, Any], path: Path) -> None:
    cols = ["level", "controller", "members", "episodes", "terminated_count"]
    ivs = ["terminated", "lasted", "poi_lasted", "pos_rmse_iqm", "joint_rmse_iqm", "poi_pos",
           "poi_joint", "saturation", "rotor_power"]
    head = cols + [f"{k}_{p}" for k in ivs for p in ("estimate", "lo", "hi")]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for rec in table(summary):
            vals = [rec["level"], rec["controller"], " ".join(rec["members"]), rec["episodes"],
                    rec["terminated_count"]]
            for k in ivs:
                d = rec[k]
                vals += ["" if d is None else _csv_num(d[p]) for p in ("estimate", "lo", "hi")]
            w.writerow(vals)


def _csv_num(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(float(v))


def _seed_text(seeds: Sequence[int]) -> str:
    s = list(seeds)
    if s == list(range(s[0], s[0] + len(s))):
        return f"{s[0]}-{s[-1]}"
    return ",".join(map(str, s))


def _plain(v: Any) -> Any:
    """JSON-ready: NaN (no such figure) is null, an infinite IQM or bound the string "inf"."""
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def write(out: str | Path, rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any],
          command: str | None = None, figure: bool = True) -> list[Path]:
    """``episodes.csv`` (one flat row per episode), ``episodes.json`` (the same with the
    core's full metrics), ``summary.json``, ``summary.md``, the table across levels ×
    controllers (``table.md``, ``table.csv``, ``table.json``: :func:`table`), ``rmse.png`` and
    the performance profiles ``profiles.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    flat = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    cols = list(flat[0]) if flat else []
    with open(out / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in flat:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    records = [dict(f, metrics=r["_metrics"]) for f, r in zip(flat, rows, strict=True)]
    (out / "episodes.json").write_text(json.dumps(_plain(records), indent=1) + "\n")
    (out / "summary.json").write_text(json.dumps(_plain(summary), indent=1) + "\n")
    (out / "summary.md").write_text(markdown(summary, rows, command))
    (out / "table.md").write_text(table_markdown(summary, command))
    _table_csv(summary, out / "table.csv")
    recs = [{k: v for k, v in r.items() if k != "cells"} for r in table(summary)]
    doc = {"command": command, "reference": summary["reference"], "rows": recs}
    (out / "table.json").write_text(json.dumps(_plain(doc), indent=1) + "\n")
    paths = [out / n for n in ("episodes.csv", "episodes.json", "summary.json", "summary.md",
                               "table.md", "table.csv", "table.json")]
    if figure:
        from uam_gym import figures

        paths.append(figures.fig_rmse_bars(summary, out / "rmse.png"))
        paths.append(figures.fig_performance_profiles(rows, out / "profiles.png"))
        paths.append(figures.fig_survival(rows, out / "survival.png"))
    return paths
