"""NSGA-II (Deb et al. 2002), jitted, with independent runs ``vmap``ped in one call (SPEC 4.2).

Operators: binary tournament on (rank, crowding distance), simulated binary crossover (SBX, Deb and
Agrawal 1995, bounded form), polynomial mutation (Deb and Goyal 1996, bounded form), and
(mu + lambda) survival by fast non-dominated sort and crowding distance. Constraints follow Deb's
feasibility rules (Deb 2000) through *constrained domination*: a feasible design dominates an infeasible
one, of two infeasible designs the smaller total violation dominates, and two feasible ones compare by
Pareto dominance. Ranking with that relation makes the tournament and the survival respect the rules.

Invalid evaluations: a design whose objectives are not all finite (NaN or +-inf) or whose constraints
contain NaN counts as infeasible with infinite violation, so it loses to every valid design and is
never reported feasible; its objectives are returned unchanged so the caller can see them.

Two ways in:

* :func:`minimize` runs whole optimisations of a pure function (all runs and generations in one
  ``jit``; repeated calls with the same function and sizes reuse one compilation);
* the evosax-style :func:`initial_population` / :func:`init` / :func:`ask` / :func:`tell` functions
  on a frozen :class:`State`, for callers that evaluate designs themselves (e.g. an outer loop whose
  objective is a training run).

Generations are counted as pymoo counts them: the initial population is generation 1, so ``n_gen``
generations evaluate ``pop_size * n_gen`` designs.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.extend.random import threefry_2x32

from swarmjax.design._rng import uniforms
from swarmjax.errors import SwarmjaxError

Objective = Callable[[jnp.ndarray], jnp.ndarray]


@struct.dataclass
class Params:
    """Search-space bounds and operator settings (defaults from SPEC 4.2, as in Deb et al. 2002).

    Attributes:
        lower, upper: ``f32[D]`` box bounds (``lower == upper`` fixes a variable).
        crossover_prob: probability that a parent pair is recombined by SBX.
        crossover_eta: SBX distribution index (larger keeps children nearer their parents).
        crossover_var_prob: probability that SBX touches each variable of a recombined pair.
        mutation_eta: polynomial-mutation distribution index.
        mutation_prob: per-variable mutation probability (``1 / D`` by default).
    """

    lower: jnp.ndarray
    upper: jnp.ndarray
    crossover_prob: float = 0.9
    crossover_eta: float = 15.0
    crossover_var_prob: float = 0.5
    mutation_eta: float = 20.0
    mutation_prob: float = 0.1


@struct.dataclass
class State:
    """One population and its ranking.

    Attributes:
        x: ``f32[N, D]`` designs.
        f: ``f32[N, M]`` objectives as evaluated (minimised).
        violation: ``f32[N]`` total constraint violation (0 when feasible, inf when invalid).
        rank: ``i32[N]`` non-domination rank (0 is the first front).
        crowding: ``f32[N]`` crowding distance within the front (inf at the front's extremes).
        generation: ``i32[]`` generations so far, the initial population being generation 1.
    """

    x: jnp.ndarray
    f: jnp.ndarray
    violation: jnp.ndarray
    rank: jnp.ndarray
    crowding: jnp.ndarray
    generation: jnp.ndarray


class History(NamedTuple):
    """Per-generation populations of :func:`minimize`: ``f: f32[R, G, N, M]`` and ``feasible: bool[R, G, N]``."""

    f: jnp.ndarray
    feasible: jnp.ndarray


class Result(NamedTuple):
    """Final populations of :func:`minimize` over ``R`` runs.

    Attributes:
        x: ``f32[R, N, D]`` designs.
        f: ``f32[R, N, M]`` objectives.
        feasible: ``bool[R, N]`` all constraints ``<= 0`` and every value valid.
        history: :class:`History` when asked for, else ``None``.
    """

    x: jnp.ndarray
    f: jnp.ndarray
    feasible: jnp.ndarray
    history: Optional[History] = None


def default_params(lower, upper, **overrides) -> Params:
    """:class:`Params` for the box ``[lower, upper]``, validated, with ``mutation_prob = 1 / D``.

    Raises:
        SwarmjaxError: the bounds are not finite 1-D arrays of one length, or ``lower > upper``.
    """
    lo, hi = np.asarray(lower, np.float32), np.asarray(upper, np.float32)
    if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
        raise SwarmjaxError(f"lower and upper must be 1-D arrays of one length, got shapes {lo.shape} and {hi.shape}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise SwarmjaxError("bounds must be finite numbers")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise SwarmjaxError(f"lower bound {lo[i]:g} exceeds upper bound {hi[i]:g} for variable {i}; swap them")
    settings = {"mutation_prob": 1.0 / lo.size, **overrides}
    return Params(lower=jnp.asarray(lo), upper=jnp.asarray(hi), **settings)


# --------------------------------------------------------------------------------------------------
# Ranking: constrained domination, non-dominated sort, crowding distance
# --------------------------------------------------------------------------------------------------


def total_violation(f: jnp.ndarray, g: jnp.ndarray) -> jnp.ndarray:
    """Total constraint violation ``f32[N]`` of objectives ``f32[N, M]`` and constraints ``f32[N, C]``:
    the sum of positive constraint values, and inf for invalid evaluations (see the module notes)."""
    invalid = ~jnp.all(jnp.isfinite(f), axis=-1) | jnp.any(jnp.isnan(g), axis=-1)
    return jnp.where(invalid, jnp.inf, jnp.sum(jnp.maximum(g, 0.0), axis=-1))


def _ranking_objectives(f: jnp.ndarray, violation: jnp.ndarray) -> jnp.ndarray:
    # Invalid designs only ever meet each other in a comparison, so any finite stand-in keeps the
    # crowding arithmetic free of NaN.
    return jnp.where(jnp.isinf(violation)[:, None], 0.0, f)


def _feasibility_rules(pareto, v_a, v_b):
    """Deb's rules on top of Pareto dominance ``pareto: bool[...]`` for violations ``v_a, v_b`` (broadcast)."""
    feasible_a, feasible_b = v_a <= 0, v_b <= 0
    return jnp.where(feasible_a & feasible_b, pareto, feasible_a & ~feasible_b | (~feasible_b & (v_a < v_b)))


def constrained_dominates(f_a, v_a, f_b, v_b) -> jnp.ndarray:
    """Does design ``a`` (objectives ``f32[..., M]``, violation ``f32[...]``) dominate ``b`` under Deb's
    feasibility rules? Broadcasts over leading axes."""
    pareto = jnp.all(f_a <= f_b, axis=-1) & jnp.any(f_a < f_b, axis=-1)
    return _feasibility_rules(pareto, v_a, v_b)


def _weak_dominance_both_ways(f: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``bool[K, K]`` pair for ``f: f32[K, M]``: ``[i, j]`` says ``f[i] <= f[j]``, resp. ``f[i] >= f[j]``,
    in every objective.

    Comparing objective planes ``[M, K, K]`` and reducing over the leading axis vectorises on CPU;
    reducing a trailing axis of length ``M`` does not, and neither does transposing a ``[K, K]`` result.
    """
    a, b = f.T[:, :, None], f.T[:, None, :]
    return jnp.all(a <= b, axis=0), jnp.all(a >= b, axis=0)


def _dominates_and_copies(f, violation):
    """Constrained domination ``bool[K, K]`` (as :func:`dominates`) and the copy matrix ``bool[K, K]``
    (equal objectives) of ``f: f32[K, M]`` with violations ``f32[K]``."""
    # Strict Pareto dominance is weak dominance one way only, and exact copies weakly dominate
    # each other both ways: one pass over the objective planes serves the ranking and the crowding.
    le, ge = _weak_dominance_both_ways(f)
    same = le & ge
    return _feasibility_rules(le & ~ge, violation[:, None], violation[None, :]), same


def dominates(f: jnp.ndarray, violation: jnp.ndarray) -> jnp.ndarray:
    """Constrained-domination matrix ``bool[K, K]``: entry ``[i, j]`` says design ``i`` dominates ``j``."""
    return _dominates_and_copies(f, violation)[0]


def non_dominated_rank(dom: jnp.ndarray, n_needed: Optional[int] = None) -> jnp.ndarray:
    """Front index ``i32[K]`` of each design from a domination matrix ``bool[K, K]``.

    Fronts are peeled one per loop step. With ``n_needed``, peeling stops once that many designs are
    ranked (survival needs no more); the rest get rank ``K``.
    """
    k = dom.shape[0]
    stop = k if n_needed is None else n_needed

    def unfinished(carry):
        remaining, _, _ = carry
        return jnp.any(remaining) & (k - jnp.sum(remaining) < stop)

    def peel(carry):
        remaining, rank, r = carry
        front = remaining & ~jnp.any(dom & remaining[:, None], axis=0)
        return remaining & ~front, jnp.where(front, r, rank), r + 1

    start = (jnp.ones(k, bool), jnp.full(k, k, jnp.int32), jnp.zeros((), jnp.int32))
    _, rank, _ = jax.lax.while_loop(unfinished, peel, start)
    return rank


def crowding_distance(f: jnp.ndarray, rank: jnp.ndarray) -> jnp.ndarray:
    """Crowding distance ``f32[K]`` of objectives ``f32[K, M]`` within each front of ``rank: i32[K]``.

    Per objective, a design's contribution is the gap between its neighbours in its front divided by
    the front's extent in that objective (0 when the front is flat there); front extremes get inf,
    and exact copies of an earlier design get 0. One sort by (rank, value) per objective lines every
    front up; a front then occupies the sorted positions from (designs of lower rank) to (designs of
    lower or equal rank) - 1, counted per design by dense comparison (cheaper to compile and run on
    CPU than segment reductions or scans).
    """
    le, ge = _weak_dominance_both_ways(f)
    return _crowding(f, rank, le & ge)


def _crowding(f, rank, same):
    """:func:`crowding_distance` given the copy matrix ``same: bool[K, K]`` (equal objectives)."""
    k = f.shape[0]
    index = jnp.arange(k)
    lower_rank = rank[None, :] < rank[:, None]
    first_of_front = jnp.sum(lower_rank, axis=1)
    last_of_front = k - 1 - jnp.sum(lower_rank, axis=0)

    def one_objective(values):
        order = jnp.lexsort((values, rank))
        v = values[order]
        start, end = first_of_front[order], last_of_front[order]
        span = v[end] - v[start]
        v_prev = jnp.concatenate([v[:1], v[:-1]])
        v_next = jnp.concatenate([v[1:], v[-1:]])
        gap = jnp.where(span > 0, (v_next - v_prev) / jnp.where(span > 0, span, 1.0), 0.0)
        return jnp.zeros(k).at[order].set(jnp.where((index == start) | (index == end), jnp.inf, gap))

    distance = jnp.sum(jax.vmap(one_objective, in_axes=1)(f), axis=0)
    # A copy of an earlier design in objective space adds no diversity: give it none, so survival
    # drops copies first (as pymoo does); otherwise copies crowd out distinct designs.
    copy = jnp.any(same & (index[None, :] < index[:, None]), axis=1)
    return jnp.where(copy, 0.0, distance)


def _rank_and_crowd(f, violation, n_needed=None):
    fr = _ranking_objectives(f, violation)
    dom, same = _dominates_and_copies(fr, violation)
    rank = non_dominated_rank(dom, n_needed)
    return rank, _crowding(fr, rank, same)


def non_dominated(f: jnp.ndarray, valid: Optional[jnp.ndarray] = None) -> jnp.ndarray:
    """Mask ``bool[K]`` of the designs that no other valid design Pareto-dominates (minimisation).

    Args:
        f: ``f32[K, M]`` objectives.
        valid: ``bool[K]`` designs to consider (e.g. the feasible ones); others are never in the mask.
    """
    valid = jnp.all(jnp.isfinite(f), axis=-1) if valid is None else valid & jnp.all(jnp.isfinite(f), axis=-1)
    violation = jnp.where(valid, 0.0, jnp.inf)
    dom = dominates(_ranking_objectives(f, violation), violation)
    return valid & ~jnp.any(dom & valid[:, None], axis=0)


# --------------------------------------------------------------------------------------------------
# Variation: tournament, SBX, polynomial mutation
# --------------------------------------------------------------------------------------------------


def _tournament(u, rank, crowding, n):
    """Indices ``i32[n]`` of binary-tournament winners: lower rank wins, then larger crowding distance.

    Contestants come from random permutations of the population (``u: f32[R, N]`` uniforms, sorted
    row by row, ``R * N >= 2 n``), so every design enters about the same number of tournaments. With
    contestants drawn independently instead, some designs never compete and convergence is measurably
    slower (ZDT1, pop 40 x 60 generations, 12 runs: hypervolume 0.41 instead of 0.49).
    """
    perm = jnp.argsort(u, axis=1).reshape(-1)
    a, b = perm[:n], perm[n : 2 * n]
    a_wins = (rank[a] < rank[b]) | ((rank[a] == rank[b]) & (crowding[a] >= crowding[b]))
    return jnp.where(a_wins, a, b)


def _pow(base, exponent):
    # XLA's CPU backend lowers ``**`` with a non-integer exponent to scalar libm calls; exp and log
    # vectorise, which makes SBX 2.3x faster (bases here are >= 0, and 0 maps to 0 as it should).
    return jnp.exp(exponent * jnp.log(base))


def _sbx(draws, p1, p2, params: Params):
    """Two children ``f32[P, D]`` from parent pairs ``p1, p2: f32[P, D]`` by bounded SBX.

    ``draws`` holds uniform arrays ``(f32[P, 1], f32[P, D], f32[P, D])``: whether each pair recombines,
    the spread, and which variables recombine and whether the children swap them. The last serves
    twice: ``w < q`` selects the variable, and given that, ``w / q`` is uniform again and decides the swap.
    """
    u_pair, u, w = draws
    lo, hi = params.lower, params.upper
    y1, y2 = jnp.minimum(p1, p2), jnp.maximum(p1, p2)
    gap = y2 - y1
    safe_gap = jnp.where(gap > 1e-14, gap, 1.0)
    power = 1.0 / (params.crossover_eta + 1.0)

    def spread(room):
        # The spread factor is drawn from SBX's polynomial density truncated to keep the child in bounds.
        beta = 1.0 + 2.0 * room / safe_gap
        alpha = 2.0 - _pow(beta, -(params.crossover_eta + 1.0))
        ua = u * alpha
        return _pow(jnp.where(u <= 1.0 / alpha, ua, 1.0 / jnp.maximum(2.0 - ua, 1e-30)), power)

    c1 = 0.5 * (y1 + y2 - spread(y1 - lo) * gap)
    c2 = 0.5 * (y1 + y2 + spread(hi - y2) * gap)
    c1, c2 = jnp.clip(c1, lo, hi), jnp.clip(c2, lo, hi)
    swap = w / params.crossover_var_prob < 0.5
    c1, c2 = jnp.where(swap, c2, c1), jnp.where(swap, c1, c2)
    cross = (u_pair < params.crossover_prob) & (w < params.crossover_var_prob) & (gap > 1e-14)
    return jnp.where(cross, c1, p1), jnp.where(cross, c2, p2)


def _polynomial_mutation(u, x, params: Params):
    """Designs ``f32[N, D]`` with each variable mutated with probability ``mutation_prob``.

    One uniform ``u: f32[N, D]`` per variable serves twice: ``u < p`` decides the mutation, and given
    that, ``u / p`` is again uniform on [0, 1) and draws the perturbation (one draw instead of two).
    """
    lo, hi = params.lower, params.upper
    span = hi - lo
    safe_span = jnp.where(span > 0, span, 1.0)
    mutate = (u < params.mutation_prob) & (span > 0)
    u = jnp.minimum(u / params.mutation_prob, 1.0 - 1e-7)
    eta = params.mutation_eta
    left = u < 0.5
    # The perturbation's density vanishes at the bound on the side it moves towards.
    # (clamped at 0: rounding can push it a hair below, where the logarithm in _pow is NaN)
    room = jnp.maximum(1.0 - jnp.where(left, x - lo, hi - x) / safe_span, 0.0)
    weight = jnp.where(left, 1.0 - 2.0 * u, 2.0 * u - 1.0)
    base = jnp.where(left, 2.0 * u, 2.0 * (1.0 - u)) + weight * _pow(room, eta + 1.0)
    magnitude = _pow(base, 1.0 / (eta + 1.0))
    delta = jnp.where(left, magnitude - 1.0, 1.0 - magnitude)
    return jnp.clip(jnp.where(mutate, x + delta * span, x), lo, hi)


# --------------------------------------------------------------------------------------------------
# Ask / tell
# --------------------------------------------------------------------------------------------------


def initial_population(key: jax.Array, params: Params, pop_size: int) -> jnp.ndarray:
    """``pop_size`` designs ``f32[N, D]`` uniform in the bounds."""
    u = jax.random.uniform(key, (pop_size, params.lower.shape[0]))
    return params.lower + u * (params.upper - params.lower)


def _constraint_values(g, n):
    return jnp.zeros((n, 0)) if g is None else jnp.asarray(g, jnp.float32).reshape(n, -1)


def empty_state(x: jnp.ndarray, n_obj: int) -> State:
    """A population of placeholders shaped like ``x: f32[N, D]`` that every evaluated design beats
    (:func:`tell` ranks them below even invalid designs).

    Telling the initial population to it (see :func:`init`) ranks the first generation with the same
    code as every later one, so :func:`minimize` compiles the ranking once.
    """
    n = x.shape[0]
    return State(
        x=x,
        f=jnp.zeros((n, n_obj)),
        violation=jnp.full((n,), jnp.inf),
        rank=jnp.full((n,), n, jnp.int32),
        crowding=jnp.zeros((n,)),
        generation=jnp.zeros((), jnp.int32),
    )


def init(x: jnp.ndarray, f: jnp.ndarray, g: Optional[jnp.ndarray], params: Params) -> State:
    """The :class:`State` of an evaluated initial population ``x: f32[N, D]``, ``f: f32[N, M]`` with
    constraints ``g: f32[N, C]`` (``None`` when unconstrained); its generation is 1."""
    return tell(x, f, g, empty_state(x, f.shape[-1]), params)


def _draw_shapes(n: int, d: int) -> tuple[tuple[int, ...], ...]:
    """Shapes of the uniforms one generation of ``n`` designs in ``d`` variables consumes:
    tournament permutations, then SBX's three arrays (see :func:`_sbx`), then mutation."""
    n_pairs = (n + 1) // 2
    n_perms = -(-4 * n_pairs // n)  # two contestants for each of the 2 * n_pairs parents
    return (n_perms, n), (n_pairs, 1), (n_pairs, d), (n_pairs, d), (n, d)


def _offspring(draws, state: State, params: Params) -> jnp.ndarray:
    """``N`` offspring ``f32[N, D]`` of ``state`` from uniforms shaped by :func:`_draw_shapes`."""
    u_sel, *u_sbx, u_mut = draws
    n = state.x.shape[0]
    n_pairs = u_sbx[0].shape[0]
    parents = state.x[_tournament(u_sel, state.rank, state.crowding, 2 * n_pairs)]
    c1, c2 = _sbx(u_sbx, parents[:n_pairs], parents[n_pairs:], params)
    return _polynomial_mutation(u_mut, jnp.concatenate([c1, c2])[:n], params)


def ask(key: jax.Array, state: State, params: Params) -> jnp.ndarray:
    """``N`` offspring ``f32[N, D]`` by tournament selection, SBX and polynomial mutation."""
    return _offspring(uniforms(key, *_draw_shapes(*state.x.shape)), state, params)


def tell(x: jnp.ndarray, f: jnp.ndarray, g: Optional[jnp.ndarray], state: State, params: Params) -> State:
    """(mu + lambda) survival of the current population and the evaluated offspring ``x, f, g``."""
    del params
    n = state.x.shape[0]
    x_all = jnp.concatenate([state.x, x])
    f_all = jnp.concatenate([state.f, f])
    v_all = jnp.concatenate([state.violation, total_violation(f, _constraint_values(g, x.shape[0]))])
    rank, crowding = _rank_and_crowd(f_all, v_all, n_needed=n)
    # The placeholders of an empty state (generation 0) tie with invalid designs in the ranking;
    # ordering them after every rank keeps them out of the first generation.
    placeholder = (jnp.arange(2 * n) < n) & (state.generation == 0)
    # Survivors keep the rank and crowding they had in the merged population, as in Deb et al. 2002.
    keep = jnp.lexsort((-crowding, jnp.where(placeholder, 2 * n + 1, rank)))[:n]
    return State(
        x=x_all[keep],
        f=f_all[keep],
        violation=v_all[keep],
        rank=rank[keep],
        crowding=crowding[keep],
        generation=state.generation + 1,
    )


# --------------------------------------------------------------------------------------------------
# Whole optimisations
# --------------------------------------------------------------------------------------------------


def _evaluate(fn, constraints, x):
    f = jax.vmap(fn)(x)
    g = None if constraints is None else jax.vmap(constraints)(x)
    return f, g


def _stream_uniforms(key: jnp.ndarray, stream: jnp.ndarray, shapes) -> list[jnp.ndarray]:
    """Independent ``U[0, 1)`` arrays of ``shapes`` for one stream (run and generation) of ``key: u32[2]``.

    Threefry is a counter-based generator: hashing the counter pairs ``(stream, 0 .. S - 1)`` gives
    every run and generation its own numbers from one hash in the whole program. Deriving keys with
    ``split`` or ``fold_in`` would add a hash per call site, and each costs about 0.3 s of compilation.
    """
    sizes = [math.prod(s) for s in shapes]
    half = -(-sum(sizes) // 2)  # each counter pair hashes to two words
    counters = jnp.concatenate([jnp.full(half, stream, jnp.uint32), jnp.arange(half, dtype=jnp.uint32)])
    bits = threefry_2x32(key, counters)
    # The top 23 bits as the mantissa of a float in [1, 2), as jax.random.uniform does.
    flat = jax.lax.bitcast_convert_type((bits >> 9) | np.uint32(0x3F800000), jnp.float32) - 1.0
    starts = np.cumsum([0] + sizes)
    return [flat[a : a + size].reshape(shape) for a, size, shape in zip(starts, sizes, shapes)]


@partial(jax.jit, static_argnames=("fn", "constraints", "pop_size", "n_gen", "n_runs", "history"))
def _run(key, params, *, fn, constraints, pop_size, n_gen, n_runs, history):
    n_obj = jax.eval_shape(fn, params.lower).shape[0]
    shapes = _draw_shapes(pop_size, params.lower.shape[0])
    streams = jnp.arange(n_runs * n_gen, dtype=jnp.uint32).reshape(n_runs, n_gen)
    first_generation = jnp.arange(n_gen) == 0

    def one_run(run_streams):
        # The first step tells the initial population to an empty one, so a single ask, evaluation
        # and tell are compiled for all generations. Its offspring are unused, and its mutation
        # uniforms (one per variable) place the initial population instead.
        def generation(state, inputs):
            stream, is_first = inputs
            draws = _stream_uniforms(key, stream, shapes)
            x0 = params.lower + draws[-1] * (params.upper - params.lower)
            x = jnp.where(is_first, x0, _offspring(draws, state, params))
            state = tell(x, *_evaluate(fn, constraints, x), state, params)
            return state, (state.f, state.violation <= 0) if history else None

        empty = empty_state(jnp.broadcast_to(params.lower, (pop_size, params.lower.shape[0])), n_obj)
        last, trace = jax.lax.scan(generation, empty, (run_streams, first_generation))
        return last.x, last.f, last.violation <= 0, trace

    return jax.vmap(one_run)(streams)


def minimize(
    fn: Objective,
    lower,
    upper,
    *,
    key: jax.Array,
    pop_size: int,
    n_gen: int,
    n_runs: int = 1,
    constraints: Optional[Objective] = None,
    history: bool = False,
) -> Result:
    """Minimise the objectives ``fn: f32[D] -> f32[M]`` over the box ``[lower, upper]`` by NSGA-II.

    Args:
        fn: pure JAX objectives of one design (minimised; negate to maximise).
        lower, upper: ``f32[D]`` bounds.
        key: PRNG key (Threefry, the JAX default); run ``r`` and generation ``g`` draw from
            counter stream ``r * n_gen + g`` of it.
        pop_size: population size ``N`` (also the offspring count per generation).
        n_gen: generations, the initial population counting as the first (as in pymoo).
        n_runs: independent runs ``R``, ``vmap``ped in one ``jit``.
        constraints: pure JAX ``f32[D] -> f32[C]``, feasible where every value is ``<= 0``.
        history: also return every generation's objectives and feasibility (for plots).

    Returns:
        :class:`Result` with the final populations.

    Raises:
        SwarmjaxError: invalid bounds or sizes, a key that is not one Threefry key, or ``fn`` does not
            return a 1-D objective vector.
    """
    params = default_params(lower, upper)
    if pop_size < 2 or n_gen < 1 or n_runs < 1:
        raise SwarmjaxError(f"need pop_size >= 2, n_gen >= 1 and n_runs >= 1, got {pop_size}, {n_gen}, {n_runs}")
    probe = jax.ShapeDtypeStruct(params.lower.shape, jnp.float32)
    out = jax.eval_shape(fn, probe)
    if getattr(out, "ndim", None) != 1:
        raise SwarmjaxError(f"the objective function must return a 1-D vector for one design, got {out}")
    key = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else jnp.asarray(key)
    if key.shape != (2,) or key.dtype != jnp.uint32:
        raise SwarmjaxError(f"need a single Threefry PRNG key (jax.random.key or PRNGKey), got {key.dtype}{key.shape}")
    x, f, feasible, trace = _run(
        key, params, fn=fn, constraints=constraints, pop_size=pop_size, n_gen=n_gen, n_runs=n_runs, history=history
    )
    return Result(x=x, f=f, feasible=feasible, history=History(*trace) if history else None)
