"""The IRL controller: learns a robot's value function while it moves (online) or over
episodes in a resettable simulator (episodic), wind unknown (eqs. 15-20).

What the controller knows: ``B_s``, ``U_M``, ``R``, ``rho``, the goals and the declared running
cost. What it senses: positions ``L``, own velocities ``V`` (relative to the medium), time, and
the harness's integral of the running cost. It never reads the wind or ``A X + E W``; it
estimates the medium's velocity from its own samples, ``w_hat = dL/dt - V``
(:class:`mtepp.pd.WindEstimator`), and learns in the ground frame ``z = (L - L_f, V + w_hat)``
where eq. 1 is a wind-free double integrator (:mod:`mtepp.basis`).

Per robot, per control period:

1. fold the observation into ``w_hat`` and the current IRL interval (``T_s = interval_steps``
   control periods, 0.15 s by default); a closed interval stores the states, the held inputs
   and ``int q dt`` = the harness's cost increment minus the known ``Phi`` of the held inputs;
2. ``online`` mode: every ``refit_every`` seconds run off-policy policy iteration
   (:func:`mtepp.learner.policy_iteration`) on all stored intervals (replay), warm-started;
   deploy the result if it passes the online acceptance check (finite, relative eq.-19 residual
   below ``max_residual``); after ``settle_fits`` accepted refits in a row that change the
   weights by less than ``settle_change``, stop learning and probing (``converged``);
3. act with eq. 15/20, ``U = -phi(1/2 R^-1 B^T dV/dX + n(t))``: the probing signal ``n`` is added
   *inside* ``phi``, so ``|U| <= U_M`` by construction.

Before the first accepted fit it acts with the initial admissible policy, a saturated PD on the
ground frame ``U = -phi(k_p e + k_d g)`` (admissible without knowing the wind because ``g``
uses ``w_hat``).

``episodic`` mode learns in :meth:`reset` from the harness's :class:`~mtepp.interface.Simulator`:
each episode rolls the current policy plus probing noise out from the start, adds its intervals
to the replay buffer, runs policy iteration, and accepts the new weights only if a noise-free
check rollout arrives with a lower declared cost ``int r dt`` (else blends 0.5 / 0.25 with the
current weights, else stops). ``converged`` means: the last accepted update is the fixed point of
policy iteration on its batch (weight change below ``tolerance``) and passed its check rollout.
The run itself then uses the accepted policy, frozen, without probing.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from mtepp.basis import Family, TimeToGoBasis
from mtepp.cost import RunningCost, TimeCost, input_cost, saturation
from mtepp.interface import Observation, Rollout, Simulator
from mtepp.learner import (
    IntervalData,
    PolicyIterationConfig,
    PolicyIterationResult,
    SaturatedPolicyMap,
    policy_iteration,
)
from mtepp.pd import WindEstimator
from mtepp.problem import TeamProblem

__all__ = ["ExactSimulator", "IRLConfig", "IRLConfigError", "IRLController", "run_exact_episode"]

Mode = Literal["online", "episodic"]


class IRLConfigError(ValueError):
    """An IRL controller setting is out of range or inconsistent."""


@dataclass(frozen=True)
class IRLConfig:
    """Settings of :class:`IRLController` (defaults are the documented design).

    Parameters
    ----------
    mode : {"online", "episodic"}
        ``online``: one run, no resets, learns while moving. ``episodic``: learns over
        ``episodes`` simulated episodes first (needs the harness's simulator).
    family, tau_floor, cross_coefficient
        The basis (:class:`mtepp.basis.TimeToGoBasis`).
    control_period : float
        Seconds between actions.
    interval_steps : int
        Control periods per IRL interval (``T_s = interval_steps * control_period``).
    initial_gains : (float, float)
        ``(k_p, k_d)`` of the initial admissible PD on the ground frame.
    probing_amplitude : float
        Amplitude of the probing signal inside ``phi`` (a sum of six sinusoids per axis,
        0.3-3 Hz, random phases from ``rng``).
    warmup, refit_every : float
        Seconds before the first fit and between fits (online).
    settle_fits, settle_change
        Online convergence: that many accepted fits in a row whose policy iteration converged
        (weight change below ``tolerance``) and whose policy differs from the deployed one by a
        relative ``settle_change`` on every stored state (:meth:`_RobotLearner.policy_change`;
        the weights themselves are poorly identified along one trajectory).
    stop_when_settled : bool
        Online: stop learning and probing once converged. Off by default: on the first
        seconds of data the policy can look settled long before the data cover the trip, so
        the learner keeps learning until it is home (sensed: within 1 m and below 0.1 m/s over
        ground for 2 s) and ``converged`` reports the state of the last fits.
    max_residual : float
        Online acceptance: relative residual of eq. 19 above which a fit is rejected.
    stability_horizon : float
        Online acceptance: when the robot's time to go ``tau`` is below this many seconds, also
        require the improved policy (eq. 20) to stabilise the goal of the ground-frame double
        integrator to first order (:meth:`_RobotLearner.locally_stable`; uses only ``B_s``,
        ``R`` and the weights). Fits on a few seconds of data can be consistent with the data
        and still drive the robot away; far from the goal the near-goal law does not act yet
        and later fits (with near-goal data) decide it. ``0`` disables the check.
    ridge, tolerance, max_iterations
        Policy iteration (:class:`mtepp.learner.PolicyIterationConfig`); the paper's 1e-3.
    wind_time_constant : float
        Low-pass of the wind estimate, seconds.
    ground_frame : bool
        Learn in ``(e, V + w_hat)`` (default). ``False`` is the paper's literal coordinates
        ``(e, V)`` (``w_hat = 0``), kept as an ablation: the PD then has the steady offset
        ``(k_d / k_p) W`` and the time-to-go shape is misplaced by the wind.
    time_cost, goal_width
        The declared running cost (:class:`mtepp.cost.RunningCost`); defaults are the paper's.
    episodes, episode_duration, check_duration
        Episodic mode: number of learning episodes and rollout lengths.
    """

    mode: Mode = "online"
    family: Family = "iso2"
    tau_floor: float = 1.0
    cross_coefficient: float = 20.0
    control_period: float = 0.05
    interval_steps: int = 3
    initial_gains: tuple[float, float] = (0.02, 0.4)
    probing_amplitude: float = 0.1
    warmup: float = 1.0
    refit_every: float = 1.0
    settle_fits: int = 3
    settle_change: float = 1e-2
    stop_when_settled: bool = False
    max_residual: float = 0.25
    stability_horizon: float = 10.0
    ridge: float = 1e-6
    tolerance: float = 1e-3
    max_iterations: int = 30
    wind_time_constant: float = 0.1
    ground_frame: bool = True
    time_cost: TimeCost = "team"
    goal_width: float = 1.0
    episodes: int = 2
    episode_duration: float = 50.0
    check_duration: float = 60.0

    def __post_init__(self) -> None:
        if self.mode not in ("online", "episodic"):
            raise IRLConfigError(f"mode must be 'online' or 'episodic'; got {self.mode!r}")
        positive = ("tau_floor", "control_period", "refit_every", "settle_change", "max_residual",
                    "tolerance", "episode_duration", "check_duration", "goal_width")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise IRLConfigError(f"{name} must be a positive number; got {value}")
        for name in ("probing_amplitude", "warmup", "ridge", "wind_time_constant",
                     "stability_horizon"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise IRLConfigError(f"{name} must be >= 0; got {value}")
        for name in ("interval_steps", "settle_fits", "max_iterations", "episodes"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise IRLConfigError(f"{name} must be a positive integer; got {value}")
        kp, kd = self.initial_gains
        if not (kp > 0 and kd > 0):
            raise IRLConfigError(
                f"initial_gains (k_p, k_d) must be positive; got {self.initial_gains}"
            )

    @property
    def interval(self) -> float:
        """``T_s`` in seconds."""
        return self.interval_steps * self.control_period


class _Probe:
    """Sum of six sinusoids per axis with random frequencies and phases."""

    def __init__(self, amplitude: float, rng: np.random.Generator, n_robots: int) -> None:
        self.amplitude = amplitude
        self.freq = rng.uniform(0.3, 3.0, size=(6, n_robots, 2))
        self.phase = rng.uniform(0.0, 2 * np.pi, size=(6, n_robots, 2))

    def __call__(self, t: float) -> np.ndarray:
        if self.amplitude == 0:
            return np.zeros(self.freq.shape[1:])
        waves = np.sin(2 * np.pi * self.freq * t + self.phase).sum(axis=0)
        return self.amplitude * waves / np.sqrt(3.0)


class _RobotLearner:
    """One robot's basis, policy, replay buffer and policy-iteration state."""

    def __init__(self, problem: TeamProblem, index: int, config: IRLConfig) -> None:
        self.config = config
        self.index = index
        gain = problem.input_gain[index]
        self.bound = problem.input_bound[index]
        self.weight = problem.input_weight[index]
        self.goal = problem.goals[index]
        self.basis = TimeToGoBasis(
            family=config.family, tau_floor=config.tau_floor, rho=problem.rho,
            energy_weight=float(np.mean(self.weight / gain**2)),
            cross_coefficient=config.cross_coefficient,
        )
        self.input_matrix = np.vstack([np.zeros((2, 2)), np.diag(gain)])
        self.policy_map = SaturatedPolicyMap(self.bound, self.weight)
        self.pi_config = PolicyIterationConfig(
            ridge=config.ridge, tolerance=config.tolerance, max_iterations=config.max_iterations
        )
        self.weights: np.ndarray | None = None
        self.time_to_go_now = np.inf
        self.states: list[np.ndarray] = []
        self.inputs: list[np.ndarray] = []
        self.costs: list[float] = []
        self.last: PolicyIterationResult | None = None

    # -- policies --------------------------------------------------------------------
    def pd_argument(self, z: np.ndarray) -> np.ndarray:
        kp, kd = self.config.initial_gains
        return -(kp * z[:, :2] + kd * z[:, 2:])

    def initial_policy(self, z: np.ndarray) -> np.ndarray:
        """The admissible PD on the ground frame, ``(N, 4) -> (N, 2)``."""
        return saturation(self.pd_argument(z), self.bound)

    def argument(self, z: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
        """The argument of ``phi`` in eq. 15/20 (or of the PD), ``(N, 2)``."""
        if weights is None:
            return self.pd_argument(z)
        _, grad = self.basis.evaluate(z)
        b_grad = np.einsum("nkd,du,k->nu", grad, self.input_matrix, weights)
        return -0.5 * b_grad / self.weight

    def policy_change(self, old: np.ndarray, new: np.ndarray) -> float:
        """Relative change of the argument of ``phi`` in eq. 20 over the stored states.

        ``max |xi_new - xi_old| / max(max |xi_old|, U_M)``, with ``xi = 1/2 R^-1 B^T dV/dX``;
        measured before the saturation, which would hide changes where ``|U| = U_M``.
        """
        z = np.array(self.states)[:, 0]
        xi_old, xi_new = self.argument(z, old), self.argument(z, new)
        scale = max(float(np.max(np.abs(xi_old))), float(np.max(self.bound)))
        return float(np.max(np.abs(xi_new - xi_old)) / scale)

    def locally_stable(self, weights: np.ndarray) -> bool:
        """Does eq. 20 with ``weights`` stabilise the goal of ``de/dt = g, dg/dt = B_s U``?

        Near the goal ``V ~ const + tau_0 v^T M v`` (``v = (e/tau_0^2, g/tau_0)``,
        :meth:`~mtepp.basis.TimeToGoBasis.local_form`), so to first order
        ``U = -R^-1 B_s (M_ge e / tau_0^2 + M_gg g / tau_0)``; the test is that the linear
        closed loop has all eigenvalues in the open left half plane.
        """
        form = self.basis.local_form(weights)
        tau0 = self.basis.tau_floor
        b_s = np.diag(self.input_matrix[2:])
        acceleration = (b_s**2 / self.weight)[:, None]  # dg/dt = -B_s R^-1 B_s (...)
        kp = acceleration * form[2:, :2] / tau0**2
        kd = acceleration * form[2:, 2:] / tau0
        closed = np.block([[np.zeros((2, 2)), np.eye(2)], [-kp, -kd]])
        return bool(np.max(np.linalg.eigvals(closed).real) < 0)

    # -- data ------------------------------------------------------------------------
    def add_interval(self, states: np.ndarray, inputs: np.ndarray, state_cost: float) -> None:
        if np.all(np.isfinite(states)) and np.all(np.isfinite(inputs)) and np.isfinite(state_cost):
            self.states.append(states)
            self.inputs.append(inputs)
            self.costs.append(float(state_cost))

    def data(self) -> IntervalData:
        return IntervalData(np.array(self.states), np.array(self.inputs), np.array(self.costs),
                            step=self.config.control_period)

    def fit(self) -> PolicyIterationResult:
        self.last = policy_iteration(
            self.basis, self.input_matrix, self.policy_map, self.data(),
            initial_weights=self.weights, initial_policy=self.initial_policy,
            config=self.pi_config,
        )
        return self.last


def _ground_frame(positions: np.ndarray, velocities: np.ndarray, wind: np.ndarray,
                  goals: np.ndarray) -> np.ndarray:
    """``z = (L - L_f, V + w_hat)`` per robot, ``(n_robots, 4)``."""
    return np.concatenate([positions - goals, velocities + wind], axis=1)


def _wind_track(rollout: Rollout, time_constant: float) -> np.ndarray:
    """The learner's own wind estimate along a rollout, ``(n_steps + 1, n_robots, 2)``."""
    estimator = WindEstimator(time_constant=time_constant)
    out = np.zeros_like(rollout.positions)
    for k, t in enumerate(rollout.times):
        obs = Observation(float(t), rollout.positions[k], rollout.velocities[k],
                          float(rollout.cost_integrals[k]))
        out[k] = estimator.update(obs)
    return out


class IRLController:
    """The IRL planner of the paper for each robot (implements :class:`mtepp.interface.Controller`).

    Parameters
    ----------
    config : IRLConfig, optional
        All settings; keyword overrides of single fields via ``IRLController(mode="episodic")``.
    **overrides
        Fields of :class:`IRLConfig` (validated there; an unknown name is an error). As the
        CLI passes it, ``episodes=None`` means online mode and ``episodes=K`` (without an
        explicit ``mode``) means episodic mode with ``K`` episodes.

    Notes
    -----
    Each robot learns its own value (per-robot decomposition); with one robot this is exactly
    the paper's cost (eq. 4). With several robots the declared time cost is forced to
    ``"per-robot"`` and collisions are not yet part of the learned value (issue 4).
    """

    name = "irl"

    def __init__(self, config: IRLConfig | None = None, **overrides: object) -> None:
        base = config or IRLConfig()
        if "episodes" in overrides:
            if overrides["episodes"] is None:
                del overrides["episodes"]
            else:
                overrides.setdefault("mode", "episodic")
        unknown = set(overrides) - set(IRLConfig.__dataclass_fields__)
        if unknown:
            raise IRLConfigError(
                f"unknown IRLController settings {sorted(unknown)}; valid: "
                f"{sorted(IRLConfig.__dataclass_fields__)}"
            )
        self.config = replace(base, **overrides) if overrides else base
        self.control_period = self.config.control_period
        self.running_cost: RunningCost | None = None
        self._loaded_state: dict[str, object] | None = None

    # -- learn once, reuse (Monte Carlo suites) -------------------------------------------
    def export_state(self) -> dict[str, object]:
        """What learning produced, JSON-ready: each robot's weights and the learner's report.

        :meth:`load_state` on a fresh controller with the same config reuses it, so a suite
        learns once (episodic mode) and every run starts from the learned policy.
        """
        if not hasattr(self, "robots"):
            raise IRLConfigError("export_state() before reset(): nothing has been learned yet")
        return {
            "weights": [None if r.weights is None else r.weights.tolist() for r in self.robots],
            "converged": bool(self.converged),
            "reason": self.reason,
            "iterations": int(self.iterations),
            "weight_change": float(self.weight_change),
            "learning_wall_time_s": float(self.learning_wall),
        }

    def load_state(self, state: dict[str, object]) -> None:
        """Use a state from :meth:`export_state` instead of learning at the next ``reset``."""
        weights = state.get("weights") if isinstance(state, dict) else None
        if not isinstance(weights, list):
            raise IRLConfigError(
                "load_state needs the dict export_state() returned (with a 'weights' list); "
                f"got {type(state).__name__}"
            )
        self._loaded_state = dict(state)

    def learner_settings(self) -> dict[str, object]:
        """Every setting that changes what is learned (the key of a suite's policy cache)."""
        return {"class": type(self).__name__, **vars(self.config)}

    def _apply_state(self, state: dict[str, object]) -> None:
        weights = state["weights"]
        if len(weights) != len(self.robots):
            raise IRLConfigError(
                f"the loaded state has weights for {len(weights)} robots; this problem has "
                f"{len(self.robots)} (relearn for this scenario)"
            )
        for robot, w in zip(self.robots, weights):
            if w is not None and len(w) != robot.basis.n_features:
                raise IRLConfigError(
                    f"the loaded weights have {len(w)} entries; the basis has "
                    f"{robot.basis.n_features} (relearn with these settings)"
                )
            robot.weights = None if w is None else np.asarray(w, dtype=float)
        self.learning = False
        self.converged = bool(state.get("converged", False))
        self.iterations = int(state.get("iterations", 0))
        self.weight_change = float(state.get("weight_change", float("nan")))
        self.learning_wall = 0.0
        self.reason = f"policy loaded from an earlier learning run ({state.get('reason', '')})"
        self._begin_run()

    # -- Controller protocol --------------------------------------------------------------
    def reset(self, problem: TeamProblem, *, rng: np.random.Generator | int | None = None,
              simulator: Simulator | None = None) -> None:
        """Start an episode; in ``episodic`` mode learn from ``simulator`` first."""
        cfg = self.config
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.problem = problem
        n = problem.n_robots
        time_cost = cfg.time_cost if n == 1 else "per-robot"
        self.running_cost = RunningCost.from_problem(problem, time_cost=time_cost,
                                                     goal_width=cfg.goal_width)
        self.robots = [_RobotLearner(problem, i, cfg) for i in range(n)]
        self.probe = _Probe(cfg.probing_amplitude, rng, n)
        self.learning = True
        self.converged = False
        self.reason = "not started"
        self.fits = self.accepted = self.rejected = self.iterations = 0
        self.weight_change = float("nan")
        self.policy_change = float("nan")
        self.converged_at: float | None = None
        self.learning_wall = 0.0
        self._settle = 0
        self._last_fit = -np.inf
        self.check_costs: list[float] = []
        self.history: list[dict[str, object]] = []
        self._begin_run()
        if self._loaded_state is not None:
            self._apply_state(self._loaded_state)
            return
        if cfg.mode == "episodic":
            if simulator is None:
                raise IRLConfigError(
                    "mode='episodic' needs the harness's simulator: run with episodes "
                    "(mtepp run --controller irl --episodes K) or use mode='online'"
                )
            started = wallclock.perf_counter()
            self._learn_episodic(simulator)
            self.learning_wall = wallclock.perf_counter() - started
            self.learning = False
            self._begin_run()

    def _log_fit(self, time: float | None, *, accepted: bool, cost: float | None = None) -> None:
        """One entry of the ``history`` the summary reports (plots and logs draw it)."""
        self.history.append(
            {
                "iteration": len(self.history) + 1,
                "time_s": time,
                "policy_iterations": int(self.iterations),
                "weight_change": float(self.weight_change),
                "accepted": bool(accepted),
                "cost": cost,
            }
        )

    def _begin_run(self) -> None:
        self.estimator = WindEstimator(time_constant=self.config.wind_time_constant)
        self._open: list[list] | None = None  # per robot: [states, inputs, cost0]
        self._prev_obs: Observation | None = None
        self._home_since: float | None = None
        self._probing = self.learning

    def act(self, observation: Observation) -> np.ndarray:
        """Inputs ``(n_robots, 2)`` for the next control period (eq. 15/20, bounded)."""
        cfg = self.config
        wind = self.estimator.update(observation)
        if not cfg.ground_frame:
            wind = np.zeros_like(wind)
        z = _ground_frame(observation.positions, observation.velocities, wind, self.problem.goals)
        if self.learning and cfg.mode == "online":
            home = ((np.linalg.norm(z[:, :2], axis=1) < 1.0)
                    & (np.linalg.norm(z[:, 2:], axis=1) < 0.1))
            self._home_since = (self._home_since if self._home_since is not None else
                                observation.time) if np.all(home) else None
            if self._home_since is not None and observation.time - self._home_since >= 2.0:
                # at rest at the goal the data carry no information: stop learning and probing
                self.learning = self._probing = False
                self.reason = (f"home (sensed) since t={self._home_since:.2f} s, learning "
                               f"stopped; last fit: {self.reason}")
        if self.learning:
            for i, robot in enumerate(self.robots):
                robot.time_to_go_now = float(robot.basis.time_to_go(z[i:i + 1, :2],
                                                                     z[i:i + 1, 2:])[0][0])
            self._record(observation, z)
            if (cfg.mode == "online" and observation.time >= cfg.warmup
                    and observation.time - self._last_fit >= cfg.refit_every - 1e-9
                    and len(self.robots[0].costs) >= 5):
                self._online_fit(observation.time)
        u = self._inputs(z, observation.time, probing=self._probing)
        if self.learning and self._open is not None:
            for i, robot_open in enumerate(self._open):
                robot_open[1].append(u[i].copy())
        self._prev_obs = observation
        return u

    def summary(self) -> dict[str, object]:
        """The JSON ``learner`` block."""
        robots = self.robots if hasattr(self, "robots") else []
        return {
            "mode": self.config.mode,
            "converged": bool(self.converged),
            "reason": self.reason,
            "iterations": int(self.iterations),
            "fits": int(self.fits),
            "accepted": int(self.accepted),
            "rejected": int(self.rejected),
            "weight_change": float(self.weight_change),
            "policy_change": float(self.policy_change),
            "basis": f"time-to-go {self.config.family}, tau_floor {self.config.tau_floor:g} s",
            "basis_size": int(sum(r.basis.n_features for r in robots)),
            "residual": (float(robots[0].last.residual) if robots and robots[0].last else None),
            "converged_at_s": self.converged_at,
            "learning_wall_time_s": self.learning_wall,
            "time_cost": self.running_cost.time_cost if self.running_cost else None,
            "intervals": int(sum(len(r.costs) for r in robots)),
            "weights": [None if r.weights is None else r.weights.tolist() for r in robots],
            "check_costs": list(self.check_costs),
            "history": list(getattr(self, "history", [])),
        }

    # -- internals ------------------------------------------------------------------------
    def _inputs(self, z: np.ndarray, t: float, *, probing: bool,
                weights: list[np.ndarray | None] | None = None) -> np.ndarray:
        u = np.zeros((len(self.robots), 2))
        noise = self.probe(t) if probing else None
        for i, robot in enumerate(self.robots):
            w = robot.weights if weights is None else weights[i]
            arg = robot.argument(z[i:i + 1], w)[0]
            if noise is not None:
                arg = arg + noise[i]
            u[i] = saturation(arg, robot.bound)
        return u

    def _state_cost(self, robot: _RobotLearner, cost0: float, cost1: float,
                    states: np.ndarray, inputs: np.ndarray) -> float:
        """``int q dt`` over an interval for one robot."""
        h = self.config.control_period
        if len(self.robots) == 1:
            energy = input_cost(np.array(inputs), robot.bound, robot.weight).sum() * h
            return cost1 - cost0 - energy
        # several robots: the harness integral is the team's; use the robot's own tanh term
        width = self.running_cost.goal_width if self.running_cost else 1.0
        q = self.problem.rho * np.tanh(np.sum(states[:, :2] ** 2, axis=1) / width**2)
        return float(h * (q[:-1] + q[1:]).sum() / 2)

    def _record(self, observation: Observation, z: np.ndarray) -> None:
        if self._prev_obs is None:
            return  # no wind estimate yet
        m = self.config.interval_steps
        if self._open is not None and len(self._open[0][1]) == m:
            for i, robot in enumerate(self.robots):
                states, inputs, cost0 = self._open[i]
                states.append(z[i].copy())
                s, u = np.array(states), np.array(inputs)
                robot.add_interval(s, u, self._state_cost(robot, cost0, observation.cost_integral,
                                                          s, u))
            self._open = None
        if self._open is None:
            self._open = [[[z[i].copy()], [], observation.cost_integral]
                          for i in range(len(self.robots))]
        else:
            for i in range(len(self.robots)):
                self._open[i][0].append(z[i].copy())

    def _online_fit(self, t: float) -> None:
        started = wallclock.perf_counter()
        self._last_fit = t
        changes = []
        policy_changes = []
        ok_all = True
        converged_all = True
        new = []
        for robot in self.robots:
            res = robot.fit()
            self.fits += 1
            self.iterations += res.iterations
            converged_all &= res.converged
            near = robot.time_to_go_now < self.config.stability_horizon
            ok = bool(np.all(np.isfinite(res.weights)) and res.residual <= self.config.max_residual
                      and (not near or robot.locally_stable(res.weights)))
            ok_all &= ok
            new.append(res.weights)
            if robot.weights is not None:
                changes.append(np.linalg.norm(res.weights - robot.weights)
                               / max(np.linalg.norm(robot.weights), 1e-300))
                policy_changes.append(robot.policy_change(robot.weights, res.weights))
            else:
                changes.append(np.inf)
                policy_changes.append(np.inf)
        if ok_all:
            for robot, w in zip(self.robots, new):
                robot.weights = w
            self.accepted += 1
            self.weight_change = float(max(changes))
            self.policy_change = float(max(policy_changes))
            settled = converged_all and self.policy_change < self.config.settle_change
            self._settle = self._settle + 1 if settled else 0
            self.reason = f"accepted fit at t={t:.2f} s"
            self._log_fit(t, accepted=True)
            self.converged = self._settle >= self.config.settle_fits
            if self.converged:
                if self.converged_at is None:
                    self.converged_at = float(t)
                self.reason = (f"converged at t={t:.2f} s: {self._settle} accepted fits in a row "
                               f"with policy iteration converged and a relative policy change "
                               f"below {self.config.settle_change:g}")
                if self.config.stop_when_settled:
                    self.learning = self._probing = False
                    self.reason += "; learning stopped"
            else:
                self.converged_at = None
        else:
            self.rejected += 1
            self._settle = 0
            self.converged = False
            self.converged_at = None
            worst = max(r.last.residual for r in self.robots if r.last)
            self.reason = f"fit rejected at t={t:.2f} s (residual {worst:.3f})"
            self._log_fit(t, accepted=False)
        self.learning_wall += wallclock.perf_counter() - started

    # -- episodic -------------------------------------------------------------------------
    def _policy_callable(self, weights: list[np.ndarray | None], *, probing: bool):
        estimator = WindEstimator(time_constant=self.config.wind_time_constant)

        def policy(observation: Observation) -> np.ndarray:
            wind = estimator.update(observation)
            if not self.config.ground_frame:
                wind = np.zeros_like(wind)
            z = _ground_frame(observation.positions, observation.velocities, wind,
                              self.problem.goals)
            return self._inputs(z, observation.time, probing=probing, weights=weights)

        return policy

    def _rollout(self, simulator: Simulator, weights, *, probing: bool, duration: float
                 ) -> Rollout:
        return simulator.rollout(self._policy_callable(weights, probing=probing),
                                 duration=duration, control_period=self.control_period,
                                 running_cost=self.running_cost)

    def _add_rollout(self, rollout: Rollout) -> None:
        m = self.config.interval_steps
        wind = _wind_track(rollout, self.config.wind_time_constant)
        if not self.config.ground_frame:
            wind = np.zeros_like(wind)
        for i, robot in enumerate(self.robots):
            z = np.concatenate([rollout.positions[:, i] - self.problem.goals[i],
                                rollout.velocities[:, i] + wind[:, i]], axis=1)
            for start in range(1, len(rollout.times) - m, m):
                s = z[start:start + m + 1]
                u = rollout.inputs[start:start + m, i]
                cost = self._state_cost(robot, rollout.cost_integrals[start],
                                        rollout.cost_integrals[start + m], s, u)
                robot.add_interval(s, u, cost)

    def _check(self, rollout: Rollout) -> tuple[bool, float]:
        """Arrived (sensed: within 1 m, speed over ground < 0.1 m/s at the end) and its cost."""
        h = np.diff(rollout.times)[:, None, None]
        ground = np.diff(rollout.positions, axis=0) / h
        err = np.linalg.norm(rollout.positions[-1] - self.problem.goals, axis=1)
        ok = bool(np.all(err < 1.0) and np.all(np.linalg.norm(ground[-1], axis=1) < 0.1))
        return ok, float(rollout.cost_integrals[-1] - rollout.cost_integrals[0])

    def _learn_episodic(self, simulator: Simulator) -> None:
        cfg = self.config
        weights: list[np.ndarray | None] = [None] * len(self.robots)
        # The initial PD is admissible but slow; it is not checked: the first candidate only
        # has to arrive within check_duration, later ones must also lower the check cost.
        best = np.inf
        self.reason = "no episode run"
        for episode in range(cfg.episodes):
            self._add_rollout(self._rollout(simulator, weights, probing=True,
                                            duration=cfg.episode_duration))
            results = [robot.fit() for robot in self.robots]
            self.fits += len(results)
            self.iterations += sum(r.iterations for r in results)
            candidate = [r.weights for r in results]
            accepted = False
            for alpha in (1.0, 0.5, 0.25):
                if alpha < 1 and weights[0] is None:
                    break
                trial = [c if w is None else (1 - alpha) * w + alpha * c
                         for w, c in zip(weights, candidate)]
                ok, cost = self._check(self._rollout(simulator, trial, probing=False,
                                                     duration=cfg.check_duration))
                self.check_costs.append(cost)
                if ok and cost <= best:
                    accepted = True
                    break
            if not accepted:
                self.rejected += 1
                self._log_fit(None, accepted=False, cost=float(cost))
                self.reason = (f"episode {episode + 1}: no candidate passed the check rollout "
                               f"(arrive and lower cost than {best:.3f}); kept the last policy"
                               + (" (converged, accepted earlier)" if self.converged else ""))
                break
            self.accepted += 1
            change = (np.inf if weights[0] is None else
                      max(np.linalg.norm(t - w) / np.linalg.norm(w)
                          for t, w in zip(trial, weights)))
            weights, best = trial, cost
            for robot, w in zip(self.robots, weights):
                robot.weights = w
            self.weight_change = float(change)
            self._log_fit(None, accepted=True, cost=float(cost))
            # the stopping rule of issue 3: policy iteration converged (weight change below
            # the tolerance) and the improved policy passed the check rollout
            self.converged = alpha == 1.0 and all(r.converged for r in results)
            state = ("policy iteration converged and the check rollout passed"
                     if self.converged else "accepted a blended or unconverged update")
            self.reason = (f"episode {episode + 1}: {state} (check cost {cost:.3f}, change "
                           f"from the previous episode {change:.2e})")
            if change < cfg.settle_change:
                self.reason += f"; stopped: change < {cfg.settle_change:g}"
                break


# ------------------------------------------------------------------------------------------
# A closed-form world of eq. 1 for tests and benchmarks (the wind is the world's, never the
# controller's). The harness's MuJoCo world is the product; this one is exact and fast.
class ExactSimulator:
    """Episodes of eq. 1 with ``A_s = E_s = I`` under held inputs, solved in closed form.

    ``L(t+h) = L + (V + W) h + B_s U h^2 / 2``, ``V(t+h) = V + B_s U h``; the running cost is
    integrated by Simpson's rule on ``substeps`` points per control period. Implements
    :class:`mtepp.interface.Simulator`.

    Parameters
    ----------
    problem : TeamProblem
    wind : callable or (2,) array
        Constant wind, or ``wind(t) -> (2,)`` (held per control period: a gust model).
    substeps : int
    """

    def __init__(self, problem: TeamProblem, wind, *, substeps: int = 10) -> None:
        self.problem = problem
        if callable(wind):
            self.wind = wind
        else:
            constant = np.asarray(wind, dtype=float)
            self.wind = lambda t: constant
        self.substeps = int(substeps)

    def rollout(self, policy, *, duration: float, control_period: float,
                running_cost: RunningCost, positions: np.ndarray | None = None,
                velocities: np.ndarray | None = None) -> Rollout:
        """Run ``policy`` (``Observation -> (n, 2)``) for ``duration`` seconds."""
        p = self.problem
        n_steps = int(round(duration / control_period))
        h = control_period
        L = np.array(p.starts if positions is None else positions, dtype=float)
        V = np.zeros_like(L) if velocities is None else np.array(velocities, dtype=float)
        s = np.linspace(0.0, h, 2 * self.substeps + 1)
        simpson = np.ones(len(s))
        simpson[1:-1:2], simpson[2:-1:2] = 4, 2
        simpson *= h / (6 * self.substeps)
        times = np.arange(n_steps + 1) * h
        pos = np.zeros((n_steps + 1, *L.shape))
        vel = np.zeros_like(pos)
        inputs = np.zeros((n_steps, *L.shape))
        costs = np.zeros(n_steps + 1)
        pos[0], vel[0] = L, V
        for k in range(n_steps):
            obs = Observation(float(times[k]), L.copy(), V.copy(), float(costs[k]))
            u = np.clip(np.asarray(policy(obs), dtype=float), -p.input_bound, p.input_bound)
            a = p.input_gain * u
            w = np.asarray(self.wind(times[k]), dtype=float)
            ss = s[:, None, None]
            path = L[None] + (V + w)[None] * ss + 0.5 * a[None] * ss**2
            r = running_cost(path, np.broadcast_to(u, path.shape))
            costs[k + 1] = costs[k] + float(simpson @ r)
            L = L + (V + w) * h + 0.5 * a * h * h
            V = V + a * h
            pos[k + 1], vel[k + 1], inputs[k] = L, V, u
        return Rollout(times, pos, vel, inputs, costs)


def run_exact_episode(problem: TeamProblem, controller, wind, *, duration: float = 80.0,
                      rng: int | np.random.Generator | None = None, episodic: bool = False,
                      substeps: int = 10) -> dict[str, object]:
    """Run ``controller`` in :class:`ExactSimulator` like the harness's ``run_episode``.

    Returns a dict with ``arrival_times`` (held within 1 m and below 0.1 m/s over ground to the
    end, ``nan`` if never), ``J`` (per robot: ``int_0^{T_i} (rho + U^T P U) dt``), ``max_abs_u``,
    ``wall_time_s`` (reset, learning and the run) and ``learner`` (``summary()``).
    """
    started = wallclock.perf_counter()
    sim = ExactSimulator(problem, wind, substeps=substeps)
    learning_world = ExactSimulator(problem, wind, substeps=substeps) if episodic else None
    controller.reset(problem, rng=np.random.default_rng(rng), simulator=learning_world)
    roll = sim.rollout(controller.act, duration=duration, control_period=controller.control_period,
                       running_cost=controller.running_cost)
    wall = wallclock.perf_counter() - started
    h = controller.control_period
    wind_path = np.array([np.asarray(sim.wind(t), float) for t in roll.times[:-1]])
    end_ground = roll.velocities[1:] + wind_path[:, None, :]
    err = np.linalg.norm(roll.positions[1:] - problem.goals, axis=2)
    ok = (err <= 1.0) & (np.linalg.norm(end_ground, axis=2) < 0.1)
    n = problem.n_robots
    arrival = np.full(n, np.nan)
    J = np.full(n, np.nan)
    power = np.sum(problem.energy_weight * roll.inputs**2, axis=2)
    for i in range(n):
        if ok[-1, i]:
            bad = np.nonzero(~ok[:, i])[0]
            k = -1 if len(bad) == 0 else bad[-1]  # ok[k] is the state at times[k + 1]
            arrival[i] = roll.times[k + 1]
            J[i] = problem.rho * arrival[i] + power[:k + 1, i].sum() * h
    return {"arrival_times": arrival, "J": J, "max_abs_u": float(np.abs(roll.inputs).max()),
            "wall_time_s": wall, "learner": controller.summary(), "rollout": roll}
