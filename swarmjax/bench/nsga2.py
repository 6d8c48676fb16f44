"""nsga2: swarmjax's jitted NSGA-II against pymoo's NSGA2 on the same problems, budget and seeds.

Both sides run ``--runs`` independent runs of ``--pop`` x ``--gens`` (the initial population being
generation 1 in both) and are scored by the same exact hypervolume of each run's final feasible
population, averaged over runs. swarmjax's time is measured twice: the first call in this process
(compilation included; the persistent compilation cache is off for benchmarks) and the best of five
further calls (compiled). pymoo runs its runs one after another, as a user would. The paper's
protocol on the quadcopter model (6 x 120 x 40) is timed too.

Every time is taken twice, as wall time and as this process's CPU time. On a machine shared with
other jobs the wall times swing with the load, so the ratio of two wall times taken a few seconds
apart is noisy; CPU time counts the work done, and its ratios are steadier (they charge swarmjax for
both of its threads, so they understate it when the cores are free).
"""

from __future__ import annotations

import time

import jax
import numpy as np

from swarmjax.bench.common import block, device_info
from swarmjax.errors import SwarmjaxError


def add_arguments(parser) -> None:
    parser.add_argument("--problems", default="zdt1,zdt2,dtlz2,bnh", help="comma-separated list (default: all four)")
    parser.add_argument("--runs", type=int, default=6, help="independent runs (default 6)")
    parser.add_argument("--pop", type=int, default=100, help="population size (default 100)")
    parser.add_argument("--gens", type=int, default=200, help="generations (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--no-protocol", action="store_true", help="skip timing the paper protocol on f_M")


def _mean_hv(f, feasible, ref) -> float:
    from swarmjax.design.hypervolume import hypervolume

    return float(np.mean([hypervolume(f[r], ref, feasible[r]) for r in range(len(f))]))


def _clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(start: tuple[float, float]) -> tuple[float, float]:
    wall, cpu = _clocks()
    return wall - start[0], cpu - start[1]


def _swarmjax(problem, args) -> dict:
    from swarmjax.design import nsga2

    def call(seed):
        # The raw Threefry key [0, seed] is what jax.random.PRNGKey(seed) returns; building it with
        # numpy keeps jax's own seeding program (a separate compilation) out of the timing.
        key = np.array([0, seed], np.uint32)
        return nsga2.minimize(problem.fn, problem.lower, problem.upper, key=key,
                              pop_size=args.pop, n_gen=args.gens, n_runs=args.runs, constraints=problem.constraints)

    start = _clocks()
    result = block(call(args.seed))
    cold, cold_cpu = _since(start)
    compiled = compiled_cpu = float("inf")
    for repeat in range(5):
        start = _clocks()
        block(call(args.seed + 1 + repeat))
        wall, cpu = _since(start)
        compiled, compiled_cpu = min(compiled, wall), min(compiled_cpu, cpu)
    return {"s": cold, "cpu_s": cold_cpu, "compiled_s": compiled, "compiled_cpu_s": compiled_cpu,
            "hv": _mean_hv(np.asarray(result.f), np.asarray(result.feasible), problem.ref_point),
            "feasible_share": float(np.mean(np.asarray(result.feasible)))}


def _pymoo(problem, args) -> dict:
    try:
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.optimize import minimize
        from pymoo.problems import get_problem
    except ImportError:
        raise SwarmjaxError("`swarmjax bench nsga2` needs pymoo: pip install 'swarmjax[bench]'") from None
    kwargs = {"n_var": len(problem.lower)} if problem.name.startswith("dtlz") else {}
    target = get_problem(problem.pymoo_name, **kwargs)
    fs, feas = [], []
    start = _clocks()
    for r in range(args.runs):
        res = minimize(target, NSGA2(pop_size=args.pop), ("n_gen", args.gens), seed=args.seed + r, verbose=False)
        fs.append(res.pop.get("F"))
        feas.append(res.pop.get("feasible").reshape(-1))
    elapsed, elapsed_cpu = _since(start)
    return {"s": elapsed, "cpu_s": elapsed_cpu, "hv": _mean_hv(np.stack(fs), np.stack(feas), problem.ref_point),
            "feasible_share": float(np.mean(feas))}


def _protocol() -> dict:
    from swarmjax.design import pareto

    t0 = time.perf_counter()
    protocol = pareto.run_protocol(jax.random.PRNGKey(0))
    return {"runs": 6, "pop": 120, "gens": 40, "s": time.perf_counter() - t0, "front_points": len(protocol.talents),
            "paper_s": 6.7 * 60}


def run(args) -> dict:
    from swarmjax.design.problems import PROBLEMS

    names = [n.strip() for n in args.problems.split(",") if n.strip()]
    unknown = [n for n in names if n not in PROBLEMS]
    if unknown or not names:
        raise SwarmjaxError(f"unknown problems {unknown}; choose from {sorted(PROBLEMS)}")
    rows = {}
    for name in names:
        sj, pm = _swarmjax(PROBLEMS[name], args), _pymoo(PROBLEMS[name], args)
        rows[name] = {
            "swarmjax_s": sj["s"], "swarmjax_compiled_s": sj["compiled_s"], "pymoo_s": pm["s"],
            "speedup": pm["s"] / sj["s"], "speedup_compiled": pm["s"] / sj["compiled_s"],
            "swarmjax_cpu_s": sj["cpu_s"], "swarmjax_compiled_cpu_s": sj["compiled_cpu_s"],
            "pymoo_cpu_s": pm["cpu_s"],
            "speedup_cpu": pm["cpu_s"] / sj["cpu_s"], "speedup_compiled_cpu": pm["cpu_s"] / sj["compiled_cpu_s"],
            "hv_swarmjax": sj["hv"], "hv_pymoo": pm["hv"],
            "hv_ratio": sj["hv"] / pm["hv"] if pm["hv"] > 0 else float("nan"),
            "feasible_swarmjax": sj["feasible_share"], "feasible_pymoo": pm["feasible_share"],
        }
    head = rows[names[0]]
    out = {"problem": names[0], **head, "budget": {"runs": args.runs, "pop": args.pop, "gens": args.gens,
                                                    "seed": args.seed},
           "problems": rows, "device": device_info()}
    if not args.no_protocol:
        out["protocol"] = _protocol()
    if not args.json:
        print(f"NSGA-II, {args.runs} runs x pop {args.pop} x {args.gens} generations ({out['device']['summary']})")
        print(f"{'problem':8s} {'swarmjax s':>11s} {'compiled s':>11s} {'pymoo s':>9s} {'speedup':>8s} "
              f"{'compiled':>9s} {'cpu:':>5s} {'speedup':>7s} {'compiled':>8s} {'HV swarmjax':>12s} {'HV pymoo':>9s} "
              f"{'ratio':>7s}")
        for name, r in rows.items():
            print(f"{name:8s} {r['swarmjax_s']:11.2f} {r['swarmjax_compiled_s']:11.3f} {r['pymoo_s']:9.2f} "
                  f"{r['speedup']:7.1f}x {r['speedup_compiled']:8.1f}x {'':5s} {r['speedup_cpu']:6.1f}x "
                  f"{r['speedup_compiled_cpu']:7.1f}x {r['hv_swarmjax']:12.4f} {r['hv_pymoo']:9.4f} "
                  f"{r['hv_ratio']:7.4f}")
        if "protocol" in out:
            p = out["protocol"]
            print(f"paper protocol on f_M (6 x 120 x 40): {p['s']:.2f} s with compilation "
                  f"(paper: {p['paper_s']:.0f} s), {p['front_points']} front points")
    return out
