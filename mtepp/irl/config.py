"""The settings of the IRL controller (:class:`IRLConfig`) and their validation.

A frozen dataclass validated in ``__post_init__``; :class:`mtepp.irl.controller.IRLController` and
its subclass :class:`mtepp.irl.team.TeamIRLController` take one (or keyword overrides of its
fields). The defaults are the documented design (``docs/learner.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mtepp.cost import TimeCost
from mtepp.errors import check_flags
from mtepp.irl.basis import Family
from mtepp.irl.obstacle_term import ObstacleTerm, WallBarrier
from mtepp.irl.pair_term import PairTerm, PairTermError
from mtepp.irl.plan_around import Bottleneck
from mtepp.irl.safety_filter import SafetyFilter
from mtepp.irl.stop_barrier import StopBarrier

__all__ = ["IRLConfig", "IRLConfigError", "TeamConfig"]

Mode = Literal["online", "episodic"]
TimeAccounting = Literal["per-robot", "team"]
InitialPolicy = Literal["pd", "nominal"]
WindEstimate = Literal["kalman", "difference"]
StateEstimate = Literal["auto", "filtered", "sensed"]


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
        The basis (:class:`mtepp.irl.basis.TimeToGoBasis`).
    control_period : float
        Seconds between actions.
    interval_steps : int
        Control periods per IRL interval (``T_s = interval_steps * control_period``).
    initial_policy : {"pd", "nominal"}
        The prior the learner starts from (and that ``learn=False`` deploys frozen). ``"pd"``:
        the saturated PD on the ground frame with ``initial_gains`` (admissible, deliberately
        poor). ``"nominal"``: eq. 20 with the basis's nominal weights
        (:meth:`mtepp.irl.basis.TimeToGoBasis.nominal_weights`), the unconstrained time-energy value
        of the double integrator from the known ``B_s``, ``P`` (hence ``R``) and ``rho``; it does
        not use the wind.
    learn : bool
        ``False`` never fits and never probes: the prior alone (a yardstick for what learning
        adds).
    initial_gains : (float, float)
        ``(k_p, k_d)`` of the initial admissible PD on the ground frame.
    probing_amplitude : float
        Online: amplitude of the probing signal inside ``phi`` (a sum of ``probe_sines``
        sinusoids per axis, frequencies in ``probe_band``, random phases from ``rng``).
        Default 0: on the generated scenarios probing cost more than the excitation bought
        (learned within 1% of its prior on 19 of 24 layouts without it, 8 of 24 with 0.1;
        ``docs/results_random_scenarios.md``); the ridge toward the prior keeps the weights the
        data do not excite at the prior's.
    episode_probing_amplitude : float
        Episodic mode: the probing amplitude of the learning rollouts.
    warmup, refit_every : float
        Seconds before the first fit and between fits (online).
    settle_fits, settle_change
        Online convergence: that many accepted fits in a row whose policy iteration converged
        (weight change below ``tolerance``) and whose policy differs from the deployed one by a
        relative ``settle_change`` on every stored state
        (:meth:`mtepp.irl.robot._RobotLearner.policy_change`; the weights themselves are poorly
        identified along one trajectory).
    stop_when_settled : bool
        Online: stop learning and probing once converged. Off by default: on the first
        seconds of data the policy can look settled long before the data cover the trip, so
        the learner keeps learning until it is home (sensed: within ``home_radius`` and below
        ``home_speed`` over ground for ``home_hold``) and ``converged`` reports the state of
        the last fits.
    max_residual : float
        Online acceptance: relative residual of eq. 19 above which a fit is rejected.
    stability_horizon : float
        Online acceptance: when the robot's time to go ``tau`` is below this many seconds, also
        require the improved policy (eq. 20) to stabilise the goal of the ground-frame double
        integrator to first order (:meth:`mtepp.irl.robot._RobotLearner.locally_stable`; uses
        only ``B_s``, ``R`` and the weights). Fits on a few seconds of data can be consistent
        with the data and still drive the robot away; far from the goal the near-goal law does
        not act yet and later fits (with near-goal data) decide it. ``0`` disables the check.
    prior_ridge : float
        Ridge pulling every fit toward the prior's weights (``initial_policy="nominal"``; with
        the PD prior there are no prior weights and the pull is off):
        :class:`mtepp.irl.policy_iteration.PolicyIterationConfig`. ``0`` disables it.
    trust_region : float
        Online: largest relative change of the policy (:meth:`_RobotLearner.policy_change`)
        one fit may deploy; a larger step is shortened along the line between the deployed
        and the fitted weights (the policy's argument is linear in the weights). ``0``
        disables it.
    cost_acceptance : bool
        Online: deploy a fit only if the data predict it is not worse than the deployed
        policy: both policies are evaluated off-policy (eq. 19) on the stored intervals and the
        fit must not raise the predicted cost to go, averaged over the robot's current state
        and its states of the last ``cost_window`` seconds, by more than ``cost_tolerance``
        (relative). :meth:`mtepp.irl.robot._RobotLearner.predicted_costs`.
    cost_window, cost_tolerance
        See ``cost_acceptance``.
    park_radius, park_hold : float
        The sensed arrival rule (``parked``): a robot whose position has stayed within
        ``park_radius`` metres of its goal for ``park_hold`` seconds is parked; its learning
        and probing stop for the rest of the run (its policy is frozen). No speed condition:
        under gusts the ground speed of a robot held at its goal jitters above any small
        threshold, its position does not.
    park_gain : float
        rad/s: a parked robot holds its goal with the critically damped PD
        ``B_s U = -(park_gain^2 e + 2 park_gain g)`` on the ground frame (saturated, from
        ``B_s`` only), stiffer than the learned law near the goal. ``0`` keeps the learned law.
    park_damping : float
        The damping ratio ``zeta`` of that PD, ``B_s U = -(park_gain^2 e + 2 zeta park_gain g)``
        (``1``: critically damped). Gusts push a held robot through its velocity, so more
        damping holds it closer: with the wind known, 2.5-3 is where the share of gusts that
        carry it beyond 2 m stops falling (``bench/gust_hold.py --park-damping 1 1.5 2 2.5 3
        4``); the price is more input while parked and a larger response to velocity noise.
    ridge, tolerance, max_iterations
        Policy iteration (:class:`mtepp.irl.policy_iteration.PolicyIterationConfig`); the paper's
        1e-3.
    wind_estimate : {"kalman", "difference"}
        How the learner estimates the medium's velocity ``w_hat`` of its ground frame.
        ``"kalman"``: a Kalman filter on eq. 1 with state ``(L, V, W)`` per robot, the applied
        inputs, and the sensor noise estimated online from its innovations
        (:class:`mtepp.estimation.kalman.KalmanWindEstimator`); on clean sensors it is the
        differencing below without its lag, under noisy ones it weighs the sensed velocity
        against the sensed positions. ``"difference"``: the paper's printed form,
        ``w_hat = dL/dt - V`` from consecutive samples, low-passed with
        ``wind_time_constant`` (:class:`mtepp.estimation.wind.WindEstimator`).
    wind_time_constant : float
        ``"difference"``: the low-pass of the wind estimate, seconds.
    wind_drift : float
        ``"kalman"``: m/s per sqrt(s), the root of the density of the wind's random walk (how
        fast the filter lets the wind change).
    wind_acceleration_noise : float
        ``"kalman"``: m/s per sqrt(s), the root of the density of the accelerations the model
        ``dV/dt = B_s U`` does not have (a weaker motor, drag).
    wind_noise_floor : (float, float)
        ``"kalman"``: ``(m, m/s)``, the smallest position and velocity sensor noise standard
        deviations the filter assumes (the estimated ones are never below).
    wind_noise_window : float
        ``"kalman"``: seconds, the time constant of the online sensor-noise estimate; ``0``
        keeps the noise at ``wind_noise_floor``.
    state_estimate : {"auto", "filtered", "sensed"}
        The positions and velocities of the learner's state ``z`` (its policy, pair terms,
        parking and home rules). ``"filtered"``: the Kalman filter's estimates of ``L`` and
        ``V`` (:attr:`mtepp.estimation.kalman.KalmanWindEstimator.positions`), needs
        ``wind_estimate="kalman"``; ``"sensed"``: the observation as it came; ``"auto"``:
        ``"filtered"`` with the Kalman wind estimate, ``"sensed"`` with ``"difference"`` (which
        has no state estimate). The disturbance observer and the first shares read the
        observation either way.
    disturbance_observer : bool
        Estimate the unmodelled acceleration ``d`` in ``dg/dt = B_s U + d`` from the sensed
        velocities and the applied inputs (:class:`mtepp.estimation.observer.DisturbanceObserver`)
        and cancel it in the input, ``U = clip(U_policy - d_hat / B_s, U_M)``; eq. 19 then records
        the input the double integrator needed for the velocity change it saw,
        ``(V_{k+1} - V_k) / (B_s dt)`` (``docs/observer.md``). On by default: under eq. 1
        (``current`` coupling) ``d_hat = 0`` to rounding and nothing changes.
    observer_time_constant : float
        Seconds, the observer's low-pass.
    ground_frame : bool
        Learn in ``(e, V + w_hat)`` (default). ``False`` is the paper's literal coordinates
        ``(e, V)`` (``w_hat = 0``), kept as an ablation: the PD then has the steady offset
        ``(k_d / k_p) W`` and the time-to-go shape is misplaced by the wind.
    ground_inputs : bool
        Record in eq. 19 the input the ground-frame double integrator needed for the change of
        ``g = V + w_hat`` it saw: the model input plus ``(w_hat_k - w_hat_{k-1}) / (B_s dt)``.
        Under a time-varying wind (``gust``) ``g`` changes by ``dW`` as well as by ``B_s U dt``;
        without this the unmodelled ``dW`` is noise in the regressors of eq. 19 (about half the
        input's effect per interval at ``sigma = 0.2``, ``tau = 5``), which biases the weights.
        For a constant wind the shift is zero to rounding. ``False`` is the ablation.
    time_cost, goal_width
        The declared running cost (:class:`mtepp.cost.RunningCost`); defaults are the paper's.
    episodes, episode_duration, check_duration
        Episodic mode: number of learning episodes and rollout lengths.
    episode_blend : tuple of float
        Episodic mode: the steps tried along the line from the current weights to a fitted
        candidate, in order (``1``: the candidate itself), until one passes its check rollout.
    home_radius, home_speed, home_hold
        The sensed home test: every robot within ``home_radius`` metres of its goal and slower
        than ``home_speed`` m/s over ground (online: for ``home_hold`` seconds, then learning
        stops; episodic: at the end of a check rollout, which then arrived).
    min_intervals : int
        Online: stored intervals (of the first robot) before the first fit.
    probe_sines : int
        Sinusoids per axis of the probing signal.
    probe_band : (float, float)
        Hz, the band the probing frequencies are drawn from (uniformly).
    """

    mode: Mode = "online"
    family: Family = "iso2"
    tau_floor: float = 1.0
    cross_coefficient: float = 20.0
    control_period: float = 0.05
    interval_steps: int = 3
    initial_policy: InitialPolicy = "nominal"
    learn: bool = True
    initial_gains: tuple[float, float] = (0.02, 0.4)
    probing_amplitude: float = 0.0
    episode_probing_amplitude: float = 0.1
    warmup: float = 1.0
    refit_every: float = 1.0
    settle_fits: int = 3
    settle_change: float = 1e-2
    stop_when_settled: bool = False
    max_residual: float = 0.25
    stability_horizon: float = 10.0
    prior_ridge: float = 1e-2
    trust_region: float = 0.0
    cost_acceptance: bool = True
    cost_window: float = 5.0
    cost_tolerance: float = 0.0
    park_radius: float = 1.0
    park_hold: float = 2.0
    park_gain: float = 1.0
    park_damping: float = 2.5
    ridge: float = 1e-6
    tolerance: float = 1e-3
    max_iterations: int = 30
    wind_estimate: WindEstimate = "kalman"
    wind_time_constant: float = 0.1
    wind_drift: float = 1.0
    wind_acceleration_noise: float = 0.3
    wind_noise_floor: tuple[float, float] = (1e-3, 1e-3)
    wind_noise_window: float = 2.0
    state_estimate: StateEstimate = "auto"
    disturbance_observer: bool = True
    observer_time_constant: float = 0.2
    ground_frame: bool = True
    ground_inputs: bool = True
    time_cost: TimeCost = "team"
    goal_width: float = 1.0
    episodes: int = 2
    episode_duration: float = 50.0
    check_duration: float = 60.0
    episode_blend: tuple[float, ...] = (1.0, 0.5, 0.25)
    home_radius: float = 1.0
    home_speed: float = 0.1
    home_hold: float = 2.0
    min_intervals: int = 5
    probe_sines: int = 6
    probe_band: tuple[float, float] = (0.3, 3.0)

    def __post_init__(self) -> None:
        check_flags(self, IRLConfigError)
        if self.mode not in ("online", "episodic"):
            raise IRLConfigError(f"mode must be 'online' or 'episodic'; got {self.mode!r}")
        positive = (
            "tau_floor",
            "control_period",
            "refit_every",
            "settle_change",
            "max_residual",
            "tolerance",
            "episode_duration",
            "check_duration",
            "goal_width",
            "home_radius",
            "home_speed",
            "park_damping",
        )
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise IRLConfigError(f"{name} must be a positive number; got {value}")
        for name in (
            "probing_amplitude",
            "episode_probing_amplitude",
            "warmup",
            "ridge",
            "wind_time_constant",
            "wind_drift",
            "wind_acceleration_noise",
            "wind_noise_window",
            "stability_horizon",
            "observer_time_constant",
            "prior_ridge",
            "trust_region",
            "cost_window",
            "cost_tolerance",
            "park_radius",
            "park_hold",
            "park_gain",
            "home_hold",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise IRLConfigError(f"{name} must be >= 0; got {value}")
        for name in (
            "interval_steps",
            "settle_fits",
            "max_iterations",
            "episodes",
            "min_intervals",
            "probe_sines",
        ):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise IRLConfigError(f"{name} must be a positive integer; got {value}")
        if self.initial_policy not in ("pd", "nominal"):
            raise IRLConfigError(
                f"initial_policy must be 'pd' or 'nominal'; got {self.initial_policy!r}"
            )
        if self.wind_estimate not in ("kalman", "difference"):
            raise IRLConfigError(
                f"wind_estimate must be 'kalman' or 'difference'; got {self.wind_estimate!r}"
            )
        if self.state_estimate not in ("auto", "filtered", "sensed"):
            raise IRLConfigError(
                "state_estimate must be 'auto', 'filtered' or 'sensed'; got "
                f"{self.state_estimate!r}"
            )
        if self.state_estimate == "filtered" and self.wind_estimate != "kalman":
            raise IRLConfigError(
                "state_estimate='filtered' needs wind_estimate='kalman' (the differencing "
                f"estimate has no state estimate); got wind_estimate={self.wind_estimate!r}; "
                "use state_estimate='sensed' or 'auto'"
            )
        floor = self.wind_noise_floor
        if not (
            isinstance(floor, (tuple, list))
            and len(floor) == 2
            and all(isinstance(s, (int, float)) and np.isfinite(s) and s > 0 for s in floor)
        ):
            raise IRLConfigError(
                "wind_noise_floor must be (position m, velocity m/s), two positive standard "
                f"deviations, e.g. (1e-3, 1e-3); got {self.wind_noise_floor!r}"
            )
        kp, kd = self.initial_gains
        if not (kp > 0 and kd > 0):
            raise IRLConfigError(
                f"initial_gains (k_p, k_d) must be positive; got {self.initial_gains}"
            )
        blend = tuple(self.episode_blend)
        if not blend or not all(np.isfinite(a) and 0 < a <= 1 for a in blend):
            raise IRLConfigError(
                f"episode_blend must be a non-empty sequence of steps in (0, 1]; got {blend}"
            )
        low, high = self.probe_band
        if not (np.isfinite(high) and 0 < low <= high):
            raise IRLConfigError(
                f"probe_band must be (low, high) Hz with 0 < low <= high; got {self.probe_band}"
            )

    @property
    def interval(self) -> float:
        """``T_s`` in seconds."""
        return self.interval_steps * self.control_period


@dataclass(frozen=True)
class TeamConfig:
    """Settings of :class:`mtepp.irl.team.TeamIRLController` beyond the per-robot learner's.

    Parameters
    ----------
    pair : PairTerm
        The pairwise conflict value.
    time_accounting : {"per-robot", "team"}
        Which time cost the learner optimises. ``"per-robot"``: each robot pays
        ``rho tanh(|e_i|^2 / w^2)`` (``sum_i T_i``). ``"team"``: eq. 4 as printed,
        ``rho tanh(sum_i |e_i|^2)`` (``max_i T_i``); decomposed by sharing ``rho`` among the robots
        (:mod:`mtepp.irl.shares`).
    safety_filter : SafetyFilter or None
        The explicit safety layer; ``None`` (default) runs the learned policy alone.
    per_robot_acceptance : bool
        Online refits are accepted robot by robot (default) instead of all-or-nothing
        (:mod:`mtepp.irl.learning`).
    share_bracket : (float, float)
        Team accounting: seconds, the initial bracket of the bisection for the common arrival
        time.
    share_bisections : int
        Team accounting: bisection steps.
    share_floor : float
        Team accounting: the smallest share of ``rho`` a robot's time weight keeps.
    tree_above : int
        Teams of more robots than this find the pairs within the pair term's range with a k-d
        tree (:mod:`mtepp.irl.neighbours`); smaller teams test every pair.
    obstacle_term : ObstacleTerm or None
        The obstacle value of the known map (:mod:`mtepp.irl.obstacle_term`), its argument
        subtracted inside phi next to the pair argument; ``None`` (default): the value is
        blind to obstacles and only the plan around the map routes the robots
        (:attr:`mtepp.irl.pair_term.PairTerm.plan_around`). Off by measurement: with it fewer
        robots get through the shipped obstacle scenarios than without it
        (``docs/obstacles.md``).
    wall_barrier : WallBarrier or None
        The wall barrier of the known map (:func:`mtepp.irl.obstacle_term.wall_values`): it
        brakes a robot's speed towards the nearest point of an obstacle to one it can stop
        from before ``r_s + margin``; on by default, inert without obstacles. ``None``: off.
    stop_barrier : StopBarrier or None
        The stop barrier (:mod:`mtepp.irl.stop_barrier`, ``mtepp run --stop-barrier``): room
        to brake should a neighbour stop dead where it is, and a robot at its goal that steps
        aside from a neighbour coasting into it. ``None`` (default): off; on, it keeps ``r_s``
        from robots that stop responding at a price in crowded crossings
        (``docs/faults.md``).
    bottleneck : Bottleneck or None
        The bottleneck rule of the plan around the map (:class:`mtepp.irl.plan_around.
        Bottlenecks`): of two robots that meet in a passage too narrow to pass in, one goes
        first and the other plans around it; on by default, inert without obstacles or
        without ``pair.plan_around``. ``None``: off.
    """

    pair: PairTerm = field(default_factory=PairTerm)
    time_accounting: TimeAccounting = "per-robot"
    safety_filter: SafetyFilter | None = None
    per_robot_acceptance: bool = True
    share_bracket: tuple[float, float] = (1e-2, 1e4)
    share_bisections: int = 200
    share_floor: float = 1e-3
    tree_above: int = 32
    obstacle_term: ObstacleTerm | None = None
    wall_barrier: WallBarrier | None = field(default_factory=WallBarrier)
    bottleneck: Bottleneck | None = field(default_factory=Bottleneck)
    stop_barrier: StopBarrier | None = None

    def __post_init__(self) -> None:
        check_flags(self, PairTermError)
        if self.time_accounting not in ("per-robot", "team"):
            raise PairTermError(
                f"time_accounting must be 'per-robot' or 'team'; got {self.time_accounting!r}"
            )
        low, high = self.share_bracket
        if not (np.isfinite(high) and 0 < low < high):
            raise PairTermError(
                f"share_bracket must be (low, high) seconds with 0 < low < high; got "
                f"{self.share_bracket}"
            )
        for name in ("share_bisections", "tree_above"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise PairTermError(f"{name} must be a positive integer; got {value}")
        if not (np.isfinite(self.share_floor) and self.share_floor > 0):
            raise PairTermError(f"share_floor must be a positive number; got {self.share_floor}")
