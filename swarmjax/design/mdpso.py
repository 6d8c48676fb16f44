"""Mixed-discrete particle swarm optimisation (after Chowdhury et al. 2013; SPEC 4.4) and the
morphology finalisation of paper 2.D (find the design whose talents are closest to learned ones).

evosax 0.3 ask/tell style on frozen :class:`State` / :class:`Params` dataclasses:

* :func:`init` places ``pop_size`` particles uniformly in the box (discrete variables on their values);
* :func:`ask` moves the swarm: ``v <- a v + b_l r1 (p - x) + b_g r2 (g - x) - c r3 (g - x)`` with
  ``p`` the particle's best, ``g`` the swarm's best and ``c`` the diversity coefficient below; the first
  call returns the initial positions unmoved so that they get evaluated;
* :func:`tell` records fitness (minimised) and constraint violation and updates the bests by
  feasibility first: a feasible point beats an infeasible one, two infeasible points compare by total
  violation, two feasible ones by fitness. NaN fitness counts as infeasible with infinite violation.

Diversity. ``D`` is the swarm's mean distance to the global best in the unit-scaled box, divided by
``sqrt(n_dims)`` (so ``D`` is in [0, 1]). The repulsion coefficient is ``c = gamma0 exp(-D / D0)``:
negligible while the swarm is spread out, and up to ``gamma0`` as it collapses, which keeps it
exploring instead of stagnating on the first good point. Discrete variables go to the nearest allowed
value ("nearest vertex"), except that with probability ``p = exp(-D / D0) / 2`` a variable instead
takes the lower or the upper neighbour of its continuous position at random, again more often when
the swarm has lost its diversity. These two formulas are our choice (SPEC 4.4 leaves them open).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarmjax import rng
from swarmjax._compile import device_array
from swarmjax.design import quadcopter
from swarmjax.design.nsga2 import default_params as _validated_bounds
from swarmjax.design.pareto import default_pareto, talent_bounds
from swarmjax.errors import SwarmjaxError


@struct.dataclass
class Params:
    """Swarm settings (SPEC 4.4 defaults) and the mixed search space.

    Attributes:
        lower, upper: ``f32[D]`` box bounds.
        discrete: ``bool[D]`` which variables take values from ``values`` only.
        values: ``f32[D, K]`` allowed values of discrete variables, ascending, rows padded by repeating
            their last value (rows of continuous variables are ignored).
        inertia, cognitive, social: ``a``, ``b_l`` and ``b_g`` of the velocity update.
        gamma0: largest diversity-repulsion coefficient.
        diversity_scale: ``D0``, the diversity below which repulsion and random rounding set in.
        pop_size: particles (static).
    """

    lower: jnp.ndarray
    upper: jnp.ndarray
    discrete: jnp.ndarray
    values: jnp.ndarray
    inertia: float = 0.5
    cognitive: float = 1.4
    social: float = 1.4
    gamma0: float = 0.3
    diversity_scale: float = 0.02
    pop_size: int = struct.field(pytree_node=False, default=150)


@struct.dataclass
class State:
    """The swarm.

    Attributes:
        x, velocity: ``f32[N, D]`` positions (discrete entries on allowed values) and velocities.
        best_x: ``f32[N, D]`` each particle's best position; ``best_fitness``, ``best_violation``: ``f32[N]``.
        global_x: ``f32[D]`` the swarm's best; ``global_fitness``, ``global_violation``: ``f32[]``.
        iteration: ``i32[]`` completed tells.
    """

    x: jnp.ndarray
    velocity: jnp.ndarray
    best_x: jnp.ndarray
    best_fitness: jnp.ndarray
    best_violation: jnp.ndarray
    global_x: jnp.ndarray
    global_fitness: jnp.ndarray
    global_violation: jnp.ndarray
    iteration: jnp.ndarray


def default_params(lower, upper, discrete=None, values=None, *, pop_size: int = 150, **overrides) -> Params:
    """:class:`Params` for the box ``[lower, upper]`` with optional discrete variables.

    Raises:
        SwarmjaxError: invalid bounds, or discrete variables without allowed values.
    """
    box = _validated_bounds(lower, upper)
    d = box.lower.shape[0]
    discrete = np.zeros(d, bool) if discrete is None else np.asarray(discrete, bool)
    values = np.zeros((d, 1), np.float32) if values is None else np.asarray(values, np.float32)
    if discrete.shape != (d,) or values.ndim != 2 or values.shape[0] != d:
        raise SwarmjaxError(
            f"discrete must be bool[{d}] and values f32[{d}, K], got {discrete.shape} and {values.shape}"
        )
    if pop_size < 2:
        raise SwarmjaxError(f"pop_size must be at least 2, got {pop_size}")
    return Params(
        lower=box.lower,
        upper=box.upper,
        discrete=device_array(discrete),
        values=device_array(np.sort(values, axis=1)),
        pop_size=pop_size,
        **overrides,
    )


def _round_discrete(x, u, p_random, params: Params):
    """Discrete entries of ``x: f32[N, D]`` moved onto allowed values: the nearest one, or with
    probability ``p_random`` (per entry, decided by uniforms ``u: f32[N, D]``) the lower or upper
    neighbour at random."""
    table = params.values[None, :, :]
    above = jnp.sum(table < x[..., None], axis=-1)
    k = params.values.shape[1]
    upper = jnp.take_along_axis(table, jnp.minimum(above, k - 1)[..., None], axis=-1)[..., 0]
    lower = jnp.take_along_axis(table, jnp.maximum(above - 1, 0)[..., None], axis=-1)[..., 0]
    nearest = jnp.where(jnp.abs(x - lower) <= jnp.abs(upper - x), lower, upper)
    # Given u < p_random, u / p_random is uniform again and picks the neighbour.
    random_pick = jnp.where(u / jnp.maximum(p_random, 1e-12) < 0.5, lower, upper)
    snapped = jnp.where(u < p_random, random_pick, nearest)
    return jnp.where(params.discrete, snapped, x)


def diversity(state: State, params: Params) -> jnp.ndarray:
    """``D`` in [0, 1]: mean unit-box distance of the particles to the global best over ``sqrt(D)``."""
    span = jnp.where(params.upper > params.lower, params.upper - params.lower, 1.0)
    gap = (state.x - state.global_x) / span
    return jnp.mean(jnp.linalg.norm(gap, axis=-1)) / jnp.sqrt(state.x.shape[-1])


def init(key: jax.Array, params: Params) -> State:
    """Particles uniform in the box (discrete entries on their nearest values), at rest, unevaluated."""
    n, d = params.pop_size, params.lower.shape[0]
    u = jax.random.uniform(key, (n, d))
    x = _round_discrete(params.lower + u * (params.upper - params.lower), u, 0.0, params)
    inf = jnp.full((n,), jnp.inf)
    return State(
        x=x,
        velocity=jnp.zeros((n, d)),
        best_x=x,
        best_fitness=inf,
        best_violation=inf,
        global_x=x[0],
        global_fitness=jnp.inf,
        global_violation=jnp.inf,
        iteration=jnp.zeros((), jnp.int32),
    )


def ask(key: jax.Array, state: State, params: Params) -> tuple[jnp.ndarray, State]:
    """Positions ``f32[N, D]`` to evaluate next, and the state with the new velocities."""
    n, d = state.x.shape
    r1, r2, r3, u_round = rng.uniforms(key, (n, d), (n, d), (n, d), (n, d))
    closeness = jnp.exp(-diversity(state, params) / params.diversity_scale)
    to_global = state.global_x - state.x
    velocity = (
        params.inertia * state.velocity
        + params.cognitive * r1 * (state.best_x - state.x)
        + params.social * r2 * to_global
        - params.gamma0 * closeness * r3 * to_global
    )
    moved = jnp.clip(state.x + velocity, params.lower, params.upper)
    moved = _round_discrete(moved, u_round, 0.5 * closeness, params)
    first = state.iteration == 0
    # The initial positions have not been evaluated yet, so the first ask hands them out unmoved.
    x = jnp.where(first, state.x, moved)
    return x, state.replace(x=x, velocity=jnp.where(first, state.velocity, x - state.x))


def _better(f_a, v_a, f_b, v_b):
    """Feasibility-first comparison: is (fitness, violation) ``a`` strictly better than ``b``?"""
    return jnp.where((v_a <= 0) & (v_b <= 0), f_a < f_b, v_a < v_b)


def tell(
    x: jnp.ndarray, fitness: jnp.ndarray, state: State, params: Params, violation: Optional[jnp.ndarray] = None
) -> State:
    """Record ``fitness: f32[N]`` (minimised) and constraint ``violation: f32[N]`` (>= 0; 0 feasible)
    of positions ``x`` and update personal and global bests feasibility-first."""
    del params  # kept for the evosax-style signature
    violation = jnp.zeros_like(fitness) if violation is None else violation
    violation = jnp.where(jnp.isnan(fitness) | jnp.isnan(violation), jnp.inf, violation)
    fitness = jnp.where(jnp.isnan(fitness), jnp.inf, fitness)
    improved = _better(fitness, violation, state.best_fitness, state.best_violation)
    best_x = jnp.where(improved[:, None], x, state.best_x)
    best_fitness = jnp.where(improved, fitness, state.best_fitness)
    best_violation = jnp.where(improved, violation, state.best_violation)
    # Rank by violation first, then fitness, to find the swarm's best personal best.
    leader = jnp.lexsort((best_fitness, jnp.where(best_violation > 0, best_violation, 0.0)))[0]
    take = _better(best_fitness[leader], best_violation[leader], state.global_fitness, state.global_violation)
    return state.replace(
        x=x,
        best_x=best_x,
        best_fitness=best_fitness,
        best_violation=best_violation,
        global_x=jnp.where(take, best_x[leader], state.global_x),
        global_fitness=jnp.where(take, best_fitness[leader], state.global_fitness),
        global_violation=jnp.where(take, best_violation[leader], state.global_violation),
        iteration=state.iteration + 1,
    )


# --------------------------------------------------------------------------------------------------
# Morphology finalisation
# --------------------------------------------------------------------------------------------------

#: A normalised talent error at or below this counts as reaching the target (1 % of the talent spans).
REACHED_TOLERANCE = 0.01


def quadcopter_params(pop_size: int = 150) -> Params:
    """The quadcopter's mixed search space (cell counts and propeller sizes discrete)."""
    return default_params(
        quadcopter.LOWER, quadcopter.UPPER, quadcopter.DISCRETE, quadcopter.discrete_table(), pop_size=pop_size
    )


def talent_error(talents: jnp.ndarray, target: jnp.ndarray, scale: jnp.ndarray) -> jnp.ndarray:
    """Normalised talent error ``||(talents - target) / scale||_2`` (paper Eq. 13 on scaled talents)."""
    return jnp.linalg.norm((talents - target) / scale, axis=-1)


def _design_violation(x: jnp.ndarray) -> jnp.ndarray:
    return jnp.sum(jnp.maximum(jax.vmap(quadcopter.constraints)(x), 0.0), axis=-1)


@partial(jax.jit, static_argnames=("n_iter",))
def _finalize(key, target, scale, params: Params, *, n_iter: int):
    k_init, k_loop = jax.random.split(key)

    def iteration(state, k):
        x, state = ask(k, state, params)
        error = talent_error(jax.vmap(quadcopter.talents)(x), target, scale)
        state = tell(x, error, state, params, _design_violation(x))
        return state, (state.global_fitness, state.global_violation)

    state, trace = jax.lax.scan(iteration, init(k_init, params), jax.random.split(k_loop, n_iter))
    return state.global_x, state.global_fitness, state.global_violation, trace


class Finalized(NamedTuple):
    """Result of :func:`finalize`.

    Attributes:
        design: ``{variable: value}`` of the best feasible design found.
        x: ``f32[D]`` the same design as a vector.
        talents: ``f32[3]`` its talents; ``target``: ``f32[3]`` the requested ones.
        error: normalised talent error (see :func:`talent_error`).
        reached: ``error <= REACHED_TOLERANCE``; when False the target is (as far as the search can
            tell) unreachable by any feasible design, and ``design`` is the closest feasible one.
        history: ``f32[n_iter]`` best error after each iteration (inf while nothing was feasible).
    """

    design: dict
    x: np.ndarray
    talents: np.ndarray
    target: np.ndarray
    error: float
    reached: bool
    history: np.ndarray


def default_scale() -> np.ndarray:
    """Talent spans of the shipped Pareto model: the units in which talent errors are measured."""
    lo, hi = talent_bounds(default_pareto())
    return np.asarray(hi) - np.asarray(lo)


def finalize(target_talents, *, key: jax.Array, pop_size: int = 150, n_iter: int = 80, scale=None) -> Finalized:
    """The feasible design whose talents are closest to ``target_talents`` (search, cruise m/s, range m).

    Args:
        target_talents: ``f32[3]`` the learned talents (paper Y*_TL).
        key: PRNG key.
        pop_size, n_iter: swarm size and iterations (paper: 150 x 80).
        scale: ``f32[3]`` talent units of the error (default: :func:`default_scale`).

    Raises:
        SwarmjaxError: the target is not three finite numbers, or no feasible design was found.
    """
    target = np.asarray(target_talents, np.float32)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise SwarmjaxError(
            f"target talents must be three finite numbers (search, cruise, range), got {target_talents}"
        )
    scale = default_scale() if scale is None else np.asarray(scale, np.float32)
    x, error, violation, (history, _) = _finalize(
        key, target, scale, quadcopter_params(pop_size), n_iter=n_iter
    )
    if float(violation) > 0:
        raise SwarmjaxError("MDPSO found no feasible design; increase --pop or --iters")
    x = np.asarray(x)
    error = float(error)
    return Finalized(
        design=quadcopter.to_dict(x),
        x=x,
        talents=np.asarray(quadcopter.batch_talents(x[None]))[0],
        target=target,
        error=error,
        reached=error <= REACHED_TOLERANCE,
        history=np.asarray(history),
    )
