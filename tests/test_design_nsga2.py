"""NSGA-II and the hypervolume: quality against pymoo at a small budget, constraints, invalid values,
one compilation for repeated calls, and the sort-free ranking, survival and tournament primitives
against simple references (brute force, lexsort)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarmjax._compile import cpu_tuned_jit
from swarmjax.design import nsga2
from swarmjax.design.hypervolume import hypervolume
from swarmjax.design.problems import PROBLEMS
from swarmjax.errors import SwarmjaxError

pymoo = pytest.importorskip("pymoo")
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pymoo's own ``feasible`` property
from pymoo.algorithms.moo.nsga2 import NSGA2  # noqa: E402
from pymoo.indicators.hv import HV  # noqa: E402
from pymoo.optimize import minimize as pymoo_minimize  # noqa: E402
from pymoo.problems import get_problem  # noqa: E402

# Our runs are cheap (one compiled program for all of them), pymoo's are not: 24 runs resolve our mean
# hypervolume to about 3 % at this small budget, where 8 runs (per-run spread about 0.07) left 5 %.
RUNS, PYMOO_RUNS, POP, GENS = 24, 8, 40, 60


def _mean_hv(f, feasible, ref):
    return float(np.mean([hypervolume(f[r], ref, feasible[r]) for r in range(len(f))]))


def _pymoo_hv(name, ref, **kwargs):
    problem = get_problem(name, **kwargs)
    hvs = []
    for seed in range(PYMOO_RUNS):
        pop = pymoo_minimize(problem, NSGA2(pop_size=POP), ("n_gen", GENS), seed=seed, verbose=False).pop
        hvs.append(float(hypervolume(pop.get("F"), ref, pop.get("feasible").reshape(-1))))
    return float(np.mean(hvs))


def _solve(problem, seed=0, history=False):
    return nsga2.minimize(problem.fn, problem.lower, problem.upper, key=jax.random.PRNGKey(seed), pop_size=POP,
                          n_gen=GENS, n_runs=RUNS, constraints=problem.constraints, history=history)


@pytest.fixture(scope="module")
def zdt1_result():
    return _solve(PROBLEMS["zdt1"], history=True)


def test_result_shapes_bounds_and_history(zdt1_result):
    p = PROBLEMS["zdt1"]
    assert zdt1_result.x.shape == (RUNS, POP, 30) and zdt1_result.f.shape == (RUNS, POP, 2)
    assert zdt1_result.feasible.shape == (RUNS, POP) and bool(np.all(zdt1_result.feasible))
    x = np.asarray(zdt1_result.x)
    assert np.all(x >= p.lower) and np.all(x <= p.upper)
    assert zdt1_result.history.f.shape == (RUNS, GENS, POP, 2)
    np.testing.assert_array_equal(zdt1_result.history.f[:, -1], zdt1_result.f)
    hv = [float(hypervolume(zdt1_result.history.f[0, g], p.ref_point)) for g in (0, GENS // 2, GENS - 1)]
    assert hv[0] <= hv[1] <= hv[2]  # elitism: the hypervolume never drops


def test_zdt1_matches_pymoo_at_the_same_budget(zdt1_result):
    ours = _mean_hv(np.asarray(zdt1_result.f), np.asarray(zdt1_result.feasible), PROBLEMS["zdt1"].ref_point)
    theirs = _pymoo_hv("zdt1", PROBLEMS["zdt1"].ref_point)
    # Per-run hypervolumes spread by about 0.07 at this small budget: pymoo's 8 runs resolve about 5 %.
    assert ours >= 0.95 * theirs


def test_dtlz2_three_objectives_match_pymoo():
    p = PROBLEMS["dtlz2"]
    r = _solve(p)
    ours = _mean_hv(np.asarray(r.f), np.asarray(r.feasible), p.ref_point)
    assert ours >= 0.96 * _pymoo_hv("dtlz2", p.ref_point, n_var=12)


def test_constrained_problem_reaches_a_feasible_front():
    p = PROBLEMS["bnh"]
    r = _solve(p)
    assert bool(np.all(r.feasible))
    g = np.asarray(jax.vmap(jax.vmap(p.constraints))(r.x))
    assert np.all(g <= 1e-6)
    ours = _mean_hv(np.asarray(r.f), np.asarray(r.feasible), p.ref_point)
    assert ours == pytest.approx(_pymoo_hv("bnh", p.ref_point), rel=0.01)


def test_repeated_calls_compile_once(zdt1_result):
    before = nsga2._run_jit._jitted()._cache_size()
    again = [_solve(PROBLEMS["zdt1"], seed=s, history=True) for s in (1, 2)]
    p = PROBLEMS["zdt1"]
    typed = nsga2.minimize(p.fn, p.lower, p.upper, key=jax.random.key(1), pop_size=POP, n_gen=GENS, n_runs=RUNS,
                           history=True)
    assert nsga2._run_jit._jitted()._cache_size() == before
    assert not np.allclose(again[0].x, again[1].x)  # different keys, different runs
    np.testing.assert_array_equal(typed.x, again[0].x)  # a typed key is the raw key it wraps


def test_an_unknown_compiler_option_falls_back_to_plain_compilation(monkeypatch):
    if jax.default_backend() != "cpu":
        pytest.skip("the compiler options are for the CPU backend")
    bogus = cpu_tuned_jit(nsga2._run, {"xla_no_such_option": True}, static_argnames=nsga2._STATIC)
    monkeypatch.setattr(nsga2, "_run_jit", bogus)
    p = PROBLEMS["bnh"]
    r = nsga2.minimize(p.fn, p.lower, p.upper, key=jax.random.PRNGKey(0), pop_size=8, n_gen=3,
                       constraints=p.constraints)
    assert r.f.shape == (1, 8, 2) and bogus._tuned is None  # compiled without the option, and stays so


def test_bad_bounds_and_sizes_are_user_errors():
    with pytest.raises(SwarmjaxError, match="exceeds upper"):
        nsga2.minimize(PROBLEMS["zdt1"].fn, np.ones(30), np.zeros(30), key=jax.random.PRNGKey(0), pop_size=4, n_gen=2)
    with pytest.raises(SwarmjaxError, match="one length"):
        nsga2.default_params(np.zeros(3), np.ones(4))
    with pytest.raises(SwarmjaxError, match="Threefry"):
        nsga2.minimize(PROBLEMS["zdt1"].fn, np.zeros(30), np.ones(30), key=jnp.zeros(3, jnp.uint32), pop_size=4,
                       n_gen=2)
    with pytest.raises(SwarmjaxError, match="pop_size"):
        nsga2.minimize(PROBLEMS["zdt1"].fn, np.zeros(30), np.ones(30), key=jax.random.PRNGKey(0), pop_size=1, n_gen=2)


def test_invalid_objectives_are_infeasible_and_lose():
    f = jnp.array([[0.0, 1.0], [jnp.nan, 0.0], [1.0, 0.0], [0.5, jnp.inf]])
    g = jnp.array([[0.0], [0.0], [0.2], [jnp.nan]])
    v = jax.jit(nsga2.total_violation)(f, g)
    np.testing.assert_allclose(np.asarray(v), [0.0, np.inf, 0.2, np.inf])
    x = jnp.arange(8.0).reshape(4, 2)
    params = nsga2.default_params(np.zeros(2), np.full(2, 10.0))

    @jax.jit
    def two_generations(x, f, g):
        return nsga2.tell(x[:2], f[:2], g[:2], nsga2.init(x[2:], f[2:], g[2:], params), params)

    state = two_generations(x, f, g)
    # Survival keeps the two valid designs, the feasible one ranked first.
    np.testing.assert_array_equal(np.asarray(state.x), np.asarray(x[jnp.array([0, 2])]))
    assert list(np.asarray(state.rank)) == [0, 1]
    # A first generation with invalid designs keeps them all, with their own objectives: the empty
    # state's placeholders, which tie with invalid designs in the ranking, never survive.
    first = jax.jit(lambda x, f, g: nsga2.init(x, f, g, params))(x[1:], f[1:], g[1:])
    np.testing.assert_array_equal(np.asarray(first.x), np.asarray(x[jnp.array([2, 1, 3])]))
    np.testing.assert_array_equal(np.asarray(first.f), np.asarray(f[jnp.array([2, 1, 3])]))


def _brute_force_fronts(f, violation=None):
    n = len(f)
    v = np.zeros(n) if violation is None else violation
    dom = np.zeros((n, n), bool)
    for i in range(n):
        for j in range(n):
            if v[i] <= 0 and v[j] <= 0:
                dom[i, j] = np.all(f[i] <= f[j]) and np.any(f[i] < f[j])
            else:
                dom[i, j] = (v[i] <= 0 < v[j]) or (v[i] > 0 and v[j] > 0 and v[i] < v[j])
    rank, remaining, r = np.full(n, -1), np.ones(n, bool), 0
    while remaining.any():
        front = remaining & ~np.any(dom & remaining[:, None], axis=0)
        rank[front], remaining, r = r, remaining & ~front, r + 1
    return rank


def _reference_crowding(f, rank):
    """Deb's crowding distance per front with stable sorts; copies of an earlier design get 0."""
    crowd = np.zeros(len(f))
    for r in np.unique(rank):
        idx = np.flatnonzero(rank == r)
        for m in range(f.shape[1]):
            order = np.argsort(f[idx, m], kind="stable")
            v = f[idx[order], m]
            d = np.full(len(idx), np.inf)
            if len(idx) > 2:
                d[1:-1] = (v[2:] - v[:-2]) / np.ptp(v) if np.ptp(v) > 0 else 0.0
            crowd[idx[order]] += d
    copy = np.array([any(np.array_equal(f[i], f[j]) for j in range(i)) for i in range(len(f))])
    return np.where(copy, 0.0, crowd)


@pytest.mark.parametrize("m", [2, 3])
def test_ranking_and_crowding_against_brute_force(m):
    rng = np.random.default_rng(m)
    # Coarse values make ties in single objectives; copies and a flat front test the edge cases.
    f = np.round(rng.uniform(0, 1, (60, m)), 1).astype(np.float32)
    f[7] = f[3]
    f[50:53] = f[50]
    violation = np.where(rng.uniform(size=60) < 0.2, rng.uniform(0.1, 1, 60), 0).astype(np.float32)

    @jax.jit
    def rank_crowd_front(f, violation):
        rank = nsga2.non_dominated_rank(nsga2.dominates(f, violation))
        return rank, nsga2.crowding_distance(f, rank), nsga2.non_dominated(f), nsga2.non_dominated_rank(
            nsga2.dominates(f, violation), n_needed=20)

    rank, crowd, mask, partial = (np.asarray(a) for a in rank_crowd_front(jnp.asarray(f), jnp.asarray(violation)))
    np.testing.assert_array_equal(rank, _brute_force_fronts(f, violation))
    np.testing.assert_allclose(crowd, _reference_crowding(f, rank), rtol=1e-5)
    np.testing.assert_array_equal(mask, _brute_force_fronts(f) == 0)
    # Peeling stops once 20 designs are ranked; the fronts it found are exact, the rest get rank K.
    done = partial < len(f)
    assert done.sum() >= 20 and np.all(partial[~done] == len(f))
    np.testing.assert_array_equal(partial[done], rank[done])
    assert np.all(rank[~done] >= partial[done].max() + 1)


def test_survival_keeps_the_best_by_rank_then_crowding_best_first():
    rng = np.random.default_rng(0)
    f = np.round(rng.uniform(0, 1, (2, 80, 3)), 1).astype(np.float32)  # two merged populations of 40 + 40
    v = np.where(rng.uniform(size=(2, 80)) < 0.1, 1.0, 0.0).astype(np.float32)
    keep, rank, crowd = (np.asarray(a) for a in jax.jit(jax.vmap(
        lambda f, v: nsga2._survivors(nsga2._ranking_objectives(f, v).T, v, jnp.bool_(False))))(f, v))
    for r in range(2):
        np.testing.assert_array_equal(keep[r], np.lexsort((-crowd[r], rank[r]))[:40])
    # tell returns the survivors in that order, with their merged-population rank and crowding.
    params = nsga2.default_params(np.zeros(3), np.ones(3))
    x = jnp.asarray(rng.uniform(0, 1, (80, 3)), jnp.float32)
    state = jax.jit(lambda: nsga2.tell(x[40:], f[0, 40:], None, nsga2.init(x[:40], f[0, :40], None, params), params))()
    order = np.lexsort((-np.asarray(state.crowding), np.asarray(state.rank)))
    np.testing.assert_array_equal(order, np.arange(40))


def test_tournament_permutations_and_winners():
    u = jax.random.uniform(jax.random.PRNGKey(0), (3, 50)).at[1, 7].set(0.5).at[1, 9].set(0.5)  # a tie
    perms = np.asarray(jax.jit(nsga2._random_permutations)(u))
    for row in perms:
        np.testing.assert_array_equal(np.sort(row), np.arange(50))
    np.testing.assert_array_equal(perms[0], np.argsort(np.argsort(np.asarray(u[0]))))
    # The earlier contestant in the (rank, crowding) order wins; a sorted population needs no order.
    rank = jnp.array([1, 0, 0, 2, 0])
    crowding = jnp.array([5.0, 1.0, jnp.inf, 0.0, 1.0])
    u = jax.random.uniform(jax.random.PRNGKey(1), (2, 5))

    @jax.jit
    def pick(u, rank, crowding):
        order = nsga2._order(rank, crowding)
        perm = nsga2._random_permutations(u)
        return order, perm, nsga2._tournament(u, order, 5), nsga2._tournament(u, None, 5)

    order, perm, winners, sorted_winners = (np.asarray(a) for a in pick(u, rank, crowding))
    np.testing.assert_array_equal(order, [3, 1, 0, 4, 2])
    a, b = perm
    np.testing.assert_array_equal(winners, np.where(order[a] < order[b], a, b))
    np.testing.assert_array_equal(sorted_winners, np.minimum(a, b))


def test_static_exponents_match_numpy():
    x = np.array([0.0, 1e-20, 0.3, 1.0, 1.7, 1e5], np.float32)
    for exponent in (21.0, -16.0, 1 / 16, 1 / 21, 0.37):  # integer, 1 / 2**k, general
        with np.errstate(divide="ignore", over="ignore"):
            expected = (x.astype(np.float64) ** exponent).astype(np.float32)  # over- and underflow as float32
        np.testing.assert_allclose(np.asarray(nsga2._pow(jnp.asarray(x), exponent)), expected, rtol=3e-6)
    params = nsga2.default_params(np.zeros(2), np.ones(2), crossover_eta=10.0)
    assert jax.tree_util.tree_leaves(params)[0].shape == (2,) and len(jax.tree_util.tree_leaves(params)) == 2
    assert params.crossover_eta == 10.0 and params.mutation_prob == 0.5


@pytest.mark.parametrize("m", [2, 3])
def test_hypervolume_is_exact_against_pymoo(m):
    rng = np.random.default_rng(m)
    hv = jax.jit(hypervolume)
    for n in (1, 7, 60):
        f = rng.uniform(0, 1.2, (n, m))  # some points beyond the reference point
        ref = np.full(m, 1.1)
        assert float(hv(f, ref)) == pytest.approx(HV(ref_point=ref)(f), rel=1e-5, abs=1e-7)
    with pytest.raises(SwarmjaxError, match="hypervolume"):
        hypervolume(np.zeros((4, 4)), np.ones(4))


def test_dtlz2_objectives_stay_non_negative_at_the_bound():
    from swarmjax.design.problems import dtlz2

    # In float32 cos(pi/2) < 0; an x0 = 1 design would get negative objectives, which nothing dominates.
    f = np.asarray(dtlz2(jnp.concatenate([jnp.ones(2), jnp.full(10, 0.9)])))
    assert (f >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(f), 1.0 + 10 * 0.4**2, rtol=1e-5)
