"""Standard reinforcement-learning APIs over any scenario (the ``rl`` extra).

:class:`~harness.rl.parallel.TeamParallelEnv` is a PettingZoo ``ParallelEnv`` (one agent per
robot) and :class:`~harness.rl.single.TeamEnv` a Gymnasium ``Env`` (one agent moving the whole
team). Both run the same world as ``mtepp run`` (:class:`~harness.rl.simulation.TeamSimulation`):
the wind is applied in MuJoCo and hidden, observations are what the robots sense, actions are
bounded by the scenario's ``ctrlrange``, the reward is the negative of the declared running cost
(eq. 4, per-robot time cost) over each control period, and the safety monitor's measurements are
in ``infos``. Import the submodules directly; they need ``pip install 'mtepp[rl]'``.
"""
