"""mdpso: swarmjax's mixed-discrete PSO against evosax's PSO on morphology finalisation, equal evaluations.

Targets are the talents of known feasible designs, so the best achievable error is 0. Both swarms
evaluate ``--pop`` designs per iteration for ``--iters`` iterations (the initial swarm included).
evosax's PSO knows neither discrete variables nor constraints, so it searches the relaxed box, its
designs are snapped to the catalogues and clipped to the bounds before evaluation, and constraint
violation is added as a penalty; its score is the error of its best design, which is feasible in
every run measured (reported). Times: the first call (compilation included) and the best of three.
"""

from __future__ import annotations

import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.bench.common import block, device_info, timed
from swarmjax.errors import SwarmjaxError

#: Designs whose talents serve as targets: light and long-range, balanced, heavy and fast.
TARGET_DESIGNS = np.array(
    [
        [0.35, 0.015, 200.0, 14.0, 6.0, 16.0, 0.3],
        [0.30, 0.020, 400.0, 8.0, 6.0, 12.0, 1.0],
        [0.25, 0.025, 700.0, 6.0, 4.0, 10.0, 1.8],
    ],
    np.float32,
)
#: Penalty per unit of constraint violation in evosax's fitness (errors are O(0.01-1)).
PENALTY = 10.0


def add_arguments(parser) -> None:
    parser.add_argument("--pop", type=int, default=150, help="swarm size (default 150)")
    parser.add_argument("--iters", type=int, default=80, help="iterations (default 80)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds per target (default 5)")


@partial(jax.jit, static_argnames=("pop", "iters"))
def _evosax_pso(key, target, scale, *, pop, iters):
    from evosax.algorithms import PSO

    from swarmjax.design import mdpso, quadcopter

    def fitness(x):
        x = quadcopter.snap(x)
        err = mdpso.talent_error(jax.vmap(quadcopter.talents)(x), target, scale)
        return err + PENALTY * jnp.sum(jnp.maximum(jax.vmap(quadcopter.constraints)(x), 0.0), axis=-1)

    es = PSO(population_size=pop, solution=jnp.zeros(quadcopter.N_VARIABLES))
    params = es.default_params
    k_init, k_loop = jax.random.split(key)
    x0 = quadcopter.sample(k_init, pop)
    state = es.init(k_init, x0, fitness(x0), params)

    def step(state, k):
        k_ask, k_tell = jax.random.split(k)
        x, state = es.ask(k_ask, state, params)
        state, _ = es.tell(k_tell, x, fitness(x), state, params)
        return state, None

    state, _ = jax.lax.scan(step, state, jax.random.split(k_loop, iters - 1))
    best = quadcopter.snap(state.best_solution)
    violation = jnp.sum(jnp.maximum(quadcopter.constraints(best), 0.0))
    return mdpso.talent_error(quadcopter.talents(best), target, scale), violation


def run(args) -> dict:
    from importlib.util import find_spec

    from swarmjax.design import mdpso, quadcopter

    if find_spec("evosax") is None:
        raise SwarmjaxError("`swarmjax bench mdpso` needs evosax: pip install 'swarmjax[bench]'")

    scale = jnp.asarray(mdpso.default_scale())
    targets = np.asarray(jax.vmap(quadcopter.talents)(TARGET_DESIGNS))
    rows, timing = [], {}
    for t_index, target in enumerate(targets):
        for seed in range(args.seeds):
            key = jax.random.PRNGKey(seed)
            t0 = time.perf_counter()
            ours = mdpso.finalize(target, key=key, pop_size=args.pop, n_iter=args.iters)
            first_ours = time.perf_counter() - t0
            t0 = time.perf_counter()
            theirs, violation = block(_evosax_pso(key, jnp.asarray(target), scale, pop=args.pop, iters=args.iters))
            first_theirs = time.perf_counter() - t0
            if not timing:
                timing = {"swarmjax_s": first_ours, "evosax_s": first_theirs}
            rows.append({"target": t_index, "seed": seed, "error_swarmjax": ours.error, "error_evosax": float(theirs),
                         "evosax_feasible": bool(violation <= 0)})
    target = targets[0]
    timing["swarmjax_compiled_s"], _ = timed(
        lambda: mdpso._finalize(jax.random.PRNGKey(0), jnp.asarray(target), scale,
                                mdpso.quadcopter_params(args.pop), n_iter=args.iters))
    timing["evosax_compiled_s"], _ = timed(
        lambda: _evosax_pso(jax.random.PRNGKey(0), jnp.asarray(target), scale, pop=args.pop, iters=args.iters))
    ours_err = np.array([r["error_swarmjax"] for r in rows])
    theirs_err = np.array([r["error_evosax"] for r in rows])
    out = {
        **timing,
        "evaluations": args.pop * args.iters,
        "error_swarmjax_median": float(np.median(ours_err)), "error_evosax_median": float(np.median(theirs_err)),
        "error_swarmjax_max": float(ours_err.max()), "error_evosax_max": float(theirs_err.max()),
        "swarmjax_better_share": float(np.mean(ours_err < theirs_err)),
        "recovered_share": float(np.mean(ours_err <= mdpso.REACHED_TOLERANCE)),
        "evosax_feasible_share": float(np.mean([r["evosax_feasible"] for r in rows])),
        "paper_s": 110.8, "rows": rows, "device": device_info(),
    }
    if not args.json:
        print(f"morphology finalisation, pop {args.pop} x {args.iters} iterations = {out['evaluations']} evaluations, "
              f"{len(targets)} targets x {args.seeds} seeds ({out['device']['summary']})")
        print(f"{'':10s} {'first call s':>13s} {'compiled s':>11s} {'median error':>13s} {'max error':>10s}")
        print(f"{'swarmjax':10s} {out['swarmjax_s']:13.2f} {out['swarmjax_compiled_s']:11.3f} "
              f"{out['error_swarmjax_median']:13.2e} {out['error_swarmjax_max']:10.2e}")
        print(f"{'evosax PSO':10s} {out['evosax_s']:13.2f} {out['evosax_compiled_s']:11.3f} "
              f"{out['error_evosax_median']:13.2e} {out['error_evosax_max']:10.2e}")
        print(f"swarmjax better in {100 * out['swarmjax_better_share']:.0f} % of runs; "
              f"targets recovered to <= {mdpso.REACHED_TOLERANCE} in {100 * out['recovered_share']:.0f} %")
    return out
