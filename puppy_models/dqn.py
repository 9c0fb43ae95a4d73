"""A deep-RL baseline (beyond the paper): stable-baselines3's DQN choosing gaits, as a learner.

Needs the optional extra ``rl`` (``pip install puppy-smc[rl]``: stable-baselines3 and PyTorch).

The DQN sees what the Gymnasium environment ``puppy_smc/GaitSelection-v0``
shows (:func:`puppy_models.spaces.gait_selection_spaces`: the finished
epoch's ten features as measured, and its gait) and is rewarded by the
epoch's value v (Section 3.4), as any library driving that environment
would be; unlike the tabular baselines it gets no thresholds and no 1-bit
contexts, and it learns across breaks (the reflex's and the tumbles' epochs
are its environment's doing). The features are standardised by
stable-baselines3's own running mean and variance (``VecNormalize``).

stable-baselines3 drives its environment from ``DQN.learn``; the collector
drives the agent epoch by epoch. :class:`DqnLearner` therefore runs ``learn``
in a thread of its own on a stand-in environment whose ``step`` hands the
action out and waits for the epoch's outcome: :meth:`DqnLearner.observe`
hands it in and waits for the next action, so the two threads never run at
once. stable-baselines3 draws from NumPy's, PyTorch's and Python's global
generators; the learner swaps its own states of them in for the thread's
turns, so that several learners in one process (and the caller's own draws)
do not disturb one another, and a learner built with the same seed and fed
the same epochs chooses the same gaits. PyTorch is set to one thread per
process (small networks; parallelism is across runs).
"""

from __future__ import annotations

import importlib.util
import io
import queue
import random
import sys
import threading
import weakref
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from .esmc.model import EsmcError
from .esmc.onebit import DEFAULT_CALIBRATION_EPOCHS, SOURCE_CALIBRATING, Decision
from .params import keyword_defaults
from .spaces import gait_selection_observation, gait_selection_spaces

#: The run length (epochs) stable-baselines3's schedules are relative to: the paper's closed-loop run.
DQN_HORIZON_EPOCHS = 30_000


class _Stop(Exception):
    """Ends the learning thread (raised inside ``learn`` from the stand-in environment's step)."""


class _StandIn(gym.Env):
    """The environment ``DQN.learn`` steps: each step hands the action to the learner and waits for the epoch."""

    def __init__(self, n_gaits: int, actions: queue.Queue, outcomes: queue.Queue):
        self.observation_space, self.action_space = gait_selection_spaces(n_gaits)
        self._actions, self._outcomes = actions, outcomes
        self._first = gait_selection_observation(np.zeros(self.observation_space["features"].shape), 0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        return self._first, {}  # as GaitSelection's: no epoch has run yet

    def step(self, action):
        self._actions.put(int(action))
        outcome = self._outcomes.get()
        if outcome is None:
            raise _Stop
        observation, reward = outcome
        return observation, reward, False, False, {}


def _global_rng_states() -> tuple:
    import torch

    return np.random.get_state(), torch.get_rng_state(), random.getstate()


def _set_global_rng_states(states: tuple) -> None:
    import torch

    np.random.set_state(states[0])
    torch.set_rng_state(states[1])
    random.setstate(states[2])


class DqnLearner:
    """stable-baselines3's DQN over the gait-selection task, fed epoch by epoch (see the module docstring).

    The defaults are stable-baselines3's (``DQN``'s own: Adam, batch 32, a
    gradient step every 4 epochs, Huber loss, two hidden layers of 64), except
    ``learning_starts`` (the other agents' 500 random calibration epochs), the
    replay buffer, which holds every epoch of a paper-scale run, and
    ``gamma`` 0.9 and ``target_update_interval`` 1,000 (stable-baselines3's:
    0.99 and 10,000), chosen with the tabular baselines' parameters by the
    search of :mod:`puppy_models.baselines` (``learning_rate`` 1e-3 and 1e-4,
    ``target_update_interval`` 250, 1,000 and 2,500, ``gamma`` 0.9 and 0.99).

    Parameters
    ----------
    gaits : sequence of str
        The repertoire, in the order of the action's indices.
    seed : int
        Seeds the network, the exploration and the replay sampling.
    learning_rate : float
        Adam's step size.
    gamma : float
        Discount per epoch, in [0, 1).
    target_update_interval : int
        Epochs between two copies of the network into the target network.
    learning_starts : int
        Epochs of uniformly random gaits before learning starts.
    exploration_fraction, exploration_final_eps : float
        Epsilon decays linearly from 1 to ``exploration_final_eps`` over this fraction of ``horizon_epochs``.
    hidden_units : int
        Width of each of the network's two hidden layers.
    horizon_epochs : int
        The run length the schedules refer to; a longer run keeps the final epsilon.
    """

    kind = "dqn"

    def __init__(self, gaits: Sequence[str], *, seed: int = 0, learning_rate: float = 1e-4, gamma: float = 0.9,
                 target_update_interval: int = 1000, learning_starts: int = DEFAULT_CALIBRATION_EPOCHS,
                 exploration_fraction: float = 0.1, exploration_final_eps: float = 0.05, hidden_units: int = 64,
                 horizon_epochs: int = DQN_HORIZON_EPOCHS):
        if not gaits:
            raise EsmcError(None, "DqnLearner needs at least one gait, got an empty repertoire")
        self.gaits = tuple(gaits)
        self.seed = seed
        self.params_ = {"learning_rate": learning_rate, "gamma": gamma,
                        "target_update_interval": target_update_interval, "learning_starts": learning_starts,
                        "exploration_fraction": exploration_fraction, "exploration_final_eps": exploration_final_eps,
                        "hidden_units": hidden_units, "horizon_epochs": horizon_epochs}
        self.check_params(**self.params_)
        # The network runs on the CPU and needs no Triton (PyTorch's GPU kernel compiler). Importing it
        # after MuJoCo has loaded Mesa's OSMesa (offscreen rendering, collect sets MUJOCO_GL=osmesa)
        # crashes the process: both carry LLVM. So PyTorch is told there is none.
        sys.modules.setdefault("triton", None)
        import stable_baselines3 as sb3
        import torch
        from stable_baselines3.common.logger import Logger
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        self._index = {g: i for i, g in enumerate(self.gaits)}
        self._actions: queue.Queue = queue.Queue(maxsize=1)
        self._outcomes: queue.Queue = queue.Queue(maxsize=1)
        torch.set_num_threads(1)
        outer = _global_rng_states()
        try:
            stand_in = _StandIn(len(self.gaits), self._actions, self._outcomes)
            self._env = VecNormalize(DummyVecEnv([lambda: stand_in]), norm_obs=True, norm_reward=False,
                                     norm_obs_keys=["features"], gamma=gamma)
            self.model_ = sb3.DQN(
                "MultiInputPolicy", self._env, learning_rate=learning_rate, gamma=gamma,
                target_update_interval=target_update_interval, learning_starts=learning_starts,
                exploration_fraction=exploration_fraction, exploration_final_eps=exploration_final_eps,
                buffer_size=horizon_epochs, policy_kwargs={"net_arch": [hidden_units, hidden_units]},
                seed=seed, device="cpu", verbose=0)
            # a logger that writes nowhere: without one, learn makes an empty directory
            # tempdir/SB3-<date and time> for every run
            self.model_.set_logger(Logger(folder=None, output_formats=[]))
            self._rng = _global_rng_states()
        finally:
            _set_global_rng_states(outer)
        self._thread: threading.Thread | None = None
        self._action: int | None = None  # the action the thread chose for the epoch to come
        self.epochs_seen_ = 0
        self._last_observation = stand_in._first
        weakref.finalize(self, _stop_thread, self._outcomes)

    def _next_action(self, outcome: tuple | None) -> int:
        """Let the thread run (with the learner's generators) until it chooses the next action."""
        outer = _global_rng_states()
        _set_global_rng_states(self._rng)
        try:
            if self._thread is None:
                # the thread holds the model and the queues, not the learner, which can then be collected
                self._thread = threading.Thread(target=_learn, name="dqn-learn", daemon=True,
                                                args=(self.model_, self.params_["horizon_epochs"], self._actions))
                self._thread.start()
            else:
                self._outcomes.put(outcome)
            action = self._actions.get()
        finally:
            self._rng = _global_rng_states()
            _set_global_rng_states(outer)
        if isinstance(action, BaseException):
            raise EsmcError(None, f"the DQN failed while learning: {action!r}") from action
        return action

    def observe(self, gait: str, features: Sequence[float] | np.ndarray, value: float | None, *,
                reset: bool = False, discarded: bool = False) -> None:
        """Learn from one finished epoch: the gait it ran, its ten features and its value (the reward;
        ``reset``/``discarded`` are not used: see the module docstring). The next action is chosen now.
        A gait outside the repertoire (a wall reflex's gait the repertoire lacks) is observed as the gait
        the DQN chose: its observation space has no other."""
        if self._action is None:
            self._action = self._next_action(None)  # the first epoch's (chosen by nobody's decide)
        if value is None or not np.isfinite(value):
            raise EsmcError(None, f"the DQN needs every epoch's value as its reward, got {value!r}")
        observation = gait_selection_observation(np.asarray(features, dtype=np.float64),
                                                 self._index.get(gait, self._action))
        self._last_observation = observation
        self._action = self._next_action((observation, float(value)))
        self.epochs_seen_ += 1

    def decide(self) -> Decision:
        """The gait of the next epoch (the thread's choice), with the network's Q-values as ``expected``."""
        import torch

        if self._action is None:
            self._action = self._next_action(None)
        gait = self.gaits[self._action]
        if self.model_.num_timesteps < self.params_["learning_starts"]:
            return Decision(gait, gait, 0.0, True, dict.fromkeys(self.gaits, 0.0),
                            dict.fromkeys(self.gaits, SOURCE_CALIBRATING))
        observation = self._env.normalize_obs({k: np.asarray([v]) for k, v in self._last_observation.items()})
        with torch.no_grad():
            q = self.model_.q_net(self.model_.policy.obs_to_tensor(observation)[0])[0].numpy().astype(float)
        best = self.gaits[int(np.argmax(q))]
        return Decision(gait, best, 1.0 - float(self.model_.exploration_rate), gait != best,
                        dict(zip(self.gaits, q.tolist())), dict.fromkeys(self.gaits, "dqn"))

    def policy_file(self) -> bytes:
        """The trained network as stable-baselines3 saves it (``DQN.load`` reads it), zip bytes."""
        buffer = io.BytesIO()
        self.model_.save(buffer, exclude=["env", "replay_buffer"])
        return buffer.getvalue()

    @classmethod
    def check_params(cls, **params: Any) -> None:
        """Raise EsmcError (a ValueError) for a parameter the learner cannot use, or when the rl extra is
        missing, without building a network."""
        p = {**cls.hyper_parameters(), **params}
        if not (p["learning_rate"] > 0 and 0 <= p["gamma"] < 1 and p["target_update_interval"] >= 1
                and p["learning_starts"] >= 0 and 0 < p["exploration_fraction"] <= 1
                and 0 <= p["exploration_final_eps"] <= 1 and p["hidden_units"] >= 1 and p["horizon_epochs"] >= 1):
            raise EsmcError(None, "need learning_rate > 0, 0 <= gamma < 1, target_update_interval >= 1, "
                                  "learning_starts >= 0, 0 < exploration_fraction <= 1, 0 <= exploration_final_eps "
                                  "<= 1, hidden_units >= 1 and horizon_epochs >= 1; got "
                                  + ", ".join(f"{k} {v!r}" for k, v in p.items()))
        missing = [m for m in ("stable_baselines3", "torch") if importlib.util.find_spec(m) is None]
        if missing:
            raise EsmcError(None, f"the dqn agent needs the optional extra rl (pip install 'puppy-smc[rl]'); "
                                  f"{' and '.join(missing)} cannot be imported")

    @classmethod
    def hyper_parameters(cls) -> dict[str, Any]:
        """The learner's own parameters and their defaults (beyond the repertoire and the seed)."""
        return keyword_defaults(cls, exclude=("seed",))

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"kind": self.kind, "gaits": list(self.gaits), "seed": self.seed, **self.params_}

    def close(self) -> None:
        """End the learning thread (also done when the learner is garbage-collected)."""
        _stop_thread(self._outcomes)


def _learn(model, horizon_epochs: int, actions: queue.Queue) -> None:
    """The learning thread: ``model.learn`` until stopped; an error is handed to the waiting learner."""
    try:
        while True:  # learn() returns after a horizon; later horizons keep the final epsilon
            model.learn(horizon_epochs, reset_num_timesteps=False)
    except _Stop:
        pass
    except BaseException as err:
        actions.put(err)


def _stop_thread(outcomes: queue.Queue) -> None:
    try:
        outcomes.put_nowait(None)
    except queue.Full:
        pass


__all__ = ["DQN_HORIZON_EPOCHS", "DqnLearner"]
