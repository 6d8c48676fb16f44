"""env: decision steps/s of vmapped random-policy rollouts vs the Gymnasium adapter, one env at a time.

Every row runs ``steps`` decisions of ``batch`` auto-resetting environments (train bank, random
valid actions) inside one jitted ``lax.scan``; the compile is excluded and the best of ``repeat``
timed calls counts. The sequential baseline steps the same mission through
:class:`swarmjax.env.gym.SwarmGymEnv` from Python. Map-size rows repeat a fixed batch on
procedural cities padded to ``N_max`` nodes. ``--devices N`` splits every batch over ``N`` XLA
devices (``shard_map``); on a CPU these are host devices, which pays off because XLA's own
threading of one device gains little on these small kernels (``docs/simulator.md``). The default,
``auto``, splits each batch over as many of one host device per core (every accelerator) as
divide it, as ``swarmjax codesign`` trains; each row says how many it used.
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.bench.common import block, device_info, timed
from swarmjax.devices import auto_devices, divisor_at_most, parse_devices
from swarmjax.errors import SwarmjaxError

DEFAULT_BATCHES = (1, 4, 16, 64, 256, 1024, 4096, 16384)
DEFAULT_MAP_SIZES = (64, 128, 256, 512)

#: The parts ``step``'s time is split into by :func:`profile`.
STEP_PARTS = ("action_masks", "observation", "tick_loop_and_order")


def add_arguments(parser) -> None:
    parser.add_argument("--batches", default=",".join(map(str, DEFAULT_BATCHES)), help="comma-separated batch sizes")
    parser.add_argument("--steps", type=int, default=32, help="decisions per environment per timed call")
    parser.add_argument("--repeat", type=int, default=2, help="timed calls per row (best counts)")
    parser.add_argument("--sequential-steps", type=int, default=300, help="Gymnasium steps for the baseline")
    parser.add_argument(
        "--map-sizes", default=",".join(map(str, DEFAULT_MAP_SIZES)), help="N_max of procedural maps ('' to skip)"
    )
    parser.add_argument("--map-batch", type=int, default=1024, help="batch size of the map-size rows")
    parser.add_argument(
        "--dt", type=float, default=None, help="longest tick in seconds (EnvConfig.dt; 1e9 = pure events)"
    )
    parser.add_argument(
        "--devices", default="auto", metavar="N|auto",
        help="devices to split each batch over (on a CPU: host devices); auto: as many as divide each batch, "
        "up to one per core",
    )
    parser.add_argument(
        "--profile", action="store_true",
        help="also time the parts of a decision (masks, observation, scenario draws, resets) at the best batch",
    )


def _ints(text: str, flag: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SwarmjaxError(f"{flag} takes comma-separated integers, got {text!r}") from None
    if any(v < 1 for v in values):
        raise SwarmjaxError(f"{flag} values must be positive")
    return values


def _state_bytes(state) -> int:
    return int(sum(np.dtype(x.dtype).itemsize * int(np.prod(x.shape)) for x in jax.tree.leaves(state)
                   if not jnp.issubdtype(x.dtype, jax.dtypes.prng_key)))


def _shard(fn, devices):
    """``fn(keys[k]) -> tree`` run on each of ``devices`` (``keys`` and outputs split along axis 0)."""
    from jax.sharding import Mesh, PartitionSpec

    mesh, spec = Mesh(np.asarray(devices), ("envs",)), PartitionSpec("envs")
    # The environments are independent, so no collective is needed; the variance check is off
    # because the env builds per-episode constants (a reset) that its loops then mix with keys.
    return jax.shard_map(fn, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)


def measure(city, config, batch: int, steps: int, repeat: int, devices: list | None = None) -> dict:
    """One row: steps/s, episodes/s and bytes of state per environment (``batch`` split over ``devices``)."""
    from swarmjax.env.make import make
    from swarmjax.env import AutoResetWrapper, random_policy

    devices = devices or jax.devices()[:1]
    if batch % len(devices):
        raise SwarmjaxError(f"batch {batch} does not split over {len(devices)} devices")
    per = batch // len(devices)
    env = AutoResetWrapper(make(city, "train", config=config)[0])
    params = env.default_params()

    def local(keys):
        k_reset, k_run = jax.random.split(keys[0])
        state, ts = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, per), params)

        def body(carry, key):
            state, ts = carry
            action = jax.vmap(random_policy)(jax.random.split(key, per), ts.observation)
            state, ts = jax.vmap(env.step)(state, action)
            return (state, ts), jnp.sum(ts.last())

        (state, _), finished = jax.lax.scan(body, (state, ts), jax.random.split(k_run, steps))
        return jnp.sum(finished)[None], state

    run = local if len(devices) == 1 else _shard(local, devices)

    @jax.jit
    def rollout(key):
        episodes, state = run(jax.random.split(key, len(devices)))
        return jnp.sum(episodes), state

    keys = iter(jax.random.split(jax.random.key(0), repeat + 1))
    t0 = time.perf_counter()
    _, state = jax.block_until_ready(rollout(next(keys)))
    compile_s = time.perf_counter() - t0
    best, (episodes, _) = timed(lambda: rollout(next(keys)), repeat=repeat)
    return {
        "batch": batch,
        "devices": len(devices),
        "steps_per_s": batch * steps / best,
        "episodes_per_s": float(episodes) / best,
        "seconds": best,
        "compile_s": compile_s,
        "state_bytes_per_env": _state_bytes(state) // batch,
    }


def profile(city, config, batch: int, repeat: int, warm_steps: int = 8) -> dict:
    """Where a decision's time goes: each part of ``step`` timed as a program of its own, on one
    device, over the same ``batch`` of mid-episode states (``warm_steps`` random decisions in).

    Returns ``{"us_per_env": {part: microseconds per environment}, "share_of_step": {...}}``. The
    parts: ``step`` (a whole decision: the order, the tick loop until the next decision, its action
    masks and observation), ``action_masks`` and ``observation`` (as ``step`` computes them at its
    end), ``tick_loop_and_order`` (``step`` less those two, derived), and what an episode's end
    adds: ``reset`` (a scenario draw, the first decision's masks and observation) and, within it,
    ``scenario_draw`` (the generator); :class:`~swarmjax.env.wrappers.AutoResetWrapper` pays it
    for the environments whose episode ended (for every environment in a batch smaller than
    :data:`~swarmjax.env.wrappers.COMPACT_RESET_MIN_BATCH`). Programs timed alone fuse less than inside a
    rollout, so the shares are a map of the cost, not an exact split.
    """
    from swarmjax.env import dynamics, random_policy
    from swarmjax.env.make import make
    from swarmjax.env.observe import observe

    env = make(city, "train", config=config)[0]
    cfg, params = env.config, env.default_params()
    k_reset, k_walk, k_act, k_draw = jax.random.split(jax.random.key(1), 4)
    resets = jax.random.split(k_reset, batch)

    def masks_of(s):
        return dynamics.action_masks(cfg, s.scenario, s.platoons, s.search)

    reset, step = jax.jit(jax.vmap(env.reset, in_axes=(0, None))), jax.jit(jax.vmap(env.step))
    act = jax.jit(lambda k, obs: jax.vmap(random_policy)(jax.random.split(k, batch), obs))
    masks_program = jax.jit(jax.vmap(masks_of))
    # The walk to mid-episode runs the timed programs themselves, so it compiles nothing of its own.
    state, ts = reset(resets, params)
    for key in jax.random.split(k_walk, warm_steps):
        state, ts = step(state, act(key, ts.observation))
    action, masks = act(k_act, ts.observation), masks_program(state)
    parts = {
        "step": (step, (state, action)),
        "action_masks": (masks_program, (state,)),
        "observation": (jax.jit(jax.vmap(lambda s, m: observe(cfg, env.city, s, m))), (state, masks)),
        "scenario_draw": (jax.jit(jax.vmap(env.generator)), (jax.random.split(k_draw, batch),)),
        "reset": (reset, (resets, params)),
    }
    us = {}
    for name, (program, args) in parts.items():
        block(program(*args))  # compiled, or warm
        seconds, _ = timed(lambda program=program, args=args: program(*args), repeat=repeat)
        us[name] = 1e6 * seconds / batch
    us["tick_loop_and_order"] = us["step"] - us["action_masks"] - us["observation"]
    return {
        "batch": batch,
        "us_per_env": us,
        "share_of_step": {name: us[name] / us["step"] for name in STEP_PARTS},
    }


def sequential(city, config, steps: int) -> dict:
    """Random valid actions through the Gymnasium adapter, one environment, from Python."""
    from swarmjax.env.gym import SwarmGymEnv

    env = SwarmGymEnv(city, config)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    env.step(int(rng.choice(np.flatnonzero(env.action_masks()))))  # compile outside the timing
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, _, _ = env.step(int(rng.choice(np.flatnonzero(env.action_masks()))))
        if terminated:
            env.reset()
    return {"steps_per_s": steps / (time.perf_counter() - t0), "steps": steps}


def run(args) -> dict:
    from swarmjax.env import EnvConfig
    from swarmjax.maps import default_map
    from swarmjax.maps.procedural import procedural_city

    batches = _ints(args.batches, "--batches")
    sizes = _ints(args.map_sizes, "--map-sizes")
    if args.steps < 1 or args.repeat < 1 or args.sequential_steps < 1:
        raise SwarmjaxError("--steps, --repeat and --sequential-steps must be at least 1")
    # Before anything starts JAX: auto asks for one host device per core (every accelerator) and
    # splits each batch over the most of them that divide it; a count splits every batch.
    if args.devices == "auto":
        auto_devices(1)
        pool = jax.devices()
        split = lambda b: pool[: divisor_at_most(b, len(pool))]  # noqa: E731
    else:
        fixed = jax.devices()[: parse_devices(args.devices, math.lcm(*batches, args.map_batch))]
        split = lambda b: fixed  # noqa: E731
    city, info = default_map()
    config = EnvConfig() if args.dt is None else EnvConfig(dt=args.dt)
    rows = []
    for b in batches:
        rows.append(measure(city, config, b, args.steps, args.repeat, split(b)))
        if not args.json:
            r = rows[-1]
            print(f"batch {b:6d}: {r['steps_per_s']:11.0f} steps/s {r['episodes_per_s']:10.0f} episodes/s"
                  f"  ({r['devices']} dev, {r['state_bytes_per_env']} B state/env, compile {r['compile_s']:.1f} s)",
                  flush=True)
    seq = sequential(city, config, args.sequential_steps)
    best = max(rows, key=lambda r: r["steps_per_s"])
    map_rows = []
    for n in sizes:
        side = max(2, int(np.sqrt(n * 0.9)) - 1)  # a (side+1)^2-node grid fits N_max after pruning
        pcity, _ = procedural_city(0, blocks=(side, side), n_max=n, buildings_per_block=(1, 2))
        row = measure(pcity, config, args.map_batch, max(4, args.steps // 4), 1, split(args.map_batch))
        map_rows.append({"n_max": n, "nodes": pcity.n_nodes, **row})
        if not args.json:
            print(f"N_max {n:4d} ({pcity.n_nodes} nodes), batch {args.map_batch}: {row['steps_per_s']:9.0f} steps/s, "
                  f"{row['state_bytes_per_env']} B state/env", flush=True)
    if args.profile:
        result_profile = profile(city, config, best["batch"], args.repeat)
        if not args.json:
            parts = ", ".join(f"{name} {us:.1f}" for name, us in result_profile["us_per_env"].items())
            print(f"profile at batch {best['batch']} (microseconds per environment): {parts}", flush=True)
    result = {
        "rows": rows,
        "sequential": seq,
        "speedup": best["steps_per_s"] / seq["steps_per_s"],
        "best_batch": best["batch"],
        "map_sizes": map_rows,
        "map": info.name,
        "dt": config.dt,
        "devices": best["devices"],
        "device": device_info(),
    }
    if args.profile:
        result["profile"] = result_profile
    if not args.json:
        print(f"sequential (Gymnasium, one env): {seq['steps_per_s']:.0f} steps/s; best batch {best['batch']}: "
              f"{best['steps_per_s']:.0f} steps/s = {result['speedup']:.0f}x on {result['device']['summary']}")
    return result
