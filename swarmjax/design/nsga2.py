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

Implementation notes (XLA on CPU, where this mostly runs): nothing is sorted. XLA's CPU sort calls
its comparator once per comparison, so ranking, crowding, survival and the tournament permutations
use dense ``[K, K]`` comparisons counted with float32 sums instead; :func:`tell` leaves the population
best first, so the tournament's winner is the lower index. See ``docs/design.md`` section 2.
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarmjax import rng
from swarmjax._compile import cpu_tuned_jit, device_array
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

    The operator settings are static (Python numbers, part of the compiled program, not traced), so
    integer and power-of-two exponents compile to multiplications and square roots (see :func:`_pow`).
    """

    lower: jnp.ndarray
    upper: jnp.ndarray
    crossover_prob: float = struct.field(pytree_node=False, default=0.9)
    crossover_eta: float = struct.field(pytree_node=False, default=15.0)
    crossover_var_prob: float = struct.field(pytree_node=False, default=0.5)
    mutation_eta: float = struct.field(pytree_node=False, default=20.0)
    mutation_prob: float = struct.field(pytree_node=False, default=0.1)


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
    return Params(lower=device_array(lo), upper=device_array(hi), **settings)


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


def _weak_dominance_both_ways(fc: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``bool[K, K]`` pair for objective columns ``fc: f32[M, K]``: ``[i, j]`` says ``f[i] <= f[j]``,
    resp. ``f[i] >= f[j]``, in every objective.

    The objectives are compared one contiguous row of ``fc`` at a time and combined elementwise (the
    loop over ``M`` unrolled), which XLA's CPU backend vectorises; a reduction over an objective axis,
    leading or trailing, runs several times slower, and so does reading objectives from ``[K, M]``.
    """
    le = ge = None
    for c in fc:
        a, b = c[:, None], c[None, :]
        le = a <= b if le is None else le & (a <= b)
        ge = a >= b if ge is None else ge & (a >= b)
    return le, ge


def _dominates_and_copies(fc, violation):
    """Constrained domination ``bool[K, K]`` (as :func:`dominates`) and the copy matrix ``bool[K, K]``
    (equal objectives) of objective columns ``fc: f32[M, K]`` with violations ``f32[K]``."""
    # Strict Pareto dominance is weak dominance one way only, and exact copies weakly dominate
    # each other both ways: one pass over the objectives serves the ranking and the crowding.
    le, ge = _weak_dominance_both_ways(fc)
    same = le & ge
    return _feasibility_rules(le & ~ge, violation[:, None], violation[None, :]), same


def dominates(f: jnp.ndarray, violation: jnp.ndarray) -> jnp.ndarray:
    """Constrained-domination matrix ``bool[K, K]``: entry ``[i, j]`` says design ``i`` dominates ``j``."""
    return _dominates_and_copies(f.T, violation)[0]


def non_dominated_rank(dom: jnp.ndarray, n_needed: Optional[int] = None) -> jnp.ndarray:
    """Front index ``i32[K]`` of each design from a domination matrix ``bool[K, K]``.

    Fronts are peeled one per loop step. With ``n_needed``, peeling stops once that many designs are
    ranked (survival needs no more); the rest get rank ``K``.
    """
    k = dom.shape[0]
    stop = k if n_needed is None else min(n_needed, k)

    def unfinished(carry):
        return carry[2] < stop

    def peel(carry):
        remaining, rank, done, r = carry
        front = remaining & ~_any(dom & remaining[:, None])
        return remaining & ~front, jnp.where(front, r, rank), done + _count(front[:, None])[0], r + 1

    start = (jnp.ones(k, bool), jnp.full(k, k, jnp.int32), jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))
    return jax.lax.while_loop(unfinished, peel, start)[1]


# Reductions over an axis of K = 2N designs. XLA's CPU backend rewrites a long reduction into a
# tree of windowed reductions, which compile slowly; a float32 sum and an
# int8 maximum go to its library kernels instead, which compile at once and run as fast.
def _count(mask: jnp.ndarray) -> jnp.ndarray:
    """``i32[...]``: how many entries of ``mask: bool[..., K, L]`` along the second-last axis are set
    (summed in float32, exact below 2**24)."""
    return jnp.sum(mask.astype(jnp.float32), axis=-2).astype(jnp.int32)


def _any(mask: jnp.ndarray) -> jnp.ndarray:
    """``bool[..., L]``: is any entry of ``mask: bool[..., K, L]`` along the second-last axis set."""
    return jnp.max(mask.astype(jnp.int8), axis=-2) > 0


def _positions(before: jnp.ndarray) -> jnp.ndarray:
    """``i32[..., K]``: for each ``i``, how many ``j`` have ``before[..., j, i]`` -- its position in
    the order that ``before`` describes."""
    return _count(before)


def crowding_distance(f: jnp.ndarray, rank: jnp.ndarray) -> jnp.ndarray:
    """Crowding distance ``f32[K]`` of objectives ``f32[K, M]`` within each front of ``rank: i32[K]``.

    Per objective, a design's contribution is the gap between its neighbours in its front divided by
    the front's extent in that objective (0 when the front is flat there); front extremes get inf,
    and exact copies of an earlier design get 0. Ties in an objective are ordered by index, as a
    stable sort would.
    """
    le, ge = _weak_dominance_both_ways(f.T)
    return _crowding(f.T, rank, le & ge)


def _crowding(fc, rank, same):
    """:func:`crowding_distance` of objective columns ``fc: f32[M, K]`` given the copy matrix
    ``same: bool[K, K]`` (equal objectives).

    No sort: XLA's CPU sort calls its comparator once per comparison (about 25 us for 200 values),
    while a dense ``[M, K, K]`` comparison vectorises. Each design's position in the (rank, value,
    index) order counts the designs before it; scattering values and ranks to those positions lines
    every front up, so neighbours sit one position away, and a neighbour of another rank marks a
    front's end. Front extents come from a scatter-max by rank.
    """
    m, k = fc.shape
    index = jnp.arange(k)
    rj, ri = rank[:, None], rank[None, :]
    earlier = index[:, None] < index[None, :]  # [j, i]: j < i
    vj, vi = fc[:, :, None], fc[:, None, :]
    before = (rj < ri) | ((rj == ri) & ((vj < vi) | ((vj == vi) & earlier)))
    pos = _positions(before)  # [M, K], a permutation of 0..K-1 per objective
    rows = jnp.arange(m)[:, None]
    rank_f = jnp.broadcast_to(rank.astype(jnp.float32), (m, k))
    ordered = jnp.zeros((m, k, 2)).at[rows, pos].set(jnp.stack([fc, rank_f], -1), unique_indices=True)
    around = ordered[rows[:, :, None], jnp.stack([jnp.maximum(pos - 1, 0), jnp.minimum(pos + 1, k - 1)], -1)]
    v_prev, r_prev, v_next, r_next = around[..., 0, 0], around[..., 0, 1], around[..., 1, 0], around[..., 1, 1]
    extreme = (pos == 0) | (r_prev != rank_f) | (pos == k - 1) | (r_next != rank_f)
    # Per-front maxima of v and -v in one scatter: the front's extent in each objective.
    peak = jnp.full((m, k + 1, 2), -jnp.inf).at[rows, rank].max(jnp.stack([fc, -fc], -1))
    peak = peak[rows, rank]
    span = peak[..., 0] + peak[..., 1]
    gap = jnp.where(span > 0, (v_next - v_prev) / jnp.where(span > 0, span, 1.0), 0.0)
    distance = jnp.sum(jnp.where(extreme, jnp.inf, gap), axis=0)
    # A copy of an earlier design in objective space adds no diversity: give it none, so survival
    # drops copies first (as pymoo does); otherwise copies crowd out distinct designs.
    copy = _any(same & earlier)
    return jnp.where(copy, 0.0, distance)


def _rank_and_crowd(fc, violation, n_needed=None):
    """Rank and crowding distance of ranking-objective columns ``fc: f32[M, K]`` (see
    :func:`_ranking_objectives`) with violations ``f32[K]``."""
    dom, same = _dominates_and_copies(fc, violation)
    rank = non_dominated_rank(dom, n_needed)
    return rank, _crowding(fc, rank, same)


def non_dominated(f: jnp.ndarray, valid: Optional[jnp.ndarray] = None) -> jnp.ndarray:
    """Mask ``bool[K]`` of the designs that no other valid design Pareto-dominates (minimisation).

    Args:
        f: ``f32[K, M]`` objectives.
        valid: ``bool[K]`` designs to consider (e.g. the feasible ones); others are never in the mask.
    """
    valid = jnp.all(jnp.isfinite(f), axis=-1) if valid is None else valid & jnp.all(jnp.isfinite(f), axis=-1)
    violation = jnp.where(valid, 0.0, jnp.inf)
    dom = dominates(_ranking_objectives(f, violation), violation)
    return valid & ~_any(dom & valid[:, None])


# --------------------------------------------------------------------------------------------------
# Variation: tournament, SBX, polynomial mutation
# --------------------------------------------------------------------------------------------------


def _random_permutations(u: jnp.ndarray) -> jnp.ndarray:
    """``i32[R, N]``: row ``r`` a random permutation of ``0..N-1`` from uniforms ``u: f32[R, N]``.

    The rank of each value within its row (ties by index) is a uniformly random permutation when the
    values are iid; counting smaller values costs one dense ``[N, N]`` comparison per row, which on
    CPU is several times faster than ``argsort`` (XLA's sort calls its comparator per comparison).
    """
    index = jnp.arange(u.shape[-1])
    uj, ui = u[:, :, None], u[:, None, :]
    return _positions((uj < ui) | ((uj == ui) & (index[:, None] < index[None, :])))


def _order(rank: jnp.ndarray, crowding: jnp.ndarray) -> jnp.ndarray:
    """Position ``i32[K]`` of each design when ordered by (lower rank, larger crowding, index): the
    order of survival and of the tournament, by counting the designs ahead (no sort, see :func:`_crowding`)."""
    index = jnp.arange(rank.shape[0])
    rj, ri, cj, ci = rank[:, None], rank[None, :], crowding[:, None], crowding[None, :]
    return _positions((rj < ri) | ((rj == ri) & ((cj > ci) | ((cj == ci) & (index[:, None] < index[None, :])))))


def _tournament(u, order, n):
    """Indices ``i32[n]`` of binary-tournament winners: lower rank wins, then larger crowding distance
    (then the lower index), i.e. the contestant earlier in ``order`` (positions from :func:`_order`;
    ``None`` when the population is already sorted that way, as :func:`tell` leaves it).

    Contestants come from random permutations of the population (``u: f32[R, N]`` uniforms, one
    permutation per row, ``R * N >= 2 n``), so every design enters about the same number of
    tournaments. With contestants drawn independently instead, some designs never compete and
    convergence is measurably slower (ZDT1, pop 40 x 60 generations, 12 runs: hypervolume 0.41
    instead of 0.49).
    """
    perm = _random_permutations(u).reshape(-1)
    a, b = perm[:n], perm[n : 2 * n]
    if order is None:
        return jnp.minimum(a, b)
    return jnp.where(order[a] < order[b], a, b)


def _pow(base, exponent: float):
    """``base ** exponent`` for ``base >= 0`` and a static exponent, in the cheapest exact form.

    XLA's CPU backend lowers ``**`` with a non-integer exponent to scalar libm calls; integer
    exponents become multiplications (``lax.integer_pow``), ``1 / 2**k`` becomes ``k`` square roots
    (SBX's default ``1 / (15 + 1)``), and anything else ``exp(exponent * log(base))``, which
    vectorises (0 maps to 0, or inf for a negative exponent, as it should).
    """
    exponent = float(exponent)
    if exponent == round(exponent) and abs(exponent) <= 64:
        return jax.lax.integer_pow(base, int(exponent))
    inverse = 1.0 / exponent
    if inverse == round(inverse) and inverse >= 2 and int(inverse) & (int(inverse) - 1) == 0:
        for _ in range(int(inverse).bit_length() - 1):
            base = jnp.sqrt(base)
        return base
    return jnp.exp(exponent * jnp.log(base))


def _sbx(draws, p1, p2, params: Params):
    """Children ``f32[2, P, D]`` (first and second child of each pair) from parent pairs
    ``p1, p2: f32[P, D]`` by bounded SBX.

    ``draws`` holds uniform arrays ``(f32[P, 1], f32[P, D], f32[P, D])``: whether each pair recombines,
    the spread, and which variables recombine and whether the children swap them. The last serves
    twice: ``w < q`` selects the variable, and given that, ``w / q`` is uniform again and decides the swap.
    """
    u_pair, u, w = draws
    lo, hi = params.lower, params.upper
    y1, y2 = jnp.minimum(p1, p2), jnp.maximum(p1, p2)
    gap = y2 - y1
    safe_gap = jnp.where(gap > 1e-14, gap, 1.0)
    # Of the two children, one spreads below y1 into the room above the lower bound and one above y2;
    # the swap decides which goes first. Choosing each slot's side before computing its spread
    # computes every spread once (choosing afterwards needs both spreads for every child).
    swap = w / params.crossover_var_prob < 0.5
    below, above = y1 - lo, hi - y2
    room = jnp.stack([jnp.where(swap, above, below), jnp.where(swap, below, above)])
    side = jnp.where(swap, 1.0, -1.0)
    side = jnp.stack([side, -side])
    # The spread factor is drawn from SBX's polynomial density truncated to keep the child in bounds.
    beta = 1.0 + 2.0 * room / safe_gap
    alpha = 2.0 - _pow(beta, -(params.crossover_eta + 1.0))
    ua = u * alpha
    base = jnp.where(u <= 1.0 / alpha, ua, 1.0 / jnp.maximum(2.0 - ua, 1e-30))
    spread = _pow(base, 1.0 / (params.crossover_eta + 1.0))
    children = jnp.clip(0.5 * (y1 + y2 + side * spread * gap), lo, hi)
    cross = (u_pair < params.crossover_prob) & (w < params.crossover_var_prob) & (gap > 1e-14)
    return jnp.where(cross, children, jnp.stack([p1, p2]))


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


def _offspring(draws, x: jnp.ndarray, order: Optional[jnp.ndarray], params: Params) -> jnp.ndarray:
    """``N`` offspring ``f32[N, D]`` of the population ``x`` from uniforms shaped by :func:`_draw_shapes`
    (``order`` as in :func:`_tournament`)."""
    u_sel, *u_sbx, u_mut = draws
    n = x.shape[0]
    n_pairs = u_sbx[0].shape[0]
    parents = x[_tournament(u_sel, order, 2 * n_pairs)]
    children = _sbx(u_sbx, parents[:n_pairs], parents[n_pairs:], params)
    return _polynomial_mutation(u_mut, children.reshape(2 * n_pairs, -1)[:n], params)


def ask(key: jax.Array, state: State, params: Params) -> jnp.ndarray:
    """``N`` offspring ``f32[N, D]`` by tournament selection, SBX and polynomial mutation."""
    draws = rng.uniforms(key, *_draw_shapes(*state.x.shape))
    return _offspring(draws, state.x, _order(state.rank, state.crowding), params)


def _survivors(fc, v, first_generation):
    """Survival of a merged population of ``2 N``: ranking-objective columns ``fc: f32[M, 2N]`` (see
    :func:`_ranking_objectives`) and violations ``f32[2N]``. Returns the indices ``i32[N]`` of the
    survivors best first, with the merged population's rank and crowding.

    ``first_generation`` says the first ``N`` are placeholders of an empty state (see :func:`empty_state`),
    which tie with invalid designs in the ranking; ordering them after every rank keeps them out.
    """
    n = fc.shape[1] // 2
    rank, crowding = _rank_and_crowd(fc, v, n_needed=n)
    placeholder = (jnp.arange(2 * n) < n) & first_generation
    order = _order(jnp.where(placeholder, 2 * n + 1, rank), crowding)
    keep = jnp.zeros(n, jnp.int32).at[order].set(jnp.arange(2 * n, dtype=jnp.int32), mode="drop", unique_indices=True)
    return keep, rank, crowding


def tell(x: jnp.ndarray, f: jnp.ndarray, g: Optional[jnp.ndarray], state: State, params: Params) -> State:
    """(mu + lambda) survival of the current population and the evaluated offspring ``x, f, g``.

    The survivors come back best first (by rank, then crowding distance), each with the rank and
    crowding it had in the merged population, as in Deb et al. 2002.
    """
    del params
    f_all = jnp.concatenate([state.f, f])
    v_all = jnp.concatenate([state.violation, total_violation(f, _constraint_values(g, x.shape[0]))])
    keep, rank, crowding = _survivors(_ranking_objectives(f_all, v_all).T, v_all, state.generation == 0)
    return State(
        x=jnp.concatenate([state.x, x])[keep],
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


def _run(key, params, *, fn, constraints, pop_size, n_gen, n_runs, history):
    n_obj = jax.eval_shape(fn, params.lower).shape[0]
    d = params.lower.shape[0]
    shapes = _draw_shapes(pop_size, d)
    # Generation g of run r draws from stream r * n_gen + g; the initial population (g = 0) takes the
    # mutation uniforms of its stream, one per variable.
    streams = jnp.arange(n_runs * n_gen, dtype=jnp.uint32).reshape(n_runs, n_gen)
    first_generation = jnp.arange(n_gen) == 0
    # Rows of the population table: designs, objectives, ranking objectives, violation.
    rx, rf, rr, rv = slice(0, d), slice(d, d + n_obj), slice(d + n_obj, d + 2 * n_obj), d + 2 * n_obj

    def one_run(run_streams):
        # The carry is the population as one table [D + 2M + 1, N], a design per column, kept best
        # first by every survival (one gather selects the survivors, the tournament needs no ranks:
        # the earlier of two contestants wins, and the dense [K, K] comparisons read contiguous rows
        # of ranking objectives computed once per design), and the next generation's designs, made
        # at the end of a step so that they are stored once rather than recomputed by each of their
        # consumers. The first step tells the initial population to placeholders (see empty_state),
        # so a single evaluation, tell and ask are compiled for all generations; the last step's
        # offspring are unused.
        def generation(carry, inputs):
            table, x = carry
            next_stream, is_first = inputs
            f, g = _evaluate(fn, constraints, x)
            v = total_violation(f, _constraint_values(g, pop_size))
            block = jnp.concatenate([x.T, f.T, _ranking_objectives(f, v).T, v[None]])
            merged = jnp.concatenate([table, block], axis=1)
            keep, _, _ = _survivors(merged[rr], merged[rv], is_first)
            table = merged[:, keep]
            x = _offspring(rng.stream_uniforms(key, next_stream, shapes), table[rx].T, None, params)
            return (table, x), (table[rf].T, table[rv] <= 0) if history else None

        empty = jnp.concatenate(
            [jnp.broadcast_to(params.lower[:, None], (d, pop_size)), jnp.zeros((2 * n_obj, pop_size)),
             jnp.full((1, pop_size), jnp.inf)]
        )
        x0 = params.lower + rng.stream_uniforms(key, run_streams[0], shapes)[-1] * (params.upper - params.lower)
        next_streams = jnp.roll(run_streams, -1)  # the last step's (unused) offspring reuse stream 0
        (last, _), trace = jax.lax.scan(generation, (empty, x0), (next_streams, first_generation))
        return last[rx].T, last[rf].T, last[rv] <= 0, trace

    return jax.vmap(one_run)(streams)


_STATIC = ("fn", "constraints", "pop_size", "n_gen", "n_runs", "history")
# Compile time dominates a typical call (the paper protocol's 40 generations run in a small fraction
# of their compilation), so the CPU program is compiled for that: XLA's classic CPU fusion emitters
# compile it faster than the newer MLIR ones and run it faster (their exp and log are scalar calls,
# but only polynomial mutation's root uses them), and LLVM optimisation level 2 instead of 3 saves
# compile time for a little run time. ``swarmjax bench nsga2`` times both (first call and warm).
# The options apply to this one program, nothing else in the process.
_CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False, "xla_backend_optimization_level": 2}
_run_jit = cpu_tuned_jit(_run, _CPU_OPTIONS, static_argnames=_STATIC)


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
    x, f, feasible, trace = _run_jit(
        key, params, fn=fn, constraints=constraints, pop_size=pop_size, n_gen=n_gen, n_runs=n_runs, history=history
    )
    return Result(x=x, f=f, feasible=feasible, history=History(*trace) if history else None)
