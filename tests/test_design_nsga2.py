"""NSGA-II and the hypervolume: quality against pymoo at a small budget, constraints, invalid values,
one compilation for repeated calls, and the ranking primitives against brute force."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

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

RUNS, POP, GENS = 8, 40, 60


def _mean_hv(f, feasible, ref):
    return float(np.mean([hypervolume(f[r], ref, feasible[r]) for r in range(len(f))]))


def _pymoo_hv(name, ref, **kwargs):
    problem = get_problem(name, **kwargs)
    hvs = []
    for seed in range(RUNS):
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
    # Per-run hypervolumes spread by about 0.07 at this small budget, so 8 runs resolve about 5 %.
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
    before = nsga2._run._cache_size()
    again = [_solve(PROBLEMS["zdt1"], seed=s, history=True) for s in (1, 2)]
    p = PROBLEMS["zdt1"]
    typed = nsga2.minimize(p.fn, p.lower, p.upper, key=jax.random.key(1), pop_size=POP, n_gen=GENS, n_runs=RUNS,
                           history=True)
    assert nsga2._run._cache_size() == before
    assert not np.allclose(again[0].x, again[1].x)  # different keys, different runs
    np.testing.assert_array_equal(typed.x, again[0].x)  # a typed key is the raw key it wraps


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


def _brute_force_fronts(f):
    n = len(f)
    dom = np.array([[np.all(f[i] <= f[j]) and np.any(f[i] < f[j]) for j in range(n)] for i in range(n)])
    rank, remaining, r = np.full(n, -1), np.ones(n, bool), 0
    while remaining.any():
        front = remaining & ~np.any(dom & remaining[:, None], axis=0)
        rank[front], remaining, r = r, remaining & ~front, r + 1
    return rank


def test_ranking_and_crowding_against_brute_force():
    f = np.asarray(jax.random.uniform(jax.random.PRNGKey(3), (30, 2)))

    @jax.jit
    def rank_crowd_front(f):
        rank = nsga2.non_dominated_rank(nsga2.dominates(f, jnp.zeros(30)))
        return rank, nsga2.crowding_distance(f, rank), nsga2.non_dominated(f)

    rank, crowd, mask = (np.asarray(a) for a in rank_crowd_front(jnp.asarray(f)))
    np.testing.assert_array_equal(rank, _brute_force_fronts(f))
    for r in np.unique(rank):
        idx = np.flatnonzero(rank == r)
        expected = np.zeros(len(idx))
        for m in range(2):
            order = np.argsort(f[idx, m], kind="stable")
            v = f[idx[order], m]
            d = np.full(len(idx), np.inf)
            if len(idx) > 2 and np.ptp(v) > 0:
                d[1:-1] = (v[2:] - v[:-2]) / np.ptp(v)
            expected[order] += d
        np.testing.assert_allclose(crowd[idx], expected, rtol=1e-5)
    np.testing.assert_array_equal(mask, rank == 0)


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
