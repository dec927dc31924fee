"""A native Gymnasium vector environment: N cylinders stepped by one kernel call."""

from __future__ import annotations

import copy
import inspect
from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .config import EnvConfig
from .core import (
    B_FRIC,
    B_HYD,
    B_REASON,
    B_REWARD,
    INFO_SCALARS,
    OBS_NAMES,
    TERMINATION_REASONS,
    Batch,
)
from .drift import HYDRAULIC_FIELDS
from .params import FRICTION_FIELDS

__all__ = ["DHCVectorEnv", "reset_sub_envs"]

#: The keyword arguments of the environment's configuration (those of :class:`~dhc_env.env.DHCEnv`
#: but ``render_mode``), passed on to :meth:`EnvConfig.create`.
_ENV_KEYWORDS = frozenset(inspect.signature(EnvConfig.create).parameters)


class DHCVectorEnv(VectorEnv):
    r"""``num_envs`` independent digital hydraulic cylinders, stepped together by one kernel call.

    The vector form of :class:`~dhc_env.env.DHCEnv`: sub-env ``i`` behaves exactly (bit for bit:
    observations, rewards, terminations, truncations, infos) as ``gym.make(ID)`` of the same ID and
    keyword arguments, reset with the seed Gymnasium's ``SyncVectorEnv`` would give it, and stepped
    with the same actions. Each sub-env has its own generator, hence its own reference (tracking
    task), drift draw, initial state and sensor noise. The time limit (``max_episode_steps``,
    2000 steps by the registration) is applied inside.

    ```python
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import dhc_env
    >>> envs = gym.make_vec("DHC-Step-v0", num_envs=4, vectorization_mode="vector_entry_point")
    >>> obs, infos = envs.reset(seed=0)
    >>> obs.shape, infos["x"].shape
    ((4, 8), (4,))
    >>> obs, rewards, terminations, truncations, infos = envs.step(np.zeros((4, 1), dtype=np.float32))
    >>> rewards.shape, bool(terminations.any()), bool(truncations.any())
    ((4,), False, False)

    ```

    ## Spaces
    ``action_space`` is ``Box(-1, 1, (num_envs, 1), float32)`` (actions of shape ``(num_envs,)``
    are refused: the single env's action has shape ``(1,)``); ``observation_space`` is
    ``Box(-inf, inf, (num_envs, 8), float32)``. See :class:`~dhc_env.env.DHCEnv` for the entries.

    ## Seeding
    ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``; a list gives each sub-env its seed;
    ``None`` keeps each sub-env's generator (drawing a fresh one the first time), as
    ``SyncVectorEnv`` does. ``options`` apply to every sub-env reset by the call;
    ``options["reset_mask"]`` (bool, shape ``(num_envs,)``) resets only those sub-envs.

    ## Autoreset
    ``autoreset_mode`` as in Gymnasium 1.x (``metadata["autoreset_mode"]``):

    * ``NEXT_STEP`` (default, as ``SyncVectorEnv``): the step after a sub-env's episode ended
      resets it instead of stepping it (its action is ignored); that step returns the reset
      observation and info, reward 0 and ``terminated = truncated = False``.
    * ``SAME_STEP``: an ended sub-env is reset in the same step; the returned observation and
      info are the reset's, and ``info["final_obs"]`` / ``info["final_info"]`` hold the last ones.
    * ``DISABLED``: no autoreset; reset ended sub-envs with ``options={"reset_mask": ...}``.

    ## Info
    Gymnasium's vector format, a dict of arrays with a boolean mask ``"_key"`` per key (as
    ``SyncVectorEnv`` builds it from the sub-envs' info dicts): ``t, x, v, p, z, F_f, u, x_ref,
    v_ref, F_L`` (float64 arrays), ``friction`` (a dict of arrays, one per LuGre parameter) and,
    for terminated sub-envs, ``termination_reason`` (an object array).

    ## Arguments
    ```python
    DHCVectorEnv(num_envs=1, *, max_episode_steps=2000, autoreset_mode=AutoresetMode.NEXT_STEP,
                 num_threads=None, render_mode=None, **env_kwargs)
    ```
    * ``num_envs``: number of sub-envs, >= 1.
    * ``max_episode_steps``: the time limit [control steps]; ``None`` for none.
    * ``autoreset_mode``: an :class:`~gymnasium.vector.AutoresetMode` or its value (see Autoreset).
    * ``num_threads``: threads of a step from :data:`~dhc_env.plant.PARALLEL_MIN_BATCH` sub-envs on;
      default ``numba.get_num_threads()``.
    * ``render_mode``: ``None`` only (no rendering).
    * ``env_kwargs``: every keyword argument of :class:`~dhc_env.env.DHCEnv` except ``render_mode``
      (``task``, ``cylinder``, ``friction``, ``preset``, ``drift``, ``sensor_noise``,
      ``steps_per_rev``, ``integrator``, ``substeps``, ``dt``, ``duration``, ``random_init``,
      ``sensing``, ``delay``, ``version``), resolved by :meth:`~dhc_env.config.EnvConfig.create`,
      the one signature of the environment's configuration.

    Memory: the tracking task and random drift tabulate each sub-env's episode, 32 and 48 bytes
    per sub-env and control step (0.16 MB per sub-env at 2 s with both); fixed references and
    drifts share one table. Sensor noise adds a Python call per sub-env and step (each sub-env
    draws from its own generator).

    ## Stepping without Gymnasium's info dict
    Adapters to other vector APIs (:class:`~dhc_env.sb3.SB3VecEnv`) drive the sub-envs with
    :meth:`step_arrays` (one step of every sub-env, no autoreset, no info dict),
    :meth:`reset_rows` (reset some sub-envs) and :meth:`infos_list` (the per-sub-env info dicts
    of :class:`~dhc_env.env.DHCEnv`), instead of :meth:`step` and :meth:`reset`;
    :func:`reset_sub_envs` resets every sub-env with a seed and options of its own.

    ## Version History
    * v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        *,
        max_episode_steps: int | None = 2000,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        render_mode: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        try:
            mode = autoreset_mode if isinstance(autoreset_mode, AutoresetMode) else AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = [m.value for m in AutoresetMode]
            raise ValueError(
                f"autoreset_mode must be an AutoresetMode or one of {allowed}, got {autoreset_mode!r}"
            ) from None
        if num_threads is not None and (
            isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)) or num_threads < 1
        ):
            raise ValueError(f"num_threads must be None or an integer >= 1, got {num_threads!r}")
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (DHCVectorEnv does not render), got {render_mode!r}")
        unknown = sorted(set(env_kwargs) - _ENV_KEYWORDS)
        if unknown:
            raise TypeError(
                f"DHCVectorEnv got unexpected keyword arguments {unknown}; "
                f"the environment's are {sorted(_ENV_KEYWORDS)}"
            )
        self.config = EnvConfig.create(**env_kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = None
        # what controllers and tools read from a single env
        c = self.config
        self.task_name, self.reference, self.cylinder, self.friction, self.drift = (
            c.task_name,
            c.reference,
            c.cylinder,
            c.friction,
            c.drift,
        )
        self.integrator, self.substeps, self.dt, self.duration = c.integrator, c.substeps, c.dt, c.duration
        self.sensing, self.delay, self.version, self.nominal = c.sensing, c.delay, c.version, c.nominal

        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBS_NAMES),), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

        n = self.num_envs
        self._batch = Batch(self.config, n, num_threads)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._all = np.ones(n, dtype=np.bool_)
        self._actions = np.zeros(n)  # clipped actions of the current step
        self._all_read_only = np.ones(n, dtype=np.bool_)
        self._all_read_only.flags.writeable = False
        self._k_bound = 0  # >= every sub-env's step count (tables are extended when it reaches their end)
        self._never_reset: np.ndarray | None = np.ones(n, dtype=np.bool_)

    # ----- seeding ------------------------------------------------------------------------------
    # One generator and seed per sub-env, as SyncVectorEnv reports them: a tuple where VectorEnv
    # declares one Generator (and a setter), hence the two ignores.
    @property  # type: ignore[misc]
    def np_random(self) -> tuple[np.random.Generator, ...]:  # type: ignore[override]
        """The sub-envs' generators (drawn from fresh entropy where not seeded yet)."""
        for i, rng in enumerate(self._rngs):
            if rng is None:
                self._rngs[i], self._seeds[i] = seeding.np_random()
        return tuple(self._rngs)  # type: ignore[arg-type]

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:  # type: ignore[override]
        """The sub-envs' seeds (``-1`` where unknown), as ``SyncVectorEnv`` reports them."""
        self.np_random  # noqa: B018  (draws the missing generators)
        return tuple(self._seeds)

    # ----- reset ----------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs (or those of ``options["reset_mask"]``); see the class docstring.

        Implements ``gymnasium.vector.VectorEnv.reset``.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)  # type: ignore[arg-type]
            if len(seeds) != n:
                raise ValueError(f"seed: a list of seeds must have num_envs = {n} entries, got {len(seeds)}")
        options = dict(options) if options else {}
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(n)
        else:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},), got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one sub-env")
            rows = np.flatnonzero(mask)
        self._reset_rows(rows, [seeds[i] for i in rows], options)
        if mask is None:
            self._k_bound = 0
        return self._batch.obs.copy(), self._infos(None if mask is None else mask)

    def reset_rows(
        self,
        rows: Sequence[int] | np.ndarray,
        seeds: Sequence[int | None] | None = None,
        options: Mapping[str, Any] | None = None,
    ) -> np.ndarray:
        """Reset the sub-envs ``rows``, each as ``DHCEnv.reset`` would, without building an info dict.

        Parameters
        ----------
        rows : sequence of int
            Indices of the sub-envs to reset, distinct, in ``[0, num_envs)``.
        seeds : sequence of int or None, optional
            One seed per entry of ``rows``; ``None`` (or a ``None`` entry) keeps that sub-env's
            generator, drawing a fresh one the first time, as :meth:`reset` does.
        options : dict, optional
            Reset options of :class:`~dhc_env.env.DHCEnv` (e.g. ``"state"``), for every row.

        Returns
        -------
        numpy.ndarray
            The reset observations, float32 of shape ``(len(rows), 8)`` (a copy).

        Raises
        ------
        ValueError
            If a row is out of range or repeated, or ``seeds`` has not one entry per row.
        """
        idx = np.asarray(rows, dtype=np.intp).reshape(-1)
        n = self.num_envs
        if idx.size and (idx.min() < 0 or idx.max() >= n or np.unique(idx).size != idx.size):
            raise ValueError(f"rows must be distinct sub-env indices in [0, {n}), got {np.asarray(rows).tolist()}")
        row_seeds: list[int | None] = [None] * idx.size if seeds is None else list(seeds)
        if len(row_seeds) != idx.size:
            raise ValueError(f"seeds must have one entry per row ({idx.size}), got {len(row_seeds)}")
        self._reset_rows(idx, row_seeds, options)
        return self._batch.obs[idx]

    def copy_generators_from(self, other: DHCVectorEnv, rows: Sequence[int] | np.ndarray) -> None:
        """Give ``rows`` copies of ``other``'s generators of the same rows (drawn first where ``other`` has none).

        A twin env whose rows then reset with seed ``None`` draws the same episodes as ``other``'s
        rows resetting from the same generators: the same references, drift, initial state, sensor
        seeds and delay. (On v1 an episode draws from its generator only at its reset; v0's sensor
        noise also draws at every step, so the twin must take as many steps.)

        Parameters
        ----------
        other : DHCVectorEnv
            An env of as many sub-envs.
        rows : sequence of int
            Sub-envs of both.

        Raises
        ------
        ValueError
            If ``other`` has another number of sub-envs.
        """
        if other.num_envs != self.num_envs:
            raise ValueError(f"other must have num_envs = {self.num_envs}, got {other.num_envs}")
        gens = other.np_random  # draws the missing generators
        for i in np.asarray(rows, dtype=np.int64).reshape(-1):
            self._rngs[int(i)] = copy.deepcopy(gens[int(i)])
            self._seeds[int(i)] = other._seeds[int(i)]

    def _reset_rows(self, rows: np.ndarray, seeds: Sequence[int | None], options: Mapping[str, Any] | None) -> None:
        """Reset ``rows`` (``seeds[j]`` for ``rows[j]``), as ``DHCEnv.reset`` would each."""
        rngs = []
        for i, s in zip(rows, seeds, strict=True):
            rng = self._rngs[i]
            if s is not None:
                rng, self._seeds[i] = seeding.np_random(int(s))
            elif rng is None:
                rng, self._seeds[i] = seeding.np_random()
            self._rngs[i] = rng
            rngs.append(rng)
        # an int array indexes as the sequence of ints Batch.reset_rows takes
        self._batch.reset_rows(cast("Sequence[int]", rows), rngs, options)
        self._autoreset[rows] = False
        if self._never_reset is not None:
            self._never_reset[rows] = False
            if not self._never_reset.any():
                self._never_reset = None

    # ----- step -----------------------------------------------------------------------------------
    def _clip_actions(self, actions: Any, active: np.ndarray | None) -> np.ndarray:
        """Validate ``actions`` (shape ``(num_envs, 1)``, finite where stepped) and clip them to [-1, 1]."""
        n = self.num_envs
        try:
            raw = np.asarray(actions)
            a = np.asarray(raw, dtype=np.float64) if raw.dtype.kind in "biuf" else None
        except (TypeError, ValueError, OverflowError):
            a = None
        if a is None:  # strings, complex numbers, objects, ragged lists: refused, not converted
            raise ValueError(
                f"actions must be real numbers of shape ({n}, 1) in [-1, 1] (clipped), got {type(actions).__name__}"
            )
        if a.shape != (n, 1):
            raise ValueError(f"actions must have shape ({n}, 1), got shape {a.shape}")
        a = a.reshape(n)
        finite = np.isfinite(a)
        if not finite.all():
            bad = ~finite if active is None else ~finite & active
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"actions must be finite, got {float(a[i])!r} for sub-env {i} (allowed range [-1, 1], clipped)"
                )
        out = self._actions
        np.maximum(a, -1.0, out=out)
        return np.minimum(out, 1.0, out=out)

    def _advance(self, actions: Any, active: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step the ``active`` sub-envs (all if ``None``); return views ``(reward, terminated, truncated)``.

        Inactive rows' entries of the returned arrays are meaningless.
        """
        if self._never_reset is not None:
            raise ResetNeeded(
                f"reset() the vector env before step(): sub-envs {np.flatnonzero(self._never_reset).tolist()} "
                "were never reset"
            )
        a = self._clip_actions(actions, active)
        b = self._batch
        if self._k_bound + 2 > b.n_rows:  # a step reads table row k + 1: extend past the horizon if needed
            self._k_bound = int(b.k.max() if active is None else b.k[active].max(initial=0))
            b.ensure_rows(self._k_bound)
        b.step(a, self._all if active is None else active, self._rngs)
        self._k_bound += 1
        terminated = b.buf[B_REASON] != 0.0
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=np.bool_)
        else:
            truncated = b.k >= self.max_episode_steps
        return b.buf[B_REWARD], terminated, truncated

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env with its action (autoresetting as ``autoreset_mode`` says).

        Implements ``gymnasium.vector.VectorEnv.step``.
        """
        mode = self.autoreset_mode
        ended = self._autoreset
        if mode is AutoresetMode.DISABLED and ended.any():
            raise RuntimeError(
                f"sub-envs {np.flatnonzero(ended).tolist()} ended their episodes; with autoreset_mode DISABLED, "
                "reset them first: reset(options={'reset_mask': mask})"
            )
        resetting = mode is AutoresetMode.NEXT_STEP and ended.any()
        active = ~ended if resetting else None
        reward, terminated, truncated = self._advance(actions, active)
        rewards = reward.copy()
        if resetting:
            rows = np.flatnonzero(ended)
            terminated[rows] = False
            truncated[rows] = False
            rewards[rows] = 0.0
            self._reset_rows(rows, [None] * rows.size, None)
        done = terminated | truncated
        if mode is AutoresetMode.SAME_STEP and done.any():  # the last obs and info go to final_*
            rows = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in rows:
                final_obs[i] = self._batch.obs[i].copy()
            infos = {
                "final_obs": final_obs,
                "_final_obs": done.copy(),
                "final_info": self._infos(done, terminated),
                "_final_info": done.copy(),
            }
            self._reset_rows(rows, [None] * rows.size, None)
            infos.update(self._infos(None))
        else:
            infos = self._infos(None, terminated)
            if mode is not AutoresetMode.SAME_STEP:
                self._autoreset = done
        return self._batch.obs.copy(), rewards, terminated, truncated, infos

    def step_arrays(
        self, actions: Any, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every sub-env once, without autoreset and without Gymnasium's info dict.

        For adapters that reset ended sub-envs themselves (:meth:`reset_rows`) and build their own
        infos (:meth:`infos_list`). Every sub-env is stepped, whatever ``autoreset_mode`` says; an
        autoreset that :meth:`step` left pending is dropped. A sub-env stepped on after its episode
        ended continues from its last state.

        Parameters
        ----------
        actions : array_like
            Shape ``(num_envs, 1)``, finite; clipped to [-1, 1].
        active : numpy.ndarray, optional
            Bool ``(num_envs,)``: step only these sub-envs (the others keep their state; their
            entries of the returned arrays are meaningless). Default every sub-env.

        Returns
        -------
        obs : numpy.ndarray
            Observations after the step, float32 ``(num_envs, 8)``.
        rewards : numpy.ndarray
            Rewards, float64 ``(num_envs,)``.
        terminated : numpy.ndarray
            Whether each sub-env's state left its safe range, bool ``(num_envs,)``.
        truncated : numpy.ndarray
            Whether each sub-env reached ``max_episode_steps``, bool ``(num_envs,)``.

        Raises
        ------
        ValueError
            If ``actions`` has the wrong shape or a non-finite entry.
        gymnasium.error.ResetNeeded
            If a sub-env was never reset.
        """
        reward, terminated, truncated = self._advance(actions, active)
        self._autoreset[:] = False
        return self._batch.obs.copy(), reward.copy(), terminated, truncated

    def infos_list(self, rows: Sequence[int] | np.ndarray | None = None) -> list[dict[str, Any]]:
        """The info dicts of the sub-envs ``rows`` (all if ``None``), as :class:`~dhc_env.env.DHCEnv` gives them.

        Parameters
        ----------
        rows : sequence of int, optional
            Sub-env indices; default every sub-env.

        Returns
        -------
        list of dict
            One info dict per row (``t, x, v, ...``, ``friction``, ``hydraulics`` and, after a
            termination, ``termination_reason``), new dicts at every call.
        """
        return self._batch.infos(slice(None) if rows is None else np.asarray(rows, dtype=np.intp))

    # ----- infos ----------------------------------------------------------------------------------
    def _infos(self, mask: np.ndarray | None, terminated: np.ndarray | None = None) -> dict[str, Any]:
        """Gymnasium's vector info dict of the rows in ``mask`` (all if ``None``) from the info buffer.

        The values of the rows without info are 0, as ``SyncVectorEnv`` leaves them. One read-only
        mask array serves every key of the dict.
        """
        buf = self._batch.buf
        n = self.num_envs
        ncol = len(INFO_SCALARS) + len(FRICTION_FIELDS) + len(HYDRAULIC_FIELDS)
        if mask is None:
            vals = buf[:ncol].copy()
            have = self._all_read_only
        else:
            vals = np.where(mask, buf[:ncol], 0.0)
            have = mask.copy()
            have.flags.writeable = False
        info: dict[str, Any] = {}
        for j, key in enumerate(INFO_SCALARS):
            info[key] = vals[j]
            info["_" + key] = have
        for group, fields, first in (("friction", FRICTION_FIELDS, B_FRIC), ("hydraulics", HYDRAULIC_FIELDS, B_HYD)):
            sub: dict[str, Any] = {}
            for j, key in enumerate(fields):
                sub[key] = vals[first + j]
                sub["_" + key] = have
            info[group] = sub
            info["_" + group] = have
        if terminated is not None:
            term = terminated if mask is None else terminated & mask
            if term.any():
                reasons = np.full(n, None, dtype=object)
                for i in np.flatnonzero(term):
                    reasons[i] = TERMINATION_REASONS[int(buf[B_REASON, i])]
                info["termination_reason"] = reasons
                info["_termination_reason"] = term.copy()
        return info

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (implements ``gymnasium.vector.VectorEnv.close_extras``)."""


def reset_sub_envs(
    venv: DHCVectorEnv, seeds: Sequence[int | None], options: Sequence[Mapping[str, Any]]
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Reset every sub-env of ``venv``, sub-env ``i`` with ``seeds[i]`` and ``options[i]`` (an adapter's reset).

    One :meth:`DHCVectorEnv.reset` call when every sub-env has the same options, else one call per
    sub-env (with its ``reset_mask``), as SB3's ``VecEnv.reset`` needs after ``seed`` and
    ``set_options``.

    Parameters
    ----------
    venv : DHCVectorEnv
        The vector env.
    seeds : sequence of int or None
        One seed per sub-env (``None``: keep its generator).
    options : sequence of mapping
        One mapping of reset options per sub-env (empty: none).

    Returns
    -------
    tuple
        ``(obs, infos)``: the reset observations, float32 of shape ``(num_envs, 8)``, and one info
        dict per sub-env (:meth:`DHCVectorEnv.infos_list`).
    """
    if all(o == options[0] for o in options):
        obs, _ = venv.reset(seed=seeds, options=dict(options[0]) or None)
    else:  # different options per sub-env: one sub-env at a time
        for i in range(venv.num_envs):
            mask = np.zeros(venv.num_envs, dtype=np.bool_)
            mask[i] = True
            venv.reset(seed=seeds, options={**options[i], "reset_mask": mask})
        obs = venv._batch.obs.copy()  # what the last of those calls returned
    return obs, venv.infos_list()
