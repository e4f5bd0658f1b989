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

The controller is this module, a thin composition of: its settings (:mod:`mtepp.irl.config`),
the data recorded as arrays over robots (:mod:`mtepp.irl.intervals`), the team's learning state,
fits and acceptance rule (:mod:`mtepp.irl.learning`, each robot's learner in
:mod:`mtepp.irl.robot`), the input law (:mod:`mtepp.irl.input_law`), the sensed arrival rules
(:mod:`mtepp.irl.arrival`) and episodic learning (:mod:`mtepp.irl.episodic`). The exact numpy
world of eq. 1 that tests and benchmarks run it in is :mod:`mtepp.exact_world`.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import replace

import numpy as np

from mtepp.cost import RunningCost
from mtepp.estimation.kalman import KalmanWindConfig, KalmanWindEstimator
from mtepp.estimation.observer import DisturbanceObserver, DisturbanceObserverConfig
from mtepp.estimation.wind import WindEstimate, WindEstimator
from mtepp.exact_world import ExactSimulator, run_exact_episode
from mtepp.interface import ControllerReport, EpisodeSetup, Observation, Simulator
from mtepp.irl.arrival import Arrival
from mtepp.irl.batched import BatchedIRL
from mtepp.irl.config import IRLConfig, IRLConfigError, TeamConfig
from mtepp.irl.episodic import learn_episodic
from mtepp.irl.input_law import InputLaw
from mtepp.irl.intervals import IntervalRecorder
from mtepp.irl.learning import TeamLearner
from mtepp.irl.report import learner_report
from mtepp.irl.robot import _ground_frame, _Probe, _RobotLearner
from mtepp.irl.shares import time_shares
from mtepp.irl.state import apply_state, export_state
from mtepp.problem import TeamProblem

__all__ = ["ExactSimulator", "IRLConfig", "IRLConfigError", "IRLController", "run_exact_episode"]


class IRLController:
    """The IRL planner of the paper for each robot (implements :class:`mtepp.interface.Controller`).

    Parameters
    ----------
    config : IRLConfig, optional
        All settings; keyword overrides of single fields via ``IRLController(mode="episodic")``.
    team : TeamConfig, optional
        The team's settings (:class:`mtepp.irl.team.TeamIRLController` passes them): the pair
        term, the time accounting, the safety filter and the acceptance rule. ``None``: every
        robot alone (no pair term), all-or-nothing acceptance.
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

    def __init__(
        self,
        config: IRLConfig | None = None,
        *,
        team: TeamConfig | None = None,
        **overrides: object,
    ) -> None:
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
        self.team = team
        self.control_period = self.config.control_period
        self.running_cost: RunningCost | None = None
        self._loaded_state: dict[str, object] | None = None

    # -- the learner's state, read and set by name ----------------------------------------
    @property
    def robots(self) -> list[_RobotLearner]:
        """Each robot's learner (after :meth:`reset`)."""
        return self.learner.robots

    @property
    def reason(self) -> str:
        """Why the learner is where it is (the summary's ``reason``)."""
        return self.learner.reason

    @reason.setter
    def reason(self, value: str) -> None:
        self.learner.reason = value

    @property
    def converged(self) -> bool:
        """Whether learning converged (the summary's ``converged``)."""
        return self.learner.converged

    @converged.setter
    def converged(self, value: bool) -> None:
        self.learner.converged = bool(value)

    @property
    def parked_at(self) -> list[float | None]:
        """When each robot parked (``None``: not parked), seconds."""
        return self.arrival.parked_at

    # -- learn once, reuse (Monte Carlo suites) -------------------------------------------
    def export_state(self) -> dict[str, object]:
        """What learning produced, JSON-ready: each robot's weights and the learner's report.

        :meth:`load_state` on a fresh controller with the same config reuses it, so a suite
        learns once (episodic mode) and every run starts from the learned policy.
        """
        return export_state(self)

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
        apply_state(self, state)
        self.learning = False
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
        team = self.team
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.problem = problem
        n = problem.n_robots
        accounting = team.time_accounting if team is not None and n > 1 else "per-robot"
        time_cost = cfg.time_cost if n == 1 else accounting
        self.running_cost = RunningCost.from_problem(
            problem, time_cost=time_cost, goal_width=cfg.goal_width
        )
        self.learner = TeamLearner(
            problem, cfg, per_robot=team is not None and team.per_robot_acceptance
        )
        amplitude = cfg.probing_amplitude if cfg.mode == "online" else cfg.episode_probing_amplitude
        probe = _Probe(amplitude, rng, n, sines=cfg.probe_sines, band=cfg.probe_band)
        self.law = InputLaw(
            problem,
            self.learner.robots,
            self.learner.table,
            probe,
            initial_gains=cfg.initial_gains,
            park_gain=cfg.park_gain,
            park_damping=cfg.park_damping,
            pair=None if team is None else team.pair,
            safety_filter=None if team is None else team.safety_filter,
            control_period=cfg.control_period,
            team_product=team is not None,
            tree_above=32 if team is None else team.tree_above,
            obstacle=None if team is None else team.obstacle_term,
            wall=None if team is None else team.wall_barrier,
            bottleneck=None if team is None else team.bottleneck,
            stop_barrier=None if team is None else team.stop_barrier,
        )
        self.learning = cfg.learn
        self.check_costs: list[float] = []
        self.team_time: float | None = None
        shares = accounting == "team"
        # online: the shares wait for the first wind estimate (third observation); episodic
        # learning starts at once, so its shares come from the geometry alone (wind unknown)
        self._pending_shares = shares and cfg.mode == "online"
        if shares and cfg.mode == "episodic":  # the state costs' shares; the bases keep rho
            self._set_shares(
                problem.starts - problem.goals, np.zeros_like(problem.starts), rebuild=False
            )
        self._begin_run()
        if self._loaded_state is not None:
            self._apply_state(self._loaded_state)
        elif cfg.mode == "episodic" and cfg.learn:
            if simulator is None:
                raise IRLConfigError(
                    "mode='episodic' needs the harness's simulator: run with episodes "
                    "(mtepp run --controller irl --episodes K) or use mode='online'"
                )
            started = wallclock.perf_counter()
            learn_episodic(self, simulator)
            self.learner.learning_wall = wallclock.perf_counter() - started
            self.learning = False
            self._begin_run()
        self.law.reset_counts()
        return EpisodeSetup(self.control_period, self.running_cost)

    def _set_shares(self, errors: np.ndarray, ground: np.ndarray, *, rebuild: bool = True) -> None:
        """Team accounting: each robot's share of ``rho`` (:func:`mtepp.irl.shares.time_shares`)
        weighs its recorded time cost and (``rebuild``) becomes its basis's time weight; a nominal
        prior not yet refitted follows it.
        """
        team = self.team
        shares, self.team_time = time_shares(
            self.problem,
            errors,
            ground,
            self.config.cross_coefficient,
            bracket=team.share_bracket,
            bisections=team.share_bisections,
            floor=team.share_floor,
        )
        self.learner.time_shares = shares
        if not rebuild:
            return
        for robot, share in zip(self.robots, shares):
            robot.basis = replace(robot.basis, rho=float(self.problem.rho * share))
            if (
                robot.prior is not None
                and robot.weights is not None
                and np.array_equal(robot.weights, robot.prior)
            ):  # the nominal prior, not yet refitted
                robot.set_prior(robot.basis.nominal_weights())
        self.law.update_bases()

    def _new_observer(self) -> DisturbanceObserver | None:
        if not self.config.disturbance_observer:
            return None
        config = DisturbanceObserverConfig(time_constant=self.config.observer_time_constant)
        return DisturbanceObserver(self.problem.input_gain, config=config)

    def _new_wind_estimator(self) -> WindEstimate:
        """The learner's wind estimate (``IRLConfig.wind_estimate``)."""
        cfg = self.config
        if cfg.wind_estimate == "difference":
            return WindEstimator(time_constant=cfg.wind_time_constant)
        position_noise, velocity_noise = cfg.wind_noise_floor
        config = KalmanWindConfig(
            wind_drift=cfg.wind_drift,
            acceleration_noise=cfg.wind_acceleration_noise,
            position_noise=position_noise,
            velocity_noise=velocity_noise,
            noise_window=cfg.wind_noise_window,
        )
        return KalmanWindEstimator(
            self.problem.input_gain, control_period=cfg.control_period, config=config
        )

    def _filtered_state(self) -> bool:
        """Whether ``z`` reads the Kalman filter's ``L``, ``V`` (``IRLConfig.state_estimate``)."""
        return self.config.state_estimate in ("auto", "filtered") and isinstance(
            self.estimator, KalmanWindEstimator
        )

    def _state_estimate(self, observation: Observation) -> tuple[np.ndarray, np.ndarray]:
        """The positions and velocities of ``z`` (after the estimator's update)."""
        if self._filtered_state():
            return self.estimator.positions, self.estimator.velocities
        return observation.positions, observation.velocities

    def _goal_width(self) -> float:
        return self.running_cost.goal_width if self.running_cost else 1.0

    def _begin_run(self) -> None:
        n = self.problem.n_robots
        self.estimator = self._new_wind_estimator()
        self.observer = self._new_observer()
        self.recorder = IntervalRecorder(n, self.config.interval_steps)
        self.arrival = Arrival(n, self.config)
        self.law.parked = self.arrival.parked
        self._applied: np.ndarray | None = None  # the input held since the last observation
        self._prev_obs: Observation | None = None
        self._prev_wind: np.ndarray | None = None
        self._z_now: np.ndarray | None = None
        self._probing = self.learning

    def act(self, observation: Observation) -> np.ndarray:
        """Inputs ``(n_robots, 2)`` for the next control period (eq. 15/20, bounded)."""
        return self._after_sense(observation, self._sense(observation))

    @staticmethod
    def batch(controllers: list[IRLController]) -> BatchedIRL | None:
        """One actor for the runs of a lockstep batch (:class:`mtepp.irl.batched.BatchedIRL`,
        each run's inputs as alone), or ``None`` for settings it cannot batch exactly, and for
        a subclass with its own ``act`` (it acts run by run).
        """
        if not controllers or type(controllers[0]).act is not IRLController.act:
            return None
        return BatchedIRL.make(controllers)

    # -- the phases of act (mtepp.irl.batched calls them for many runs) -------------------
    def _after_sense(self, observation: Observation, z: np.ndarray) -> np.ndarray:
        """:meth:`act` after :meth:`_sense` gave ``z``."""
        tau = psi = grad = None  # the shared basis at z, for the learner and the inputs alike
        if self.learning and self.law.shared:
            tau, psi, grad = self.robots[0].basis.evaluate_with_time(z)
        if self.learning:
            self._learn(observation, z, tau=tau, psi=psi)
        u = self.law(z, observation.time, probing=self._probing, grad=grad)
        return self._applying(u, observation)

    def _sense(self, observation: Observation) -> np.ndarray:
        """Fold ``observation`` into the estimates, the recorder's last input and the arrival
        rules; return the ground-frame state ``z`` ``(n_robots, 4)``.
        """
        self._sense_shares(observation)
        return self._sense_wind(observation, self.estimator.update(observation))

    def _sense_shares(self, observation: Observation) -> None:
        """The first part of :meth:`_sense`, before the wind estimate's update: team time
        shares once the first wind estimate is there.
        """
        if not self._pending_shares or self._prev_obs is None:
            return
        estimate = self.estimator.estimate
        if estimate is not None and np.any(estimate):
            self._set_shares(
                observation.positions - self.problem.goals, observation.velocities + estimate
            )
            self._pending_shares = False

    def _sense_wind(
        self,
        observation: Observation,
        wind: np.ndarray,
        *,
        observed: bool = False,
        filtered: tuple[np.ndarray, np.ndarray] | None = None,
        arrive: bool = True,
    ) -> np.ndarray:
        """The rest of :meth:`_sense`, with ``wind`` the estimator's update for
        ``observation``; ``observed``: the disturbance observer has folded it in already;
        ``filtered``: the filter's positions and velocities, if already read
        (:mod:`mtepp.irl.batched` updates the runs' filters and observers in one call each);
        ``arrive=False`` leaves the arrival rules (:meth:`_park`, :meth:`_home`) to the caller.
        """
        cfg = self.config
        problem = self.problem
        t = observation.time
        recorder = self.recorder
        if self.observer is not None:
            if not observed:
                self.observer.update(t, observation.velocities, self._applied)
            if self._applied is not None and recorder.has_input:
                # the period that just ended: record the input the double integrator saw
                recorder.set_last_model_input(self.observer.model_inputs(self._applied))
        if not cfg.ground_frame:
            wind = np.zeros_like(wind)
        if cfg.ground_inputs and self._prev_wind is not None and recorder.has_input:
            # the period that just ended: g = V + w_hat also changed by the change of w_hat
            # (dW/dt of a gust, unmodelled by dg/dt = B_s U); record the input the ground-frame
            # double integrator needed for the g change it saw
            recorder.shift_last_model_input(
                (wind - self._prev_wind) / (problem.input_gain * cfg.control_period)
            )
        self._prev_wind = wind.copy()
        if filtered is not None and self._filtered_state():
            positions, velocities = filtered
        else:
            positions, velocities = self._state_estimate(observation)
        z = _ground_frame(positions, velocities, wind, problem.goals)
        self._z_now = z
        if arrive:
            self._park(t, z)
            if self._homing():
                self._home(t, self.arrival.home(t, z))
        return z

    def _homing(self) -> bool:
        """Whether the team's home test runs now (online, still learning)."""
        return self.learning and self.config.mode == "online"

    def _home(self, t: float, home: bool) -> None:
        """After the home test (:meth:`mtepp.irl.arrival.Arrival.home`) gave ``home``."""
        if home:
            # at rest at the goal the data carry no information: stop learning and probing
            self.learning = self._probing = False
            self.reason = (
                f"home (sensed) since t={self.arrival.home_since:.2f} s, learning "
                f"stopped; last fit: {self.reason}"
            )

    def _learn(
        self,
        observation: Observation,
        z: np.ndarray,
        *,
        tau: np.ndarray | None,
        psi: np.ndarray | None,
    ) -> None:
        """While learning: the time to go, the recorder, and an online refit when due
        (``tau``, ``psi``: the shared basis at ``z``, if the robots share one).
        """
        self._learn_record(observation, z, tau=tau)
        self._learn_refit(observation, z, psi=psi)

    def _learn_record(
        self, observation: Observation, z: np.ndarray, *, tau: np.ndarray | None
    ) -> None:
        """The first part of :meth:`_learn`: the time to go and the recorder."""
        if tau is not None:
            self.learner.time_to_go(z, tau=tau)
        else:
            self.learner.time_to_go(z)
        self._record(observation, z)

    def _refit_due(self, t: float) -> bool:
        """Whether an online refit is due at ``t`` (after :meth:`_learn_record`)."""
        cfg = self.config
        return (
            cfg.mode == "online"
            and t >= cfg.warmup
            and t - self.learner.last_fit >= cfg.refit_every - 1e-9
            and self.learner.buffer.count[0] >= cfg.min_intervals
        )

    def _learn_refit(
        self, observation: Observation, z: np.ndarray, *, psi: np.ndarray | None
    ) -> None:
        """The last part of :meth:`_learn`: an online refit when due (it may stop learning)."""
        t = observation.time
        if self._refit_due(t) and self.learner.refit(t, z, self.arrival.parked, now_features=psi):
            self.learning = self._probing = False

    def _applying(self, u: np.ndarray, observation: Observation) -> np.ndarray:
        """The law's inputs ``u`` after the disturbance observer's compensation, recorded."""
        if self.observer is not None:
            u = self.observer.compensate(u, self.problem.input_bound)  # cancel d_hat
        if self.learning and self.recorder.is_open:
            self.recorder.add_input(u)  # the model input is replaced at the next observation
        self._applied = u
        self.estimator.hold(u)  # the Kalman estimate's input model (differencing ignores it)
        self._prev_obs = observation
        return u

    def summary(self) -> ControllerReport:
        """The JSON ``learner`` block (:func:`mtepp.irl.report.learner_report`)."""
        return learner_report(self)

    # -- internals ------------------------------------------------------------------------
    def _park(self, t: float, z: np.ndarray, *, every: bool | None = None) -> None:
        """The sensed arrival rule (:meth:`mtepp.irl.arrival.Arrival.park`): a parked robot's
        learning and probing stop for the rest of the run (its policy is frozen, whatever the
        wind does); when every robot is parked, learning stops. ``every``: the rule's answer
        (every robot parked), if a batch applied it already (:meth:`Arrival.park_together`).
        """
        cfg = self.config
        if every is None:
            every = self.arrival.park(t, z)
        if every and self.learning:
            self.learning = self._probing = False
            self.reason = (
                f"every robot parked (within {cfg.park_radius:g} m for "
                f"{cfg.park_hold:g} s) by t={t:.2f} s, learning stopped; "
                f"last fit: {self.reason}"
            )

    def _record(self, observation: Observation, z: np.ndarray) -> None:
        """Fold ``z`` into the open interval; a full one closes into the replay buffer."""
        if self._prev_obs is None:
            return  # no wind estimate yet
        recorder = self.recorder
        if recorder.full:
            recorder.add_state(z)
            states, inputs, applied, cost0 = recorder.close()
            costs = self.learner.state_costs(
                np.array([cost0]),
                np.array([observation.cost_integral]),
                states[None],
                applied[None],
                running_cost_width=self._goal_width(),
            )
            self.learner.add(states[None], inputs[None], costs)
        if recorder.is_open:
            recorder.add_state(z)
        else:
            recorder.open(z, observation.cost_integral)
