"""Controllers named by a spec, as ``uam-gym evaluate --controllers`` takes them: parsing
the spec, reading tuned gains, loading Stable-Baselines3 policies (:func:`parse_controller`).

=================================  ==========================================================
``paper``                           the paper's controller, K-FRI, ``post_ta = hold`` (the
                                    environments' zero action; the usual reference)
``paper:EST[:POST]``                 with estimator ``EST`` in kfri, tsk, none, oracle,
                                    observer and post-``t_a`` mode ``POST`` in hold, literal
``pd[:EST]``, ``geometric[:EST]``    the computed-torque PD or the geometric cascade with its
                                    default gains (docs/model.md §5), no estimate unless
                                    ``EST`` is given
``tuned:FILE.json[:EST[:POST]]``     the analytic controller with the gains of a ``uam-gym tune``
                                    result (``rho_1``, ``rho_2``, ``s_hold``, ``gamma_scale``)
``[ALGO:]FILE.zip``                  a Stable-Baselines3 policy (PPO, SAC, TD3; detected from
                                    the zip when ``ALGO`` is omitted) acting on the residual or
                                    the gains environment, whichever its action space fits
``tuned[:EST[:POST]]``               the level's shipped tuned gains (:mod:`uam_gym.baselines`)
``tuned-pd[:EST]``, ``tuned-geometric[:EST]``  the level's shipped tuned gains of that law
                                    (``uam-gym tune --law``), with the estimator they were
                                    tuned with unless ``EST`` is given
``residual-ppo``, ``gains-ppo``      the level's shipped policies; any method shipped for the
                                    level (:func:`uam_gym.baselines.for_level`) is a name, and
                                    one of several training seeds is every seed's policy
``METHOD@LEVEL[:EST[:POST]]``        the baseline shipped for another level (transfer)
``shipped``                          (:func:`plan`) the paper's controller with each estimator
                                    (``paper``, ``paper:tsk``, ``paper:none``,
                                    ``paper:oracle``), the other laws (:data:`LAW_REFERENCES`)
                                    and every method shipped for the level
=================================  ==========================================================

Any spec may be given a label as ``LABEL=SPEC``; a shipped name is its own label.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uam_gym import _config, _core, baselines
from uam_gym._config import ALGOS, ESTIMATORS, POST_TA, RESIDUAL_ID

TUNED_KEYS = ("rho_1", "rho_2", "s_hold", "gamma_scale")

Policy = Callable[[np.ndarray], np.ndarray]
"""Observations ``(N, obs_dim)`` → actions ``(N, act_dim)``."""


@dataclass
class Controller:
    """What runs an episode: an environment (id and keywords) and a policy on it (None: the
    zero action, i.e. the analytic controller alone)."""

    name: str
    spec: str
    env_id: str = RESIDUAL_ID
    law: str = "paper"
    """The analytic law under the action (``scenario["controller"]["law"]``)."""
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
        """The environment keywords of this controller on ``scenario``: the benchmark's
        reward (:data:`BENCHMARK_REWARD`) on every level, so that returns compare across
        controllers and with the published results."""
        sc: Any = scenario
        if self.gains is not None:
            sc = tuned_scenario(scenario, self.gains, self.law)
        law = {} if self.law == "paper" else {"controller": self.law}
        return {"scenario": sc, **law, "estimator": self.estimator, "post_ta": self.post_ta,
                "reward_weights": dict(BENCHMARK_REWARD), **self.action_kwargs}


BENCHMARK_REWARD: dict[str, Any] = dict(_core.LEGACY_REWARD_WEIGHTS)
"""The reward of an evaluation's ``return``: the ideal levels' default on every level (the
hardware levels' training default adds the survival terms, which would make returns of
different levels and of the published table incomparable)."""

ACTION_KEYS = ("authority", "gain_range", "agent_period", *_config.OBSERVATION_KEYWORDS)
"""Environment keywords that give a policy's actions and observations their meaning: a
policy is evaluated with the values it was trained with (the reward's weights and the
scenario are not among them: the evaluation's are the benchmark's)."""

LEGACY_POLICY_KWARGS: dict[str, Any] = {**_config.OBSERVATION_KEYWORDS,
                                        "authority": list(_core.DEFAULT_AUTHORITY)}
"""What a training record that does not state them was trained with: the 36-entry
observation and the residual authority of before the per-level defaults (every policy
shipped before those keywords existed)."""


def training_record(path: str | Path) -> dict[str, Any] | None:
    """The training record beside an SB3 zip: ``NAME.json`` (a shipped ``s<seed>.zip``'s)
    or the trainer's ``train.json`` in the same folder; None when there is none."""
    p = Path(path)
    for rec in (p.with_suffix(".json"), p.parent / "train.json"):
        if not rec.is_file():
            continue
        try:
            return json.loads(rec.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"training record {str(rec)!r} is not JSON ({e})") from None
    return None


def training_action_kwargs(path: str | Path, env_id: str = RESIDUAL_ID) -> dict[str, Any]:
    """The :data:`ACTION_KEYS` of the training record beside an SB3 zip
    (:func:`training_record`); a key the record does not state takes its
    :data:`LEGACY_POLICY_KWARGS` value (the authority only for the residual env). Without a
    record: empty (the environment's defaults)."""
    data = training_record(path)
    if data is None:
        return {}
    kw = (data.get("hyperparameters") or {}).get("env_kwargs") or {}
    out = {k: kw[k] for k in ACTION_KEYS if k in kw}
    for k, v in LEGACY_POLICY_KWARGS.items():
        if k == "authority" and _config.ENV_MODES.get(env_id) != "residual":
            continue
        out.setdefault(k, v)
    return out


LAW_OPTIONAL_GAINS: dict[str, tuple[str, ...]] = {"paper": ("t_floor",)}
"""Gains a tuned file of that law may hold (the paper's ``t_floor``: searched by the
absolute objective only); a file without them keeps the scenario's."""

LAW_GAINS: dict[str, tuple[str, ...]] = {
    "paper": TUNED_KEYS,
    "pd": ("omega_position", "omega_attitude", "omega_joint", "zeta", "ki_ratio", "gamma_scale"),
    "geometric": ("omega_position", "omega_attitude", "omega_joint", "zeta", "gamma_scale"),
    "mpc": ("q_position", "q_attitude", "q_joint", "rate_scale", "r_scale", "horizon",
            "gamma_scale"),
}
"""The gains ``uam-gym tune --law LAW`` searches and a tuned file of that law holds. The PD's
and the geometric cascade's: one natural frequency (rad/s) per channel group (position x, y,
z; attitude phi, theta, psi; joints q1, q2) and one damping ratio for all; the PD's integral
gain ``ki = ki_ratio * omega^3`` per channel. The MPC's: the weights on the position,
attitude and joint errors (``q_xi`` per group), ``rate_scale`` multiplying the default rate
weights ``q_xi_dot``, ``r_scale`` multiplying the four input weights, and the ``horizon``
(steps, rounded; the moves ``min(default, horizon)``). ``gamma_scale`` multiplies the
estimator's ``Gamma`` (no effect with ``none`` or ``oracle``)."""


def tuned_scenario(scenario: str, gains: Mapping[str, float], law: str = "paper"
                   ) -> dict[str, Any]:
    """The named scenario with a tuned controller of ``law``. Paper: ``rho_1``, ``rho_2`` and
    ``s_hold`` replace the scenario's; PD: ``omega_*``, ``zeta`` and ``ki_ratio`` set
    ``controller.pd``'s ``omega``, ``zeta`` and ``ki`` per channel group; geometric: its
    ``position_omega``, ``attitude_omega``, ``joint_omega`` and (all three) damping ratios;
    MPC: ``controller.mpc``'s weights and horizon (:data:`LAW_GAINS`).
    Every law: the estimator's ``Gamma`` is multiplied by ``gamma_scale``."""
    sc = json.loads(_core.default_scenario(scenario))
    ctrl = sc["controller"]
    if law == "paper":
        for k in ("rho_1", "rho_2", "s_hold", "t_floor"):
            if k in gains:
                ctrl[k] = float(gains[k])
        # the core allows no s_hold below the floor of the time to go
        ctrl["s_hold"] = max(ctrl["s_hold"], ctrl["t_floor"])
    elif law == "mpc":
        ctrl["law"] = law
        d = _core.DEFAULT_LAW_GAINS["mpc"]
        q = [float(gains[f"q_{g}"]) for g in ("position", "attitude", "joint")]
        horizon = max(1, round(float(gains["horizon"])))
        r = float(gains["r_scale"])
        ctrl["mpc"] = {"q_xi": [q[0]] * 3 + [q[1]] * 3 + [q[2]] * 2,
                       "q_xi_dot": [v * float(gains["rate_scale"]) for v in d["q_xi_dot"]],
                       **{k: d[k] * r for k in ("r_thrust", "r_servo", "r_rate_thrust",
                                                "r_rate_servo")},
                       "horizon": horizon, "moves": min(d["moves"], horizon)}
    else:
        ctrl["law"] = law
        w = [float(gains[f"omega_{g}"]) for g in ("position", "attitude", "joint")]
        z = float(gains["zeta"])
        if law == "pd":
            omega = [w[0]] * 3 + [w[1]] * 3 + [w[2]] * 2
            ctrl["pd"] = {"omega": omega, "zeta": [z] * 8,
                          "ki": [float(gains["ki_ratio"]) * v**3 for v in omega]}
        else:
            ctrl["geometric"] = {"position_omega": w[0], "attitude_omega": w[1],
                                 "joint_omega": w[2], "position_zeta": z, "attitude_zeta": z,
                                 "joint_zeta": z}
    if "gamma_scale" in gains:
        scale = float(gains["gamma_scale"])
        sc["estimator"]["gamma"] = [g * scale for g in sc["estimator"]["gamma"]]
    return sc


def load_tuned(path: str | Path) -> tuple[str, dict[str, float]]:
    """The law and gains of a ``uam-gym tune`` result (``best.json``: ``law`` beside
    ``best_params``, the paper's when absent; or any JSON object with the law's
    :data:`LAW_GAINS` at its top or under ``"best_params"``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"tuned gains file {str(path)!r} not found")
    try:
        data = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"tuned gains file {str(path)!r} is not JSON ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"tuned gains file {str(path)!r}: not a JSON object")
    law = data.get("law", "paper")
    if law not in LAW_GAINS:
        raise ValueError(f"{path}: law {law!r}: allowed {', '.join(LAW_GAINS)}")
    if "best_params" in data:
        data = data["best_params"]
    keys = LAW_GAINS[law]
    missing = [k for k in keys if k not in data]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} (a {law} result has "
                         f"{', '.join(keys)})")
    optional = [k for k in LAW_OPTIONAL_GAINS.get(law, ()) if k in data]
    return law, {k: float(data[k]) for k in (*keys, *optional)}


def load_gains(path: str | Path) -> dict[str, float]:
    """The gains of a ``uam-gym tune`` result of any law (:func:`load_tuned`)."""
    return load_tuned(path)[1]


def sb3_algorithm(path: str | Path) -> str:
    """``"ppo"``, ``"sac"`` or ``"td3"``, from the policy class recorded in an SB3 zip."""
    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data"))
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in ("sac", "td3"):
        if f".{algo}." in module:
            return algo
    return "ppo"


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

    # See uam_gym.training.train: a second thread only slows small MLPs here.
    torch.set_num_threads(1)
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
    record = training_record(path) or {}
    env_id = record.get("env_id") if record.get("env_id") in _config.ENV_MODES else None
    env_id = env_id or _config.ID_OF_ACTION_DIM.get(dim)
    if env_id is None:
        raise ValueError(f"{path}: action dimension {dim} fits no environment (allowed "
                         f"{' or '.join(map(str, _config.ID_OF_ACTION_DIM))})")

    def policy(obs: np.ndarray, _m=model) -> np.ndarray:
        # Fixed blocks of rows: a BLAS matmul's rounding depends on its row count, so an
        # episode's actions would otherwise depend on the batch it shares (and on chunking).
        n = len(obs)
        pad = np.zeros(((-n) % POLICY_BLOCK, *obs.shape[1:]), obs.dtype)
        rows = np.concatenate([obs, pad])
        act = [_m.predict(rows[i:i + POLICY_BLOCK], deterministic=True)[0]
               for i in range(0, len(rows), POLICY_BLOCK)]
        return np.asarray(np.concatenate(act)[:n], dtype=np.float32)

    # The law, its gains and the estimator the policy acted on, as trained (a record
    # without them: the paper's law with K-FRI, the environments' defaults).
    kw = (record.get("hyperparameters") or {}).get("env_kwargs") or {}
    under: dict[str, Any] = {k: str(kw[k]) for k in ("estimator", "post_ta")
                             if kw.get(k) is not None}
    base = record.get("base") or {}
    if base.get("gains") is not None:
        under["gains"] = {k: float(v) for k, v in base["gains"].items()}
    return Controller(label, spec, env_id=env_id, law=str(kw.get("controller") or "paper"),
                      policy=policy, member=member, **under,
                      action_kwargs=training_action_kwargs(path, env_id))


REFERENCES = ("paper", "paper:tsk", "paper:none", "paper:oracle")
LAW_REFERENCES = ("pd", "pd:kfri", "pd:oracle", "geometric", "geometric:kfri")
"""The other analytic laws with their default gains that ``shipped`` includes: without an
estimate (the plain law), with the paper's K-FRI, the PD with the oracle (what a perfect
estimate would buy). The constrained MPC (``mpc``) is not among them: a 40-s episode costs it
about 7 s of one core (the others' well under 1 s), which would take the main job from about
13 to about 60 minutes on 2 cores; its evaluation is its own run (docs/suite.md, the MPC)."""
"""The paper's controller with each estimator: the reference policies ``shipped`` includes."""
SHIPPED = "shipped"


def parse_controllers(text: str, level: str = "randomized") -> list[Controller]:
    """The :class:`Controller` s of a spec (see the module's docstring) on ``level``: one per
    training seed of a shipped method (``member`` ``s0``, ``s1``, ...), else one."""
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
            where = [lv for lv in _config.SCENARIOS if method in baselines.for_level(lv)]
            raise ValueError(
                f"controller {spec!r}: no shipped {method!r} for level {home!r} (shipped "
                f"there: {', '.join(have) or 'none'}; {method!r} is shipped for "
                f"{', '.join(where) or 'no level'}: {method}@LEVEL takes another level's)")
        return have[method]

    if head == "paper" and not at:
        est, post = est_post(parts[1:])
        return [Controller(label, spec, estimator=est, post_ta=post)]
    if head in _config.LAWS and not at:
        # the other laws have no post-t_a mode; without EST they run on no estimate
        if len(parts) > 2:
            raise ValueError(f"controller {spec!r}: too many fields (allowed {head}[:EST])")
        est = parts[1] if len(parts) > 1 else "none"
        if est not in ESTIMATORS:
            raise ValueError(f"controller {spec!r}: estimator {est!r}: allowed {ESTIMATORS}")
        return [Controller(label, spec, law=head, estimator=est)]
    if head == "tuned":
        # `tuned` and `tuned:EST[:POST]` are the shipped gains; `tuned:FILE.json[...]` a file.
        if len(parts) == 1 or parts[1] in ESTIMATORS or parts[1] in POST_TA:
            files, rest = shipped("tuned"), parts[1:]
        else:
            files, rest = [("", Path(parts[1]))], parts[2:]
        est, post = est_post(rest)
        out = []
        for tag, f in files:
            # a file of another law's study runs that law (its own estimator unless EST)
            law, gains = load_tuned(f)
            e = est if rest or law == "paper" else _tuned_estimator(f)
            out.append(Controller(label, spec, law=law, estimator=e, post_ta=post, gains=gains,
                                  member=tag))
        return out
    if head.startswith("tuned-") and head[len("tuned-"):] in _config.LAWS:
        # `tuned-LAW[:EST]`: the level's shipped tuned gains of another law (their estimator
        # unless EST is given)
        if len(parts) > 2:
            raise ValueError(f"controller {spec!r}: too many fields (allowed {head}[:EST])")
        out = []
        for tag, f in shipped(head):
            law, gains = load_tuned(f)
            est = parts[1] if len(parts) > 1 else _tuned_estimator(f)
            if est not in ESTIMATORS:
                raise ValueError(f"controller {spec!r}: estimator {est!r}: allowed "
                                 f"{ESTIMATORS}")
            out.append(Controller(label, spec, law=law, estimator=est, gains=gains, member=tag))
        return out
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
        f"unknown controller {spec!r}: allowed paper[:EST[:POST]], pd[:EST], geometric[:EST], "
        f"tuned[:FILE.json][:EST], "
        f"{', '.join(baselines.CONTROLLERS[1:])} (or any method shipped for the level, "
        f"METHOD@LEVEL for another level's), shipped, [ppo|sac|td3:]FILE.zip"
    )


def _tuned_estimator(path: Path) -> str:
    """The estimator a tuned file was tuned with (``"none"`` when it does not say)."""
    return str(json.loads(Path(path).read_text()).get("estimator", "none"))


def _is_method(name: str) -> bool:
    """A name that is a shipped method on some level (so not a file name)."""
    return not name.endswith(".zip") and any(name in baselines.for_level(lv)
                                             for lv in _config.SCENARIOS)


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
    given = [t.partition("=")[0] for t in specs if t != SHIPPED]
    if len(set(given)) != len(given):
        raise ValueError(f"controller labels repeat: {given} (label them as LABEL=SPEC)")
    out: dict[str, list[Controller]] = {}
    for level in scenarios:
        chosen: list[str] = []
        for text in specs:
            more = ([*REFERENCES, *LAW_REFERENCES, *baselines.for_level(level)]
                    if text == SHIPPED else [text])
            # given by name and again by `shipped`: once, where it was first named
            chosen += [t for t in more if t == text or (t not in given and t not in chosen)]
        out[level] = [c for t in chosen for c in parse_controllers(t, level)]
    return out
