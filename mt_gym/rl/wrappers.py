r"""Wrappers of the training pipeline only; the env itself and the benchmark never use them.

The action wrappers map a policy's action in ``[-1, 1]^k`` (the range SB3's Gaussian (PPO)
and squashed-Gaussian (SAC) policies are built for) onto the env's excitations in ``[0, 1]²``,
each on its own, over the plain env: a hyperparameter file lists the one it wants in
``env_wrapper`` and nothing is added implicitly, so rl-baselines3-zoo, plain SB3
(:func:`mt_gym.rl.loading.agent_env`) and :class:`mt_gym.rl.loading.TrainedAgent` (through
:func:`action_map`) build the same env from the same list.

* :class:`SymmetricExcitation`: ``a ∈ [-1, 1]²`` -> ``u = (a + 1) / 2``, Gymnasium's
  ``RescaleAction`` to ``[-1, 1]²``.
* :class:`SignedExcitation`: a one-dimensional action ``w ∈ [-1, 1]``, the signed excitation
  of the switched controllers, ``u1 = max(w, 0)``, ``u2 = max(-w, 0)``: the centre of the
  action space is "both muscles off" (the rest equilibrium) instead of ``u1 = u2 = 0.5``, and
  the policy cannot co-activate (which costs effort and, in this model, buys nothing).
* :class:`ResidualLQR`: a residual policy on the switched LQR, a one-dimensional action
  ``r ∈ [-1, 1]`` added to the LQR's signed excitation, ``w = clip(w_LQR(obs) + g r, -1, 1)``,
  then mapped as :class:`SignedExcitation` does: ``r = 0`` is exactly
  :class:`mt_gym.controllers.SwitchedLQR`, so a policy whose mean starts near zero (SB3's
  orthogonal init with gain 0.01 on the action head) starts as the LQR and learns a
  correction only; the gate ``g`` fades the residual out at the target (below).
* :class:`ResidualTrackingLQR`: the same on the tracking LQR (the reference's feed-forward
  where the observation carries it), with the residual whole at the target and faded out far
  from it.
* :class:`PrecisionReward`: reward shaping for the 1 mm success band.
* :class:`LastExcitation`: the excitations applied over the last step appended to the
  observation, what a controller needs to predict across an observation delay (the analytic
  :class:`mt_gym.controllers.DelayCompensatedLQR` keeps the same history itself).
* :class:`MovingStarts`: a fraction of the training episodes start moving, from states drawn
  as the benchmark's ``random-k`` cases are (:func:`mt_gym.benchmark.cases.random_states`,
  from the wrapper's own generator: never the benchmark's or the validation's states), the
  others from the env's rest starts.

Why shaping: the env's error term ``w_e (x̃1/0.13515 m)²`` is 5.5e-5 at 1 mm, so the quadratic
reward hardly distinguishes 1 mm from 0.1 mm, while success asks for ``|x̃1| < 1 mm`` over the
last 0.5 s. :class:`PrecisionReward` adds

.. math:: r' = r - w_{abs}\,\frac{|\tilde x_1|}{e_s} + b\,\mathbb 1[|\tilde x_1| < \delta],

an absolute-error term whose gradient does not vanish at zero and a bonus for each step inside
the band ``δ``. The benchmark scores with :class:`mt_gym.cost.BenchmarkCost`, never with this.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache, partial
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RescaleAction

from ..checks import is_real, require_non_negative, require_number, require_positive
from ..controllers.base import split_signed
from ..envs.agonist_antagonist import plant_env

__all__ = ["LastExcitation", "MovingStarts", "PrecisionReward", "ResidualLQR",
           "ResidualTrackingLQR", "SignedExcitation", "SymmetricExcitation"]


class SymmetricExcitation(RescaleAction):
    """Action ``a ∈ [-1, 1]²`` -> excitations ``u = (a + 1) / 2`` (Gymnasium's
    ``RescaleAction``); :meth:`excitations` is the same map on arrays."""

    def __init__(self, env: gym.Env) -> None:
        shape = env.action_space.shape
        assert shape is not None, "SymmetricExcitation wraps an env with a Box action space"
        low = np.full(shape, -1.0, dtype=np.float32)
        super().__init__(env, low, -low)

    @staticmethod
    def excitations(a: Any) -> np.ndarray:
        """``clip((a + 1) / 2, 0, 1)``, batched over leading axes, in float32 as the env
        receives it."""
        a = np.asarray(a, dtype=np.float32)
        return np.clip(0.5 * (a + np.float32(1.0)), 0.0, 1.0).astype(np.float32)


class SignedExcitation(gym.ActionWrapper):
    """Action ``w ∈ [-1, 1]`` -> excitations ``(max(w, 0), max(-w, 0))`` in ``[0, 1]²``, over
    the plain env; :meth:`excitations` is the same map on arrays."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    @staticmethod
    def excitations(w: Any) -> np.ndarray:
        """``(u1, u2) = (clip(w, 0, 1), clip(-w, 0, 1))`` in float32, batched over leading
        axes."""
        return split_signed(np.asarray(w, dtype=np.float64)[..., 0]).astype(np.float32)

    def action(self, action: Any) -> np.ndarray:
        return self.excitations(action)


def _real_pair(value: Any) -> tuple[float, float] | None:
    """``value`` as two floats if it is a sequence of two real numbers (the checks' rule: no
    booleans, no strings), else ``None``."""
    try:
        items = list(value)
    except TypeError:
        return None
    if len(items) != 2 or not all(is_real(v) for v in items):
        return None
    return float(items[0]), float(items[1])


@lru_cache(maxsize=1)
def _design_lqr() -> Any:
    """The default :class:`~mt_gym.controllers.SwitchedLQR` (10 ms, nominal plant) and its
    observation scale: built once, the Riccati solve is the costly part."""
    from ..controllers import SwitchedLQR
    from ..task import observation_scale

    lqr = SwitchedLQR()
    return lqr, observation_scale(lqr.params)


@lru_cache(maxsize=1)
def _design_tracking_lqr() -> Any:
    """The :class:`~mt_gym.controllers.TrackingLQR` (ramp feed-forward) of :func:`_design_lqr`'s
    LQR."""
    from ..controllers import TrackingLQR

    return TrackingLQR(lqr=_design_lqr()[0])


class ResidualLQR(gym.Wrapper):
    r"""Residual action ``r ∈ [-1, 1]`` on the switched LQR: excitations

    .. math:: w = \mathrm{clip}(-K z(o) + g(o)\, r, -1, 1), \quad u_1 = \max(w, 0), \quad
              u_2 = \max(-w, 0), \quad
              g = \min\Big(1, \Big(\frac{|\tilde x_1|}{\delta_e}
                  + \frac{|x_2|}{\delta_v}\Big)^2\Big),

    with ``-K z(o)`` the signed excitation of the default
    :class:`~mt_gym.controllers.SwitchedLQR` at the state read from the observation ``o`` the
    policy acts on (its first 6 entries times the nominal observation scale; a tracking env's
    reference entries are left to the policy).

    Why the gate ``g``: a policy's output at the target is never exactly zero, and through the
    LQR's gain (7.6 per metre) a residual of 0.01 holds the mass 1.3 mm off target, outside the
    success band (seen in training without it: every validation state failing together at
    some checkpoints). Fading the residual out quadratically within :attr:`GATE_ERROR` and
    :attr:`GATE_SPEED` of the target makes the closed loop's linearisation there the LQR's,
    whatever the policy outputs, so the target stays a locally stable equilibrium.

    The wrapper keeps the last observation, so it
    sits directly over the env (or over reward wrappers, which pass observations through);
    :meth:`excitations` is the same map on arrays, used by
    :class:`mt_gym.rl.loading.TrainedAgent` and the native-vector-env path.
    """

    #: ``δ_e`` [m] and ``δ_v`` [m/s] of the gate (class docstring).
    GATE_ERROR = 5e-3
    GATE_SPEED = 0.05

    def __init__(self, env: gym.Env, **gate: Any) -> None:
        super().__init__(env)
        if plant_env(env).control_dt != _design_lqr()[0].control_dt:
            raise ValueError(f"{type(self).__name__}: the LQR is designed for a control period of "
                             f"{_design_lqr()[0].control_dt} s, the env steps at "
                             f"{plant_env(env).control_dt} s; leave env_kwargs.control_dt at "
                             f"its default")
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.gate = self.gate_kwargs(gate)
        self._obs: Any = None

    @classmethod
    def gate_kwargs(cls, kwargs: dict[str, Any]) -> dict[str, Any]:
        """The wrapper's arguments (those of its gate), validated; this gate takes none.

        Raises
        ------
        ValueError
            For an argument it does not take.
        """
        if kwargs:
            raise ValueError(f"{cls.__name__} takes no arguments, got {sorted(kwargs)}")
        return {}

    @classmethod
    def excitations(cls, action: Any, observation: Any, **gate: Any) -> np.ndarray:
        """``(u1, u2)`` in float32 for residuals ``action`` (..., 1) and the observations
        (..., 6 or 8) they answer, batched over leading axes; ``gate`` as
        :meth:`gate_kwargs` returns it."""
        scale = _design_lqr()[1]
        obs = np.asarray(observation, dtype=np.float64)
        state = obs[..., :6] * scale
        r = np.clip(np.asarray(action, dtype=np.float64)[..., 0], -1.0, 1.0)
        reference = cls._reference(obs)
        w = np.clip(cls._base(state, reference) + cls._gate(state, reference, **gate) * r,
                    -1.0, 1.0)
        return SignedExcitation.excitations(w[..., None])

    @staticmethod
    def _reference(observation: np.ndarray) -> np.ndarray | None:
        """The observed reference ``(r, ṙ)`` that the base controller and the gate read, once
        per call: none for the switched LQR."""
        return None

    @staticmethod
    def _base(state: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
        """The base controller's signed excitation at the physical states (..., 6)."""
        return _design_lqr()[0].signed_excitation(state)

    @classmethod
    def _gate(cls, state: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
        """``g`` of the class docstring at the physical states (..., 6)."""
        return cls._near_gate(state[..., 0], state[..., 1], (cls.GATE_ERROR, cls.GATE_SPEED))

    @staticmethod
    def _near_gate(error: np.ndarray, rate: np.ndarray, widths: tuple[float, float]
                   ) -> np.ndarray:
        """``min(1, (|e|/δ_e + |ė|/δ_v)²)`` for ``widths = (δ_e, δ_v)``: none at the target,
        whole away from it."""
        s = np.abs(error) / widths[0] + np.abs(rate) / widths[1]
        return np.minimum(1.0, s * s)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise gym.error.ResetNeeded(f"{type(self).__name__}: call reset before step")
        obs, reward, terminated, truncated, info = self.env.step(
            self.excitations(action, self._obs, **self.gate))
        self._obs = obs
        return obs, float(reward), terminated, truncated, info


class ResidualTrackingLQR(ResidualLQR):
    r"""Residual action ``r ∈ [-1, 1]`` on the tracking LQR, faded out far from the target:
    excitations

    .. math:: w = \mathrm{clip}(-K z(o) + (\Gamma + K\Pi)\, v(o) + g\, r, -1, 1), \quad
              g = \mathrm{clip}\Big(\frac{E_1 - |\tilde x_1|}{E_1 - E_0}, 0, 1\Big),

    with ``-K z + (Γ + KΠ) v`` the signed excitation of the default
    :class:`~mt_gym.controllers.TrackingLQR` (ramp feed-forward), ``v = (r, ṙ)`` read from the
    reference's entries of a tracking observation (8 entries; with 6 there is no reference and
    the base is the switched LQR, as :class:`ResidualLQR`'s).

    The gate is the other way round from :class:`ResidualLQR`'s: open at the target (a moving
    target needs the residual there, and so does a mismatched plant, whose holding excitation
    is not the LQR's), closed far from it, beyond :attr:`OUTER_ERROR` ``E_1``, where the LQR
    alone brings the mass in (it saturates there anyway). Why: policies trained from starts
    within 0.09 m of the target, without it, terminated from every benchmark start of 0.10 m
    and more (an untrained region), while tracking within 0.1 mm RMS. The argument
    ``outer_error`` sets ``(E_0, E_1)``: keep ``E_1`` within the starts the policy trains from.

    ``near_gate`` also closes the gate at the moving target, multiplying ``g`` by
    :class:`ResidualLQR`'s gate on the tracking error and its rate ``x2 - ṙ``, with that
    gate's widths ``(δ_e, δ_v)`` for ``True`` or the two given (``[0.02, 0.2]``): the target is
    then the tracking LQR's whatever the policy outputs, and the residual shapes the approach
    only. Why: with both excitations and both forces at zero the mass stays where it is, on
    or off target (a rest start is such a state), so a residual that cancels the LQR there
    holds it off target; policies trained under delay or a randomised plant learnt to (pilots
    resting up to 20 mm off target with both excitations at zero).
    """

    #: default ``(E_0, E_1)`` [m]: the residual acts whole within ``E_0`` of the target and not
    #: at all beyond ``E_1``.
    OUTER_ERROR = (0.06, 0.08)

    def __init__(self, env: gym.Env, outer_error: Any = OUTER_ERROR, near_gate: Any = False
                 ) -> None:
        super().__init__(env, outer_error=outer_error, near_gate=near_gate)

    @classmethod
    def gate_kwargs(cls, kwargs: dict[str, Any]) -> dict[str, Any]:
        """``{"outer_error": (E_0, E_1), "near_gate": None or (δ_e, δ_v)}``, validated: two
        errors ``0 < E_0 < E_1`` [m]; false, true (:class:`ResidualLQR`'s widths) or two
        positive widths [m, m/s].

        Raises
        ------
        ValueError
            For another argument, an ``outer_error`` that is not two such errors, or a
            ``near_gate`` that is not one of those.
        """
        extra = sorted(set(kwargs) - {"outer_error", "near_gate"})
        if extra:
            raise ValueError(f"{cls.__name__} takes only outer_error and near_gate, got {extra}")
        near = kwargs.get("near_gate", False)
        widths = (cls.GATE_ERROR, cls.GATE_SPEED) if near is True else None if near is False \
            else near
        if widths is not None:
            pair = _real_pair(widths)
            valid = pair is not None and all(0.0 < v < math.inf for v in pair)
            widths = pair
            if not valid:
                raise ValueError(f"{cls.__name__}.near_gate must be false, true or two widths "
                                 f"[m, m/s] > 0, e.g. [0.02, 0.2]; got {near!r}")
        value = kwargs.get("outer_error", cls.OUTER_ERROR)
        pair = _real_pair(value)
        valid = pair is not None and 0.0 < pair[0] < pair[1] < math.inf
        if not valid:
            raise ValueError(f"{cls.__name__}.outer_error must be two errors 0 < E_0 < E_1 [m], "
                             f"e.g. [0.06, 0.08]; got {value!r}")
        return {"outer_error": pair, "near_gate": widths}

    @staticmethod
    def _reference(observation: np.ndarray) -> np.ndarray | None:
        """``(r, ṙ)`` from the observation's entries 6 and 7; none on a 6-entry task."""
        if observation.shape[-1] < 8:
            return None
        from ..controllers.tracking import observed_reference

        return observed_reference(observation, _design_lqr()[1])

    @staticmethod
    def _base(state: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
        if reference is None:
            return _design_lqr()[0].signed_excitation(state)
        return _design_tracking_lqr().signed_excitation(state, reference)

    @classmethod
    def _gate(cls, state: np.ndarray, reference: np.ndarray | None,
              outer_error: tuple[float, float] = OUTER_ERROR,
              near_gate: tuple[float, float] | None = None) -> np.ndarray:
        inner, outer = outer_error
        g = np.clip((outer - np.abs(state[..., 0])) / (outer - inner), 0.0, 1.0)
        if near_gate is None:
            return g
        rate = state[..., 1]  # |d x̃1/dt| = |x2 - ṙ|, since x̃1 = xd + r - x1
        if reference is not None:
            rate = rate - reference[..., 1]
        return g * cls._near_gate(state[..., 0], rate, near_gate)


@dataclass(frozen=True)
class PrecisionShaping:
    r"""``-w_abs |x̃1|/e_s + b 1[|x̃1| < δ]`` (module docstring), validated once.

    Parameters
    ----------
    band : float
        ``δ`` [m], positive.
    band_bonus : float
        ``b`` [-] per step inside the band, non-negative.
    abs_weight : float
        ``w_abs`` [-], non-negative.

    Raises
    ------
    ValueError
        For a negative or non-finite value, naming the argument.
    """

    band: float = 1e-3
    band_bonus: float = 0.0
    abs_weight: float = 0.0

    def __post_init__(self) -> None:
        require_positive("PrecisionReward.band", self.band)
        for name in ("band_bonus", "abs_weight"):
            require_non_negative(f"PrecisionReward.{name}", getattr(self, name))

    def __call__(self, error: Any, terminated: Any, error_scale: float) -> Any:
        """The added reward for errors ``x̃1`` [m] after a step; floats or arrays, so that the
        single-env wrapper and the native-vector-env path (:mod:`mt_gym.rl.vec_wrappers`)
        share it."""
        error = abs(error)
        inside = (error < self.band) & ~np.asarray(terminated, dtype=bool)
        return -self.abs_weight * error / error_scale + self.band_bonus * inside


class PrecisionReward(gym.Wrapper):
    """Adds :class:`PrecisionShaping` to the reward of an ``AgonistAntagonist-v0`` env (or a
    wrapper of one), whose ``info["state"]`` it reads; arguments as :class:`PrecisionShaping`."""

    def __init__(self, env: gym.Env, band: float = 1e-3, band_bonus: float = 0.0,
                 abs_weight: float = 0.0) -> None:
        super().__init__(env)
        self.shaping = PrecisionShaping(band, band_bonus, abs_weight)
        self._error_scale = float(plant_env(env).obs_scale[0])

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        shaping = float(self.shaping(float(info["state"][0]), terminated, self._error_scale))
        info["reward_shaping"] = shaping
        return obs, float(reward) + shaping, terminated, truncated, info


@dataclass(frozen=True)
class StartDraws:
    """Which episodes start moving, and from where: with probability ``fraction`` a state of
    :func:`mt_gym.benchmark.cases.random_states` with these ranges, else the env's own start.

    Parameters
    ----------
    fraction : float
        Share of moving starts, in ``[0, 1]``.
    error, speed, activation : float
        Ranges ``x̃1 ~ U(-error, error)`` [m], ``x2 ~ U(-speed, speed)`` [m/s],
        ``a_p ~ U(0, activation)``; positive (the benchmark's: 0.12, 0.3, 0.3).

    Raises
    ------
    ValueError
        For a value out of range, naming the argument.
    """

    fraction: float = 0.5
    error: float = 0.12
    speed: float = 0.3
    activation: float = 0.3

    def __post_init__(self) -> None:
        require_number("MovingStarts.fraction", self.fraction, 0, 1)
        for name in ("error", "speed", "activation"):
            require_positive(f"MovingStarts.{name}", getattr(self, name))

    def draw(self, rng: np.random.Generator, params: Any) -> np.ndarray | None:
        """A moving start state (6,), or ``None`` for the env's own start: one uniform draw,
        then the state's draws for a moving start."""
        from ..benchmark.cases import random_states

        if rng.random() >= self.fraction:
            return None
        return random_states(rng, 1, self.error, self.speed, self.activation, params)[0]


class LastExcitation(gym.ObservationWrapper):
    """The env's observation with the excitations ``(u1, u2)`` applied over the last step
    appended (``plant_env(env).last_action``: zeros after a reset), two more entries in
    ``[0, 1]``.

    Why: under an observation delay of ``d`` periods the observation is the state of ``d``
    periods ago, and the actions applied since are what moves it to the present one; a
    memoryless policy cannot know them. It sits over the env (after :class:`MovingStarts`,
    whose reset it sees) and under the action wrapper, which reads only the first 6 entries
    (:class:`ResidualLQR`) or none. :class:`mt_gym.rl.loading.TrainedAgent` keeps its own last
    excitations to rebuild the entries outside training.
    """

    #: Entries appended.
    SIZE = 2

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = self.extended_space(env.observation_space)

    @classmethod
    def extended_space(cls, space: gym.Space) -> gym.spaces.Box:
        """``space`` (a Box) with the :attr:`SIZE` entries in ``[0, 1]`` appended."""
        assert isinstance(space, gym.spaces.Box)
        return gym.spaces.Box(np.concatenate((space.low, np.zeros(cls.SIZE, space.dtype))),
                              np.concatenate((space.high, np.ones(cls.SIZE, space.dtype))),
                              dtype=space.dtype)

    def observation(self, observation: Any) -> np.ndarray:
        last = np.asarray(plant_env(self.env).last_action, dtype=observation.dtype)
        return np.concatenate((observation, last))


class MovingStarts(gym.Wrapper):
    """Starts a share of the episodes from moving states (:class:`StartDraws`, arguments as
    there), drawn from a generator of its own, seeded ``seed`` at a seeded reset (so sub-env
    ``i`` of a training run, seeded ``seed + i``, draws the same starts on either vector stack);
    a moving start is a second reset, from the drawn state, after the env's own. A reset with
    ``options`` is passed on unchanged."""

    def __init__(self, env: gym.Env, fraction: float = 0.5, error: float = 0.12,
                 speed: float = 0.3, activation: float = 0.3) -> None:
        super().__init__(env)
        self.starts = StartDraws(fraction, error, speed, activation)
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if options:
            return self.env.reset(seed=seed, options=options)
        out = self.env.reset(seed=seed)
        state = self.starts.draw(self._rng, plant_env(self.env).params)
        # a moving start replaces the rest start just drawn, so the env's stream of rest
        # starts does not depend on which episodes start moving (as on the native stack)
        return out if state is None else self.env.reset(options={"state": state})


#: Wrappers a hyperparameter file may name in ``env_wrapper`` (zoo-style dotted names).
WRAPPERS: dict[str, type[gym.Wrapper]] = {
    "mt_gym.rl.wrappers.LastExcitation": LastExcitation,
    "mt_gym.rl.wrappers.MovingStarts": MovingStarts,
    "mt_gym.rl.wrappers.PrecisionReward": PrecisionReward,
    "mt_gym.rl.wrappers.ResidualLQR": ResidualLQR,
    "mt_gym.rl.wrappers.ResidualTrackingLQR": ResidualTrackingLQR,
    "mt_gym.rl.wrappers.SignedExcitation": SignedExcitation,
    "mt_gym.rl.wrappers.SymmetricExcitation": SymmetricExcitation,
}
#: The action wrappers among :data:`WRAPPERS`: policy action -> excitations.
ACTION_WRAPPERS: dict[str, type[ResidualLQR] | type[SignedExcitation] | type[SymmetricExcitation]] = {
    "mt_gym.rl.wrappers.ResidualLQR": ResidualLQR,
    "mt_gym.rl.wrappers.ResidualTrackingLQR": ResidualTrackingLQR,
    "mt_gym.rl.wrappers.SignedExcitation": SignedExcitation,
    "mt_gym.rl.wrappers.SymmetricExcitation": SymmetricExcitation}
#: The wrappers that make the policy's interface (what it observes, what its action does):
#: an agent scored on another task keeps them; the others (starts, reward shaping) belong to
#: its training task.
POLICY_WRAPPERS = {**ACTION_WRAPPERS, "mt_gym.rl.wrappers.LastExcitation": LastExcitation}


def action_kwargs(wrappers: Sequence[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    """The arguments that an ``env_wrapper`` list of ``(name, kwargs)`` gives its action
    wrapper (``{}`` without one): what :func:`action_map` needs besides the names."""
    return next((dict(kwargs) for name, kwargs in wrappers if name in ACTION_WRAPPERS), {})


def action_map(wrapper_names: Sequence[str], kwargs: dict[str, Any] | None = None,
               ) -> Callable[[Any, Any], np.ndarray]:
    """The map ``(actions, observations) -> excitations`` that the ``env_wrapper`` entries
    ``wrapper_names`` apply (at most one action wrapper, with the arguments ``kwargs``; none:
    the actions are the excitations, clipped to ``[0, 1]`` as the env's action space). Only
    :class:`ResidualLQR` and :class:`ResidualTrackingLQR` read the observations (the env's,
    before normalisation).

    Raises
    ------
    ValueError
        If more than one action wrapper is listed, or ``kwargs`` are not its arguments.
    """
    found = [ACTION_WRAPPERS[n] for n in wrapper_names if n in ACTION_WRAPPERS]
    if len(found) > 1:
        raise ValueError(f"env_wrapper lists {len(found)} action wrappers; at most one of "
                         f"{sorted(ACTION_WRAPPERS)} may be used")
    wrapper = found[0] if found else None
    if wrapper is not None and issubclass(wrapper, ResidualLQR):
        return partial(wrapper.excitations, **wrapper.gate_kwargs(dict(kwargs or {})))
    if kwargs:
        raise ValueError(f"env_wrapper: only a residual action wrapper takes arguments, got "
                         f"{sorted(kwargs)}")
    if wrapper is not None:
        excitations = wrapper.excitations
        return lambda a, obs: excitations(a)
    return lambda a, obs: np.clip(np.asarray(a, dtype=np.float32), 0.0, 1.0)
