"""The IRL controller: learns a robot's value function while it moves (online) or over
episodes in a resettable simulator (episodic), wind unknown (eqs. 15-20).

What the controller knows: ``B_s``, ``U_M``, ``R``, ``rho``, the goals and the declared running
cost. What it senses: positions ``L``, own velocities ``V`` (relative to the medium), time, and
the harness's integral of the running cost. It never reads the wind or ``A X + E W``; it
estimates the medium's velocity from its own samples, ``w_hat = dL/dt - V``
(:class:`mtepp.pd.WindEstimator`), and learns in the ground frame ``z = (L - L_f, V + w_hat)``
where eq. 1 is a wind-free double integrator (:mod:`mtepp.irl.basis`).

Per robot, per control period:

1. fold the observation into ``w_hat`` and the current IRL interval (``T_s = interval_steps``
   control periods, 0.15 s by default); a closed interval stores the states, the held inputs
   and ``int q dt`` = the harness's cost increment minus the known ``Phi`` of the held inputs;
2. ``online`` mode: every ``refit_every`` seconds run off-policy policy iteration
   (:func:`mtepp.irl.policy_iteration.policy_iteration`) on all stored intervals (replay),
   warm-started and pulled toward the prior's weights (``prior_ridge``); deploy the result only if
   it passes the online acceptance check (:meth:`mtepp.irl.robot._RobotLearner.vet`: finite,
   relative eq.-19 residual below ``max_residual``, locally stable near the goal, and not predicted
   by the data to cost more than the deployed policy); a robot that is *parked* (within
   ``park_radius`` of its goal for ``park_hold`` s) stops learning and probing and holds its goal;
   after ``settle_fits`` accepted refits in a row that change the weights by less than
   ``settle_change``, stop learning and probing (``converged``);
3. act with eq. 15/20, ``U = -phi(1/2 R^-1 B^T dV/dX + n(t))``: the probing signal ``n`` is added
   *inside* ``phi``, so ``|U| <= U_M`` by construction.

Before the first accepted fit it acts with its prior (``initial_policy``): by default eq. 20
with the basis's nominal weights (from ``B_s``, ``P`` and ``rho``, not the wind), or the
admissible saturated PD on the ground frame ``U = -phi(k_p e + k_d g)`` (admissible without
knowing the wind because ``g`` uses ``w_hat``).

``episodic`` mode learns in :meth:`reset` from the harness's :class:`~mtepp.interface.Simulator`:
each episode rolls the current policy plus probing noise out from the start, adds its intervals
to the replay buffer, runs policy iteration, and accepts the new weights only if a noise-free
check rollout arrives with a lower declared cost ``int r dt`` (else blends 0.5 / 0.25 with the
current weights, else stops). ``converged`` means: the last accepted update is the fixed point of
policy iteration on its batch (weight change below ``tolerance``) and passed its check rollout.
The run itself then uses the accepted policy, frozen, without probing.

The controller is this module; its settings are :mod:`mtepp.irl.config`, each robot's learner
and the probing signal :mod:`mtepp.irl.robot`, and the exact numpy world of eq. 1 that tests and
benchmarks run it in :mod:`mtepp.exact_world`.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import replace

import numpy as np

from mtepp.cost import RunningCost
from mtepp.estimation.observer import DisturbanceObserver, DisturbanceObserverConfig
from mtepp.estimation.wind import WindEstimator
from mtepp.exact_world import ExactSimulator, run_exact_episode
from mtepp.interface import ControllerReport, EpisodeSetup, Observation, Rollout, Simulator
from mtepp.irl.config import IRLConfig, IRLConfigError
from mtepp.irl.robot import _disturbance_track, _ground_frame, _Probe, _RobotLearner, _wind_track
from mtepp.problem import TeamProblem
from mtepp.shapes import input_cost, saturation

__all__ = ["ExactSimulator", "IRLConfig", "IRLConfigError", "IRLController", "run_exact_episode"]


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
    ``"per-robot"`` and collisions are not part of the learned value (the team controller,
    :mod:`mtepp.irl.team`, adds them as a designed pair term).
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
    def reset(
        self,
        problem: TeamProblem,
        *,
        rng: np.random.Generator | int | None = None,
        simulator: Simulator | None = None,
    ) -> EpisodeSetup:
        """Start an episode; in ``episodic`` mode learn from ``simulator`` first."""
        cfg = self.config
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.problem = problem
        n = problem.n_robots
        time_cost = cfg.time_cost if n == 1 else "per-robot"
        self.running_cost = RunningCost.from_problem(
            problem, time_cost=time_cost, goal_width=cfg.goal_width
        )
        self.robots = [_RobotLearner(problem, i, cfg) for i in range(n)]
        if cfg.initial_policy == "nominal":
            for robot in self.robots:
                robot.set_prior(robot.basis.nominal_weights())
        amplitude = cfg.probing_amplitude if cfg.mode == "online" else cfg.episode_probing_amplitude
        self.probe = _Probe(amplitude, rng, n)
        self.learning = cfg.learn
        self.converged = False
        self.reason = "not started" if cfg.learn else f"prior '{cfg.initial_policy}', no learning"
        self.fits = self.accepted = self.rejected = self.iterations = 0
        self.rejections: dict[str, int] = {}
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
            return EpisodeSetup(self.control_period, self.running_cost)
        if cfg.mode == "episodic" and cfg.learn:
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
        return EpisodeSetup(self.control_period, self.running_cost)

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

    def _new_observer(self) -> DisturbanceObserver | None:
        if not self.config.disturbance_observer:
            return None
        config = DisturbanceObserverConfig(time_constant=self.config.observer_time_constant)
        return DisturbanceObserver(self.problem.input_gain, config=config)

    def _begin_run(self) -> None:
        self.estimator = WindEstimator(time_constant=self.config.wind_time_constant)
        self.observer = self._new_observer()
        self._applied: np.ndarray | None = None  # the input held since the last observation
        # per robot: [states, model inputs, cost0, applied inputs]
        self._open: list[list] | None = None
        self._prev_obs: Observation | None = None
        self._prev_wind: np.ndarray | None = None
        self._home_since: float | None = None
        n = self.problem.n_robots
        self._near_since = np.full(n, np.nan)
        self.parked_at: list[float | None] = [None] * n
        self._z_now: np.ndarray | None = None
        self._probing = self.learning

    def act(self, observation: Observation) -> np.ndarray:
        """Inputs ``(n_robots, 2)`` for the next control period (eq. 15/20, bounded)."""
        cfg = self.config
        wind = self.estimator.update(observation)
        if self.observer is not None:
            self.observer.update(observation.time, observation.velocities, self._applied)
            if self._applied is not None and self._open is not None and self._open[0][1]:
                # the period that just ended: record the input the double integrator saw
                model = self.observer.model_inputs(self._applied)
                for i, robot_open in enumerate(self._open):
                    robot_open[1][-1] = model[i].copy()
        if not cfg.ground_frame:
            wind = np.zeros_like(wind)
        if (
            cfg.ground_inputs
            and self._prev_wind is not None
            and self._open is not None
            and self._open[0][1]
        ):
            # the period that just ended: g = V + w_hat also changed by the change of w_hat
            # (dW/dt of a gust, unmodelled by dg/dt = B_s U); record the input the ground-frame
            # double integrator needed for the g change it saw
            shift = (wind - self._prev_wind) / (self.problem.input_gain * cfg.control_period)
            for i, robot_open in enumerate(self._open):
                robot_open[1][-1] = robot_open[1][-1] + shift[i]
        self._prev_wind = wind.copy()
        z = _ground_frame(observation.positions, observation.velocities, wind, self.problem.goals)
        self._z_now = z
        self._park(observation.time, z)
        if self.learning and cfg.mode == "online":
            home = (np.linalg.norm(z[:, :2], axis=1) < 1.0) & (
                np.linalg.norm(z[:, 2:], axis=1) < 0.1
            )
            self._home_since = (
                (self._home_since if self._home_since is not None else observation.time)
                if np.all(home)
                else None
            )
            if self._home_since is not None and observation.time - self._home_since >= 2.0:
                # at rest at the goal the data carry no information: stop learning and probing
                self.learning = self._probing = False
                self.reason = (
                    f"home (sensed) since t={self._home_since:.2f} s, learning "
                    f"stopped; last fit: {self.reason}"
                )
        if self.learning:
            for i, robot in enumerate(self.robots):
                robot.time_to_go_now = float(
                    robot.basis.time_to_go(z[i : i + 1, :2], z[i : i + 1, 2:])[0][0]
                )
            self._record(observation, z)
            if (
                cfg.mode == "online"
                and observation.time >= cfg.warmup
                and observation.time - self._last_fit >= cfg.refit_every - 1e-9
                and len(self.robots[0].costs) >= 5
            ):
                self._online_fit(observation.time)
        u = self._inputs(z, observation.time, probing=self._probing)
        if self.observer is not None:
            u = self.observer.compensate(u, self.problem.input_bound)  # cancel d_hat
        if self.learning and self._open is not None:
            for i, robot_open in enumerate(self._open):
                # the model input is replaced at the next observation (observer on)
                robot_open[1].append(u[i].copy())
                robot_open[3].append(u[i].copy())
        self._applied = u
        self._prev_obs = observation
        return u

    def summary(self) -> ControllerReport:
        """The JSON ``learner`` block."""
        robots = self.robots if hasattr(self, "robots") else []
        details = {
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
            "initial_policy": self.config.initial_policy,
            "learn": bool(self.config.learn),
            "parked_at_s": list(getattr(self, "parked_at", [])),
            "rejections": dict(getattr(self, "rejections", {})),
            "disturbance_observer": self._observer_summary(),
        }
        return ControllerReport(
            mode=self.config.mode,
            converged=bool(self.converged),
            reason=self.reason,
            details=details,
        )

    def _observer_summary(self) -> dict[str, object]:
        observer = getattr(self, "observer", None)
        return {
            "on": bool(self.config.disturbance_observer),
            "time_constant_s": float(self.config.observer_time_constant),
            "mean_abs_d_hat": None if observer is None else float(observer.mean_abs),
            "samples": 0 if observer is None else int(observer.samples),
        }

    # -- internals ------------------------------------------------------------------------
    def _park(self, t: float, z: np.ndarray) -> None:
        """The sensed arrival rule: within ``park_radius`` of the goal for ``park_hold`` s.

        A parked robot's learning and probing stop for the rest of the run (its policy is
        frozen, whatever the wind does); when every robot is parked, learning stops.
        """
        cfg = self.config
        inside = np.linalg.norm(z[:, :2], axis=1) < cfg.park_radius
        since = self._near_since
        since[~inside] = np.nan
        since[inside & np.isnan(since)] = t
        for i, robot in enumerate(self.robots):
            if not robot.parked and inside[i] and t - since[i] >= cfg.park_hold - 1e-9:
                robot.parked = True
                self.parked_at[i] = float(t)
        if self.learning and all(r.parked for r in self.robots):
            self.learning = self._probing = False
            self.reason = (
                f"every robot parked (within {cfg.park_radius:g} m for "
                f"{cfg.park_hold:g} s) by t={t:.2f} s, learning stopped; "
                f"last fit: {self.reason}"
            )

    def _count(self, verdict: str) -> None:
        """Tally one fit's verdict by its kind (the words before any number)."""
        kind = verdict.split(" ")[0] if verdict.startswith(("residual", "predicted")) else verdict
        self.rejections[kind] = self.rejections.get(kind, 0) + 1

    def _noise(self, t: float) -> np.ndarray:
        """The probing signal, zero for parked robots, ``(n_robots, 2)``."""
        noise = self.probe(t)
        parked = np.array([r.parked for r in self.robots])
        if np.any(parked):
            noise = np.where(parked[:, None], 0.0, noise)
        return noise

    def _inputs(
        self,
        z: np.ndarray,
        t: float,
        *,
        probing: bool,
        weights: list[np.ndarray | None] | None = None,
    ) -> np.ndarray:
        u = np.zeros((len(self.robots), 2))
        noise = self._noise(t) if probing else None
        for i, robot in enumerate(self.robots):
            w = robot.weights if weights is None else weights[i]
            arg = robot.argument(z[i : i + 1], w)[0]
            if noise is not None:
                arg = arg + noise[i]
            u[i] = saturation(arg, robot.bound)
        if weights is None:
            u = self._station_keeping(z, u)
        return u

    def _station_keeping(
        self, z: np.ndarray, u: np.ndarray, *, argument: bool = False
    ) -> np.ndarray:
        """Parked robots hold their goal with a critically damped PD on the ground frame,
        ``B_s U = -(omega^2 e + 2 omega g)`` (``omega = park_gain``), saturated: stiffer than
        the time-energy law near the goal, whose gain the gusts' accelerations overcome.
        Rows of unparked robots (and everything when ``park_gain = 0``) are unchanged.
        ``argument=True``: ``u`` is the argument of ``phi`` (team), return arguments.
        """
        omega = self.config.park_gain
        parked = np.array([r.parked for r in self.robots])
        if omega == 0 or not np.any(parked):
            return u
        hold = -(omega**2 * z[:, :2] + 2 * omega * z[:, 2:]) / self.problem.input_gain
        if not argument:
            hold = saturation(hold, self.problem.input_bound)
        return np.where(parked[:, None], hold, u)

    def _state_cost(
        self,
        robot: _RobotLearner,
        cost0: float,
        cost1: float,
        states: np.ndarray,
        inputs: np.ndarray,
    ) -> float:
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
                states, inputs, cost0, applied = self._open[i]
                states.append(z[i].copy())
                s, u = np.array(states), np.array(inputs)
                robot.add_interval(
                    s,
                    u,
                    self._state_cost(robot, cost0, observation.cost_integral, s, np.array(applied)),
                )
            self._open = None
        if self._open is None:
            self._open = [
                [[z[i].copy()], [], observation.cost_integral, []] for i in range(len(self.robots))
            ]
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
        for i, robot in enumerate(self.robots):
            if robot.parked:
                new.append(robot.weights)
                continue
            res = robot.fit()
            self.fits += 1
            self.iterations += res.iterations
            converged_all &= res.converged
            w, why = robot.vet(res, self._z_now[i])
            robot.verdict = why
            self._count(why)
            ok_all &= w is not None
            new.append(w)
            if w is not None and robot.weights is not None:
                changes.append(
                    np.linalg.norm(w - robot.weights) / max(np.linalg.norm(robot.weights), 1e-300)
                )
                policy_changes.append(robot.policy_change(robot.weights, w))
            else:
                changes.append(np.inf)
                policy_changes.append(np.inf)
        if ok_all:
            for robot, w in zip(self.robots, new):
                robot.weights = w
            self.accepted += 1
            self.weight_change = float(max(changes, default=np.nan))
            self.policy_change = float(max(policy_changes, default=np.nan))
            settled = converged_all and self.policy_change < self.config.settle_change
            self._settle = self._settle + 1 if settled else 0
            self.reason = f"accepted fit at t={t:.2f} s"
            self._log_fit(t, accepted=True)
            self.converged = self._settle >= self.config.settle_fits
            if self.converged:
                if self.converged_at is None:
                    self.converged_at = float(t)
                self.reason = (
                    f"converged at t={t:.2f} s: {self._settle} accepted fits in a row "
                    f"with policy iteration converged and a relative policy change "
                    f"below {self.config.settle_change:g}"
                )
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
            why = "; ".join(
                getattr(r, "verdict", "")
                for r in self.robots
                if getattr(r, "verdict", "accepted") != "accepted"
            )
            self.reason = f"fit rejected at t={t:.2f} s ({why})"
            self._log_fit(t, accepted=False)
        self.learning_wall += wallclock.perf_counter() - started

    # -- episodic -------------------------------------------------------------------------
    def _policy_callable(self, weights: list[np.ndarray | None], *, probing: bool):
        estimator = WindEstimator(time_constant=self.config.wind_time_constant)
        observer = self._new_observer()
        applied: list[np.ndarray | None] = [None]

        def policy(observation: Observation) -> np.ndarray:
            wind = estimator.update(observation)
            if not self.config.ground_frame:
                wind = np.zeros_like(wind)
            z = _ground_frame(
                observation.positions, observation.velocities, wind, self.problem.goals
            )
            u = self._inputs(z, observation.time, probing=probing, weights=weights)
            if observer is not None:
                observer.update(observation.time, observation.velocities, applied[0])
                u = observer.compensate(u, self.problem.input_bound)
                applied[0] = u
            return u

        return policy

    def _rollout(self, simulator: Simulator, weights, *, probing: bool, duration: float) -> Rollout:
        return simulator.rollout(
            self._policy_callable(weights, probing=probing),
            duration=duration,
            control_period=self.control_period,
            running_cost=self.running_cost,
        )

    def _add_rollout(self, rollout: Rollout) -> None:
        m = self.config.interval_steps
        wind = _wind_track(rollout, self.config.wind_time_constant)
        if not self.config.ground_frame:
            wind = np.zeros_like(wind)
        observer = self._new_observer()
        model = (
            rollout.inputs if observer is None else _disturbance_track(rollout, observer)
        )  # the inputs the model saw
        if self.config.ground_inputs:  # plus the change of w_hat in g = V + w_hat
            model = model + (
                np.diff(wind, axis=0) / (self.problem.input_gain * self.config.control_period)
            )
        for i, robot in enumerate(self.robots):
            z = np.concatenate(
                [
                    rollout.positions[:, i] - self.problem.goals[i],
                    rollout.velocities[:, i] + wind[:, i],
                ],
                axis=1,
            )
            for start in range(1, len(rollout.times) - m, m):
                s = z[start : start + m + 1]
                u = model[start : start + m, i]
                cost = self._state_cost(
                    robot,
                    rollout.cost_integrals[start],
                    rollout.cost_integrals[start + m],
                    s,
                    rollout.inputs[start : start + m, i],
                )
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
        weights: list[np.ndarray | None] = [r.weights for r in self.robots]  # the prior
        # The initial PD is admissible but slow; it is not checked: the first candidate only
        # has to arrive within check_duration, later ones must also lower the check cost.
        best = np.inf
        self.reason = "no episode run"
        for episode in range(cfg.episodes):
            self._add_rollout(
                self._rollout(simulator, weights, probing=True, duration=cfg.episode_duration)
            )
            results = [robot.fit() for robot in self.robots]
            self.fits += len(results)
            self.iterations += sum(r.iterations for r in results)
            candidate = [r.weights for r in results]
            accepted = False
            for alpha in (1.0, 0.5, 0.25):
                if alpha < 1 and weights[0] is None:
                    break
                trial = [
                    c if w is None else (1 - alpha) * w + alpha * c
                    for w, c in zip(weights, candidate)
                ]
                ok, cost = self._check(
                    self._rollout(simulator, trial, probing=False, duration=cfg.check_duration)
                )
                self.check_costs.append(cost)
                if ok and cost <= best:
                    accepted = True
                    break
            if not accepted:
                self.rejected += 1
                self._log_fit(None, accepted=False, cost=float(cost))
                self.reason = (
                    f"episode {episode + 1}: no candidate passed the check rollout "
                    f"(arrive and lower cost than {best:.3f}); kept the last policy"
                    + (" (converged, accepted earlier)" if self.converged else "")
                )
                break
            self.accepted += 1
            change = (
                np.inf
                if weights[0] is None
                else max(np.linalg.norm(t - w) / np.linalg.norm(w) for t, w in zip(trial, weights))
            )
            weights, best = trial, cost
            for robot, w in zip(self.robots, weights):
                robot.weights = w
            self.weight_change = float(change)
            self._log_fit(None, accepted=True, cost=float(cost))
            # the stopping rule: policy iteration converged (weight change below
            # the tolerance) and the improved policy passed the check rollout
            self.converged = alpha == 1.0 and all(r.converged for r in results)
            state = (
                "policy iteration converged and the check rollout passed"
                if self.converged
                else "accepted a blended or unconverged update"
            )
            self.reason = (
                f"episode {episode + 1}: {state} (check cost {cost:.3f}, change "
                f"from the previous episode {change:.2e})"
            )
            if change < cfg.settle_change:
                self.reason += f"; stopped: change < {cfg.settle_change:g}"
                break
