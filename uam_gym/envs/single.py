"""The single environments: ``uam_gym/UAMResidual-v0``, ``uam_gym/UAMGains-v0`` and
``uam_gym/UAMDirect-v0``.

The simulation, the action maps, the observation and the reward are in the Rust core
(``uam_env::agent``); this module holds the Gymnasium API, seeding and rendering.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from uam_gym import _config, _core
from uam_gym._config import PATH_SAMPLES
from uam_gym.envs import _episode

#: Observation length without the optional blocks, and the bound of every entry (see the
#: environments' docstrings for the layout; ``env.obs_layout`` names each slice).
OBS_DIM: int = _core.OBS_DIM
OBS_CLIP: float = _core.OBS_CLIP

_COMMON_DOC = """
    ## Observation Space

    ``Box(-10, 10, (obs_dim,), float32)``, always finite: 36 entries, then the optional
    blocks below (``env.obs_layout`` names every slice, from ``_core``). With ``symlog(x) =
    sign(x) ln(1 + |x|)`` (mm-level errors resolved, 100-m errors still below 10) and every
    entry clipped to ±10:

    | index | observation                                                   | units     |
    |-------|---------------------------------------------------------------|-----------|
    | 0-7   | ``symlog(eps1 / 0.01)``, ``eps1 = xi_d - xi``                 | m, rad    |
    | 8-15  | ``symlog(eps2 / 0.1)``, ``eps2 = xi_d_dot - xi_dot``          | m/s, rad/s|
    | 16-23 | ``symlog(d_hat / 0.1)``, the lumped-disturbance estimate      | N, N m    |
    | 24    | time to go to ``t_a``: ``clip((t_a - t) / (t_a - t_0), 0, 1)``| -         |
    | 25    | episode progress ``t / T``                                    | -         |
    | 26-35 | ``sin, cos`` of the reference phases of x, y, q1, q2 and yaw  | -         |

    Channels in the order of ``xi = [x, y, z, phi, theta, psi, q1, q2]``.

    Then, in this order, each present or absent as a whole:

    | slice              | entries         | observation                                  |
    |--------------------|-----------------|----------------------------------------------|
    | ``rotor_thrust``   | 6               | thrusts over the last physics step           |
    |                    |                 | ``/ thrust_max_n``, in [0, 1] (zero beyond   |
    |                    |                 | the rotor count)                             |
    | ``rotor_command``  | 6               | thrust commands of the last control update   |
    |                    |                 | ``/ thrust_max_n``                           |
    | ``servo_torque``   | 2               | joint servo output torques                   |
    |                    |                 | ``/ servo_torque_max_nm``, in [-1, 1]        |
    | ``servo_command``  | 2               | joint servo torque commands (same scale)     |
    | ``saturated``      | 1               | 1 if the last command hit a limit, else 0    |
    | ``action_history`` | ``k * act_dim`` | the last ``k`` clipped actions, most recent  |
    |                    |                 | first (zero at reset)                        |
    | ``attitude_matrix``| 9               | the true ``R = Rz(psi) Ry(theta) Rx(phi)``,  |
    |                    |                 | row-major                                    |

    The first five are the block ``observe_actuation``; ``action_history = k`` and
    ``attitude_matrix`` add the last two.

    Defaults: ``observe_actuation`` on and ``action_history = 4`` where the base scenario has
    rotors (the suite's levels: 36 + 17 + 4 ``act_dim`` entries), both off on the ideal
    actuation (``paper``, ``randomized``: the 36 entries, bit for bit as before); the
    actuation entries are zero there. ``attitude_matrix`` is off by default. The layout is
    fixed when the environment is built, from its base scenario.

    The errors are the plant's true errors at the end of the step (sensor noise, when the
    scenario has it, perturbs what the controller and estimator measure, not this
    observation); ``d_hat`` is the estimate of the last control update.

    ## Rewards

    ``r = alive [not terminated] - min(cost, cost_cap) - termination [terminated]``,
    ``cost = eps1 |eps1|^2 + eps2 |eps2|^2 + action |a|^2 + action_rate |a - a_prev|^2``
    with the SI errors at the end of the step, clipped to ±10 per component (so a diverging
    step costs at most 880), the clipped action ``a`` and the previous one ``a_prev`` (zero
    at reset). Defaults per level (``_core``):

    - ideal actuation (``paper``, ``randomized``): ``{"eps1": 1.0, "eps2": 0.1, "action":
      0.01, "action_rate": 0.0, "termination": 100.0, "alive": 0.0}`` and no cap
      (``_core.LEGACY_REWARD_WEIGHTS``, the reward of the shipped results);
    - with rotors (the suite's levels): ``alive = 1``, ``cost_cap = 1``, ``action_rate =
      0.01``, the rest as above (``_core.HARDWARE_REWARD_WEIGHTS``). Every step the vehicle
      stays up then scores ``>= 0``, so lasting longer never scores worse; the cap keeps the
      tracking gradient up to errors of about 1 m or 1 rad.

    ``cap_shape="smooth"`` bounds the cost by ``C cost / (cost + C)`` (``C = cost_cap``)
    instead of ``min(cost, C)``: the same near zero, still below ``C``, and still falling with
    the error beyond the cap, where ``min`` is flat (it needs a cap).

    ``reward_weights`` sets any of these and keeps the level's others;
    ``reward_weights=_core.LEGACY_REWARD_WEIGHTS`` gives the old reward on every level.

    ## Starting State

    ``reset(seed=...)`` draws the episode seed from ``self.np_random`` and hands it to the core,
    which draws from it (on independent streams) the disturbance families, the plant-parameter
    mismatch, the sensor noise and the initial offsets of the scenario: a seed fully determines
    an episode. The ``"randomized"`` scenario starts at ``xi(0) = U[-w, w]`` with
    ``w = [0.05, 0.05, 0.05, 0.02, 0.02, 0.02, 0.05, 0.05]`` (m, rad), ``xi_dot(0) = 0``; the
    ``"paper"`` scenario starts at rest at the origin with the paper's disturbance and nothing
    random. The suite's levels start on the reference (``xi_d(0)``, ``xi_d_dot(0)``) plus the
    same offsets: a hover hand-over at the path's start (README, "The suite").
    ``reset(options={"scenario": "paper"})`` runs one episode of another scenario (a name or a
    scenario dict) with this environment's ``estimator``, ``post_ta`` and ``disturbance``
    keywords; with the defaults that is exactly the paper's run.

    ## Episode End

    - Truncation: the scenario's duration (40 s, 4000 agent steps at the default period;
      ``env.spec.max_episode_steps`` is this length, ``duration / agent_period``).
      ``gym.make(id, max_episode_steps=N)`` (or any ``TimeLimit(env, N)``) makes the episode
      ``N`` agent steps long, shorter or longer than the scenario's: the core runs the
      scenario with ``sim.duration = N * agent_period``, so it truncates on the TimeLimit's
      step with ``info["metrics"]``, and the progress observation is ``t / (N agent_period)``.
    - Termination (divergence), with ``info["terminated_reason"]``: ``"error_bound"`` (some
      ``|eps1_i| > 100``), ``"attitude_singularity"`` (``|theta| > 1.4``, the ZYX chart's
      singularity), ``"tilt"`` (body z more than ``sim.max_tilt`` from the vertical: pi/2 on
      the rotor vehicles, off with the ideal actuation) or ``"non_finite"``.

    ``info`` after every step and reset: ``eps1``, ``eps2`` (SI, unscaled, at the end of the
    step), the true lumped disturbance ``d``, ``d_hat`` and the commanded generalised force
    ``tau`` (of the last control update; zero at reset), and ``rule_count``; at the episode's
    end also ``metrics`` (docs/model.md §7: steady-state RMSE/STD per state, cm for x, y, z;
    convergence time; estimation RMSE; effort; rules added; with rotors the saturation
    fraction, RMS and peak rotor thrust and the rotor-power proxy; ``t_end`` and
    ``terminated`` give the time and reason of a termination).

    What the actuation (``scenario["actuation"]["model"]``) did, in the same ``info``:

    - ``tau_applied`` (8,) float64: the generalised force the plant received over the last
      physics step (N, N m); with the ideal actuation equal to ``tau``.
    - ``saturated`` (bool): the last control update's command hit a limit (rotor allocation,
      servo torque, the quadrotor's collective thrust or tilt); always ``False`` when ideal.
    - ``rotor_thrust`` (n,) float64: each rotor's thrust over the last physics step, in
      ``[0, thrust_max_n]`` (N); ``rotor_command`` (n,) float64: its command of the last
      control update (N). Absent with the ideal actuation.
    - ``commanded_attitude`` (3,) float64, quadrotor only: ``[phi_c, theta_c, psi_d]``, the
      thrust-vectoring command its attitude rows tracked (rad).

    ``n`` is 6 on the hexarotor, 4 on the quadrotor (``_core.rotor_geometry(scenario)`` gives
    the rotors' positions and axes). At reset (before the first control update) every one of
    these is zero and ``saturated`` is ``False``. ``eps1`` and the reward stay against the
    reference (level roll and pitch); on the quadrotor ``commanded_attitude - xi[3:6]`` is the
    attitude loop's error, which the metrics' ``phi`` and ``theta`` figures report.
    ``state()`` is always the plant's true state (sensor noise, bias and latency change only
    what the controller and estimator measure).

    ## Arguments

    ```python
    gym.make("{env_id}", scenario="randomized", controller=None, estimator="kfri",
             post_ta="hold", disturbance=None, reward_weights=None, agent_period=0.01,
             {extra_arg}=None, render_mode=None)
    ```

    - ``scenario``: ``"randomized"`` (default: the seeded training family), ``"paper"`` (the
      paper's section IV-A), a level of the graded suite (``"actuated"``, ``"realistic"``,
      ``"underactuated"``, ``"hard"``: rotors, servos, latency; README, "The suite") or a
      scenario dict in the core's schema (``uam_gym._core.default_scenario("paper")`` shows
      it; a partial dict is merged onto the preset its ``"name"`` selects, and onto
      ``"paper"`` when it has no ``"name"``: not onto the keyword's default ``"randomized"``;
      a ``"name"`` that is not a preset is a ``ConfigError``). An ``actuation`` setting the
      chosen model does not use (``tilt_deg`` on the quadrotor, anything but ``model`` on
      ``ideal``), changed from the preset's value, is a ``UserWarning`` naming it.
    - ``controller``: the analytic law under the action (``scenario["controller"]["law"]``;
      ``None`` keeps the scenario's, the paper's on every preset): ``"paper"`` (the
      arbitrary-time backstepping, E13-E17), ``"pd"`` (computed-torque PD),
      ``"geometric"`` (Lee's SE(3) cascade) or ``"mpc"`` (constrained linear MPC on the
      rotor thrusts and servo torques), each with its gains in the scenario's ``controller``
      section (docs/model.md §5). The residual adds to any law's generalised force (on the
      MPC, after its solve: allocated onto its rotor commands, then clamped); the gains
      action scales the paper's ``rho_1``, ``rho_2`` and the estimator's ``Gamma``, on the
      PD and the geometric law their stiffness and damping gains, on the MPC its weights on
      the errors and on their rates. Under the MPC ``info`` also has ``mpc_status``
      (``"solved"``, ``"max_iterations"``, ``"infeasible"``, ``"failed"``: the last solve's;
      not ``"solved"`` means the documented fallback was sent), ``mpc_iterations`` and
      ``mpc_fallbacks`` (this episode's count).
    - ``estimator``: ``"kfri"`` (TSK with K-FRI, the paper's method; default), ``"tsk"``
      (without K-FRI), ``"none"`` (``d_hat = 0``), ``"oracle"`` (``d_hat = d``) or
      ``"observer"`` (a disturbance observer on the measured acceleration, docs/model.md §6.9).
    - ``post_ta``: ``"hold"`` (default: the law keeps its gains after ``t_a``) or
      ``"literal"`` (the paper as printed; oscillates and diverges, room for a learned fix).
    - ``disturbance``: a dict deep-merged into the scenario's disturbance section, e.g.
      ``{"gusts": {"rate_hz": 0.5}, "mismatch": None}`` (``None`` switches a family off;
      families, all acting on the plant: ``paper`` (bool), ``multisine``, ``gusts``,
      ``noise``, ``mismatch``). The measurement's noise, latency and bias are
      ``scenario["sensing"]``, e.g. ``scenario={"name": "randomized", "sensing": {"noise":
      None}}`` (noise off; ``{"xi_std": [...8], "xi_dot_std": [...8]}`` sets it).
    - ``reward_weights``: a dict with any of ``eps1``, ``eps2``, ``action``, ``action_rate``,
      ``termination``, ``alive``, ``cost_cap``, ``cap_shape`` (the others: the level's, see
      Rewards).
    - ``observe_actuation``, ``action_history``, ``attitude_matrix``: the optional
      observation blocks (see Observation Space; ``None`` gives the level's default).
    - ``privileged``: ``True`` adds ``info["privileged"]``, float64 ``(33,)``: the true
      ``xi``, ``xi_dot``, the true ``d`` of the last control update, the motor thrust
      states (N, 6 slots) and servo torque states (N m), and ``t`` (``_core.PRIV_LAYOUT``).
      For an asymmetric critic in training only: a deployed policy cannot know it.
    - ``agent_period``: seconds per agent step, an integer multiple of the physics step
      (1 ms); default 0.01 s = 10 physics steps, during which the action is held.
    {extra_doc}
    - ``render_mode``: ``None`` or ``"rgb_array"`` (a 3-D drawing of base, rotors and arm with
      the desired path; works with ``gymnasium.wrappers.RecordVideo``).

    An unknown keyword or an invalid value raises ``uam_gym.ConfigError`` (a ``ValueError``)
    whose message starts with the field and states the allowed range. An action of the wrong
    shape, a non-numeric dtype or a NaN/inf entry raises ``ValueError``; finite entries outside
    ``[-1, 1]`` are **clipped** (the action space's bounds).

    ## Version History

    - v0: initial version; the optional observation blocks, the privileged info and the
      survival terms of the reward added (the defaults of ``paper`` and ``randomized``
      unchanged).
"""


class UAMEnv(gym.Env[np.ndarray, np.ndarray]):
    """Base class of the aerial-manipulator environments (see the subclasses)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100}
    _mode: ClassVar[str]

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _config.config_error(
                "render_mode", f"got {render_mode!r}: allowed None, 'rgb_array'"
            )
        self.render_mode = render_mode
        self._settings = _config.settings(self._mode, kwargs)
        self._core = _core.AgentEnv(self._settings.config, self._settings.scenario)
        period = self._settings.config.agent_period
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / period))}
        self.action_space = spaces.Box(-1.0, 1.0, (self._core.act_dim,), np.float32)
        self.observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, (self._core.obs_dim,),
                                            np.float32)
        self._path: np.ndarray | None = None
        self._spec: EnvSpec | None = None
        self._episode_steps = self._core.episode_steps

    @property  # type: ignore[override]
    def spec(self) -> EnvSpec | None:
        """The ``EnvSpec`` ``gym.make`` set, with ``max_episode_steps`` filled in from the
        episode's length when no ``TimeLimit`` gives it (``TimeAwareObservation`` reads it)."""
        return _episode.spec_with_length(self.__dict__.get("_spec"), self.max_episode_steps)

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = value

    @property
    def max_episode_steps(self) -> int:
        """Agent steps of the current episode (before the first reset: of the scenario):
        ``duration / agent_period``, or the ``max_episode_steps`` of a ``TimeLimit``."""
        return self._episode_steps

    @property
    def agent_period(self) -> float:
        """Seconds of simulated time per step."""
        return self._settings.config.agent_period

    @property
    def obs_layout(self) -> dict[str, tuple[int, int]]:
        """The observation's named slices ``name -> (start, stop)``, from the core."""
        return dict(self._core.interface()["obs_layout"])

    def interface(self) -> dict[str, Any]:
        """The configuration resolved on the base scenario (the core's): ``act_dim``,
        ``obs_dim``, ``obs_layout``, ``authority``, ``reward_weights``, ``rotors``."""
        return self._core.interface()

    @property
    def t(self) -> float:
        """Simulated time of the current episode, s."""
        return self._core.t

    @property
    def episode_seed(self) -> int:
        """The seed the core drew the current episode from."""
        return self._core.seed

    def scenario(self) -> dict[str, Any]:
        """The scenario of the current episode, as the core's JSON dict."""
        return self._core.scenario().to_dict()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        scenario = _config.reset_scenario(self._settings, options)
        cfg, base = self._settings.config, self._settings.scenario
        limit = _episode.time_limit_of(self)
        if limit is not None:
            # The episode lasts what the TimeLimit (gym.make's max_episode_steps) says.
            scenario = _episode.with_steps(cfg, scenario or base, limit)
            if scenario == base:
                scenario = None
        self._path = None
        out = self._core.reset(int(self.np_random.integers(2**63)), scenario)
        # The core knows the episode's length; nothing to recompute here.
        self._episode_steps = self._core.episode_steps
        return out

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        return self._core.step(action)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's true ``(xi, xi_dot)`` now."""
        return self._core.xi(), self._core.xi_dot()

    def body_params(self) -> dict[str, Any]:
        """The true (possibly perturbed) body parameters of the current episode."""
        return self._core.body_params()

    def reference_path(self, n: int = PATH_SAMPLES) -> np.ndarray:
        """``n`` samples of the desired position over the episode, shape ``(n, 3)``."""
        return self._core.reference_path(n)

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        # Imported here: matplotlib is slow to import and only rendering needs it.
        from uam_gym.envs.render import render_frame

        if self._path is None:
            self._path = self.reference_path()
        return render_frame(self._core.xi(), self._core.body_params(), self._path, self._core.t)


class UAMResidualEnv(UAMEnv):
    __doc__ = """The paper's controller with a learned residual generalised force.

    ## Description

    An unmanned aerial manipulator (a fully actuated quadrotor base carrying a planar
    two-joint arm, 8 generalised coordinates ``xi = [x, y, z, phi, theta, psi, q1, q2]``)
    tracks a climbing sinusoidal path under a lumped disturbance, controlled by the
    arbitrary-time backstepping law of Chen et al. with a TSK fuzzy disturbance estimator
    whose rule base grows by K-closest fuzzy rule interpolation (K-FRI). The agent adds a
    generalised force to the controller's output every agent period; the zero action *is* the
    paper's controller, the reference policy to beat. The simulation (RK4 at 1 ms, the
    controller and estimator every physics step) runs in Rust.

    ## Action Space

    ``Box(-1, 1, (8,), float32)``: the residual ``tau_res_i = authority_i a_i`` added to the
    paper's control (E16), held over the agent period. Default ``authority =
    [2, 2, 2, 0.4, 0.4, 0.4, 0.4, 0.4]`` (N on x, y, z; N m on the Euler and joint channels):
    twice the paper's disturbance amplitude on every channel.
""" + _COMMON_DOC.replace("{env_id}", "uam_gym/UAMResidual-v0").replace(
        "{extra_arg}", "authority"
    ).replace(
        "{extra_doc}",
        "- ``authority``: 8 positive numbers, the residual per unit action (N, N m).",
    )
    _mode = "residual"


class UAMGainsEnv(UAMEnv):
    __doc__ = """The paper's controller with learned gain schedules.

    ## Description

    The aerial manipulator and controller of ``uam_gym/UAMResidual-v0``; here the agent
    schedules, every agent period, the controller's gains ``rho_1`` (virtual control, E14),
    ``rho_2`` (E17) and a common scale of the estimator's adaptive gains ``Gamma`` (E18). The
    zero action gives the scenario's nominal gains, i.e. the paper's controller.

    ## Action Space

    ``Box(-1, 1, (3,), float32)``, log-scaled on each half: a gain's factor is ``hi^a`` for
    ``a >= 0`` and ``lo^(-a)`` for ``a < 0`` (the zero action is the nominal gain exactly), on
    ``rho_1``, ``rho_2`` and a common scale of ``Gamma``, with ``gain_range = [[lo, hi]] * 3
    = [[0.5, 1.25], [0.5, 1.25], [0.03, 3]]`` by default. The box is what the controller
    survives: every corner held for 40 s runs to the end with K-FRI on the paper scenario, and
    1 of 64 corner runs on randomised core seeds 0-7 ends (the all-high corner, at ``t_a``),
    whereas raising ``rho`` by 2-3x diverges at ``t_a`` (where the gains ``rho / s`` peak) and
    the old ``Gamma`` x10 goes non-finite within steps. Small ``Gamma`` scales (down to 0.03)
    are what survives under measurement latency (``docs/survival.md``). The reference TSK
    estimator (``estimator="tsk"``) survives only some of the corners on the paper scenario.
""" + _COMMON_DOC.replace("{env_id}", "uam_gym/UAMGains-v0").replace(
        "{extra_arg}", "gain_range"
    ).replace(
        "{extra_doc}",
        "- ``gain_range``: 3 pairs ``[lo, hi]`` with ``0 < lo <= 1 <= hi``, the factor ranges"
        " above.",
    )
    _mode = "gains"


class UAMDirectEnv(UAMEnv):
    __doc__ = """The actuators commanded directly: no control law underneath.

    ## Description

    The aerial manipulator of ``uam_gym/UAMResidual-v0`` with the analytic law's force
    removed: the agent's action *is* the actuator command, held over the agent period and
    re-issued at every control update (the rotor and servo lags, limits and, on the suite's
    levels, the measurement latency act on it as on any command). The estimator still runs
    on the scenario law's errors and is observed (``d_hat``), so the observation is the
    other environments'. The usual learned baseline of the field (gym-pybullet-drones' RPM
    actions, OmniDrones, Learning to Fly in Seconds).

    ## Action Space

    ``Box(-1, 1, (act_dim,), float32)``, affine on each component:

    - with rotors (``hexarotor``: ``act_dim = 8``, ``quadrotor``: 6): the thrust command of
      rotor ``i`` is ``(a_i + 1) / 2 * thrust_max_n`` (``[-1, 1]`` onto ``[0,
      thrust_max_n]``; rotor order and geometry: ``_core.rotor_geometry(scenario)``), then
      the two joint servo torques ``a_j * servo_torque_max_nm``;
    - on the ideal actuation (``paper``, ``randomized``: ``act_dim = 8``): the generalised
      force ``tau_k = box_k a_k`` with ``box = _core.DIRECT_FORCE_BOX = [45, 45, 45, 5, 5,
      5, 4.1, 4.1]`` (N on x, y, z: twice the weight of the default bodies; N m on the Euler
      and joint channels).

    The zero action is half thrust on every rotor (above the hover thrust of the default
    hexarotor, 0.48 ``thrust_max_n``), and on the ideal plant no force at all: this
    environment has no reference controller inside. The box is the actuators' limits, so
    ``info["saturated"]`` stays ``False``. A reset onto a scenario with another rotor count
    is a ``ConfigError``.
""" + _COMMON_DOC.replace("{env_id}", "uam_gym/UAMDirect-v0").replace(
        "             {extra_arg}=None, render_mode=None)", "             render_mode=None)"
    ).replace("{extra_doc}", "").replace(
        "The residual adds to any law's generalised\n      force; the gains action scales the"
        " paper's ``rho_1``, ``rho_2`` and the estimator's\n      ``Gamma``, and on the other"
        " laws their stiffness and damping gains.",
        "Here the law only feeds the estimator; its force is not applied.",
    )
    _mode = "direct"
