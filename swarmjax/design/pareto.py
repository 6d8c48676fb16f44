"""The talent Pareto model and the talent decoder (paper 2.B, 2.C and 5.A; SPEC 4.3).

The protocol (:func:`run_protocol`) runs NSGA-II on the quadcopter model (maximising all three
talents under the design constraints), merges the runs' feasible designs and keeps the non-dominated
talent triples: the *front*. :func:`fit_pareto` then fits

* a polynomial surrogate ``range = f_S(search, cruise)`` by least squares on inputs scaled to [0, 1],
  its degree chosen by k-fold cross-validation;
* the 5 % and 95 % quantiles of cruise speed given search speed, polynomials fitted by minimising the
  pinball loss (with a penalty against crossing on a grid; the decoder also orders the two curves, so
  a band never inverts).

:func:`decode` maps a policy output ``y`` in [0, 1]^2 to talents on the front: search speed spans its
observed range, cruise speed spans the quantile band at that search speed, and the range comes from
the surrogate. Cruise and range are clipped to the front's observed bounds, so every decoded triple
lies in :func:`talent_bounds`. Everything the policy touches is pure JAX, jittable and differentiable.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from swarmjax._compile import device_array
from swarmjax.design import nsga2, quadcopter
from swarmjax.errors import SwarmjaxError
from swarmjax.io import atomic_path

#: Quantile levels of the cruise-speed band (paper 2.C).
QUANTILES = (0.05, 0.95)
#: Degree of the quantile polynomials in search speed (cubic follows the band's bends without wiggles).
QUANTILE_DEGREE = 3
#: Candidate degrees of the range surrogate and the folds of the cross-validation that picks one.
RANGE_DEGREES, CV_FOLDS = (1, 2, 3, 4, 5), 5
#: Pinball-loss optimisation: Adam steps and learning rate on scaled targets; crossing-penalty weight.
QUANTILE_STEPS, QUANTILE_LR, CROSSING_PENALTY = 3000, 0.05, 10.0


@struct.dataclass
class ParetoModel:
    """The fitted talent Pareto model (arrays only, so it can be passed into ``jit``).

    Attributes:
        range_coef: ``f32[P]`` surrogate coefficients of the monomials ``u_s^i u_c^j`` (``i + j <= degree``,
            ordered as :func:`_monomials`), on ``u = (talent - input_lo) / (input_hi - input_lo)``.
        input_lo, input_hi: ``f32[2]`` scaling of (search speed, cruise speed) for both polynomials.
        quantile_coef: ``f32[2, Q + 1]`` cruise-speed quantile coefficients (rows Q05, Q95) of powers
            ``u_s^0 .. u_s^Q``.
        lo, hi: ``f32[3]`` talent bounds (search, cruise, range) observed on the front.
        range_degree: surrogate degree (static).
    """

    range_coef: jnp.ndarray
    input_lo: jnp.ndarray
    input_hi: jnp.ndarray
    quantile_coef: jnp.ndarray
    lo: jnp.ndarray
    hi: jnp.ndarray
    range_degree: int = struct.field(pytree_node=False, default=2)


def _exponents(degree: int) -> list[tuple[int, int]]:
    return [(i, total - i) for total in range(degree + 1) for i in range(total, -1, -1)]


def _monomials(u: jnp.ndarray, degree: int) -> jnp.ndarray:
    """Monomials ``f[..., P]`` of scaled inputs ``u: f[..., 2]`` up to ``degree`` (works on NumPy too)."""
    xp = jnp if isinstance(u, jax.Array) else np
    # Repeated products instead of ``u ** k`` keep the gradient finite at u = 0.
    powers = [[xp.ones_like(u[..., k])] for k in range(2)]
    for k in range(2):
        for _ in range(degree):
            powers[k].append(powers[k][-1] * u[..., k])
    return xp.stack([powers[0][i] * powers[1][j] for i, j in _exponents(degree)], axis=-1)


def _powers(s: jnp.ndarray, degree: int) -> jnp.ndarray:
    xp = jnp if isinstance(s, jax.Array) else np
    out = [xp.ones_like(s)]
    for _ in range(degree):
        out.append(out[-1] * s)
    return xp.stack(out, axis=-1)


def _scale(model: ParetoModel, talents2: jnp.ndarray) -> jnp.ndarray:
    return (talents2 - model.input_lo) / (model.input_hi - model.input_lo)


def predict_range(model: ParetoModel, search: jnp.ndarray, cruise: jnp.ndarray) -> jnp.ndarray:
    """Surrogate range ``f_S(search, cruise)`` in m, unclipped (broadcasts over leading axes)."""
    u = _scale(model, jnp.stack([search, cruise], axis=-1))
    return _monomials(u, model.range_degree) @ model.range_coef


def cruise_band(model: ParetoModel, search: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Lower and upper cruise speeds (m/s) of the quantile band at ``search``, ordered and clipped to
    the cruise bounds."""
    u_s = (search - model.input_lo[0]) / (model.input_hi[0] - model.input_lo[0])
    q = _powers(u_s, model.quantile_coef.shape[-1] - 1) @ model.quantile_coef.T
    lo = jnp.clip(jnp.min(q, axis=-1), model.lo[1], model.hi[1])
    hi = jnp.clip(jnp.max(q, axis=-1), model.lo[1], model.hi[1])
    return lo, hi


def decode(model: ParetoModel, y: jnp.ndarray) -> jnp.ndarray:
    """Talents ``f32[..., 3]`` (search, cruise m/s, range m) from policy outputs ``y: f32[..., 2]``.

    ``y`` is clipped to [0, 1] first. Pure JAX: jittable, vmappable and differentiable in ``y``.
    """
    y = jnp.clip(jnp.asarray(y, jnp.float32), 0.0, 1.0)
    search = model.lo[0] + y[..., 0] * (model.hi[0] - model.lo[0])
    band_lo, band_hi = cruise_band(model, search)
    cruise = band_lo + y[..., 1] * (band_hi - band_lo)
    flight_range = jnp.clip(predict_range(model, search, cruise), model.lo[2], model.hi[2])
    return jnp.stack([search, cruise, flight_range], axis=-1)


def encode(model: ParetoModel, talents: jnp.ndarray) -> jnp.ndarray:
    """The ``y`` in [0, 1]^2 whose search and cruise speeds decode to those of ``talents: f32[..., 3]``
    (clipped onto the band; the range is implied by the surrogate)."""
    talents = jnp.asarray(talents, jnp.float32)
    y0 = (talents[..., 0] - model.lo[0]) / (model.hi[0] - model.lo[0])
    search = model.lo[0] + jnp.clip(y0, 0.0, 1.0) * (model.hi[0] - model.lo[0])
    band_lo, band_hi = cruise_band(model, search)
    y1 = (talents[..., 1] - band_lo) / jnp.maximum(band_hi - band_lo, 1e-6)
    return jnp.clip(jnp.stack([y0, y1], axis=-1), 0.0, 1.0)


def talent_bounds(model: ParetoModel) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(lo f32[3], hi f32[3])``: every decoded talent triple lies within these."""
    return model.lo, model.hi


def decodable_grid(model: ParetoModel, grid: int) -> tuple[np.ndarray, np.ndarray]:
    """The decoder's square as a ``grid`` x ``grid`` lattice ``y f32[grid^2, 2]`` and its talents ``f32[grid^2, 3]``."""
    axis = np.linspace(0.0, 1.0, grid, dtype=np.float32)
    y = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    return y, np.asarray(jax.jit(decode)(model, y))


def decodable_ranges(model: ParetoModel, grid: int = 201) -> tuple[float, float]:
    """Smallest and largest flight range (m) that :func:`decode` reaches on a ``grid`` x ``grid`` lattice
    of [0, 1]^2 (narrower than the range bounds: the band excludes the fastest and slowest 5 %)."""
    _, talents = decodable_grid(model, grid)
    return float(talents[:, 2].min()), float(talents[:, 2].max())


def point_with_range(
    model: ParetoModel, range_m: float, grid: int = 201, *, nearest: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """A decodable point of the model with the given range, as ``(talents f32[3], y f32[2])``.

    The fixed-design baseline (paper 5.D) needs "a Pareto point with a 5 km range". Of the decoded
    grid points whose range is within 0.5 % of the target, this returns the one closest to the
    middle of the decoder's square, a balanced trade of search and cruise speed.

    With ``nearest=True`` a target outside :func:`decodable_ranges` is moved to the nearest
    decodable range instead of failing (the returned talents say which range was used): the
    baseline must fly talents that the co-design policy could also have chosen.

    Raises:
        SwarmjaxError: ``range_m`` is not finite, or (without ``nearest``) no decodable point comes
            within 0.5 % of it (the message gives :func:`decodable_ranges`).
    """
    if not np.isfinite(range_m):
        raise SwarmjaxError(f"the range must be a finite number of metres, got {range_m}")
    y, talents = decodable_grid(model, grid)
    miss = np.abs(talents[:, 2] - range_m)
    close = miss <= (max(0.005 * abs(range_m), miss.min()) if nearest else 0.005 * abs(range_m))
    if not close.any():
        raise SwarmjaxError(
            f"no decodable point of the Pareto model has a range of {range_m} m; the decoder reaches "
            f"{talents[:, 2].min():.0f} to {talents[:, 2].max():.0f} m"
        )
    best = int(np.argmin(np.where(close, np.sum((y - 0.5) ** 2, axis=1), np.inf)))
    return talents[best], y[best]


# --------------------------------------------------------------------------------------------------
# Fitting
# --------------------------------------------------------------------------------------------------


def _check_front(front: np.ndarray) -> np.ndarray:
    front = np.asarray(front, np.float64)
    if front.ndim != 2 or front.shape[1] != 3:
        raise SwarmjaxError(f"front talents must be an [N, 3] array (search, cruise, range), got {front.shape}")
    if not np.all(np.isfinite(front)):
        raise SwarmjaxError("front talents contain NaN or inf; drop invalid designs before fitting")
    if len(front) < 10:
        raise SwarmjaxError(f"a Pareto model needs at least 10 front points, got {len(front)}")
    if np.any(np.ptp(front, axis=0) <= 0):
        raise SwarmjaxError("every talent must vary along the front to fit a Pareto model")
    return front


def _cv_rmse(u: np.ndarray, target: np.ndarray, degree: int, folds: int) -> float:
    fold = np.arange(len(u)) % folds
    sq = []
    for k in range(folds):
        train, test = fold != k, fold == k
        coef, *_ = np.linalg.lstsq(_monomials(u[train], degree), target[train], rcond=None)
        sq.append((_monomials(u[test], degree) @ coef - target[test]) ** 2)
    return float(np.sqrt(np.mean(np.concatenate(sq))))


@jax.jit
def _fit_quantiles(u_s: jnp.ndarray, target: jnp.ndarray) -> jnp.ndarray:
    """Quantile polynomials ``f32[2, Q + 1]`` of ``target`` (cruise scaled to [0, 1]) given ``u_s``."""
    features = _powers(u_s, QUANTILE_DEGREE)
    grid = _powers(jnp.linspace(0.0, 1.0, 101), QUANTILE_DEGREE)
    levels = jnp.asarray(QUANTILES)[:, None]

    def loss(coef):
        residual = target[None, :] - coef @ features.T
        pinball = jnp.mean(jnp.maximum(levels * residual, (levels - 1.0) * residual))
        band = grid @ coef.T
        return pinball + CROSSING_PENALTY * jnp.mean(jnp.maximum(band[:, 0] - band[:, 1], 0.0))

    # Start from the empirical quantiles as constants, so Adam only has to learn the shape.
    start = jnp.zeros((2, QUANTILE_DEGREE + 1)).at[:, 0].set(jnp.quantile(target, jnp.asarray(QUANTILES)))
    schedule = optax.cosine_decay_schedule(QUANTILE_LR, QUANTILE_STEPS)
    opt = optax.adam(schedule)

    def step(carry, _):
        coef, opt_state = carry
        grads = jax.grad(loss)(coef)
        updates, opt_state = opt.update(grads, opt_state)
        return (optax.apply_updates(coef, updates), opt_state), None

    (coef, _), _ = jax.lax.scan(step, (start, opt.init(start)), None, length=QUANTILE_STEPS)
    return coef


def fit_pareto(front_talents) -> ParetoModel:
    """Fit the Pareto model to front talents ``f32[N, 3]`` (search, cruise m/s, range m).

    Raises:
        SwarmjaxError: fewer than 10 points, non-finite values, or a talent that does not vary.
    """
    front = _check_front(front_talents)
    lo, hi = front.min(axis=0), front.max(axis=0)
    u = (front[:, :2] - lo[:2]) / (hi[:2] - lo[:2])
    folds = min(CV_FOLDS, len(front))
    degree = min(RANGE_DEGREES, key=lambda d: _cv_rmse(u, front[:, 2], d, folds))
    range_coef, *_ = np.linalg.lstsq(_monomials(u, degree), front[:, 2], rcond=None)
    # The quantile fit works on cruise scaled to [0, 1] so one learning rate suits any units.
    c_scaled = (front[:, 1] - lo[1]) / (hi[1] - lo[1])
    q_scaled = np.asarray(_fit_quantiles(u[:, 0].astype(np.float32), c_scaled.astype(np.float32)))
    q_coef = q_scaled * (hi[1] - lo[1])
    q_coef[:, 0] += lo[1]
    return ParetoModel(
        range_coef=device_array(range_coef, np.float32),
        input_lo=device_array(lo[:2], np.float32),
        input_hi=device_array(hi[:2], np.float32),
        quantile_coef=device_array(q_coef, np.float32),
        lo=device_array(lo, np.float32),
        hi=device_array(hi, np.float32),
        range_degree=int(degree),
    )


def diagnostics(model: ParetoModel, front_talents) -> dict[str, float]:
    """Fit quality on the front: surrogate RMSE (m) and R^2, and the quantile band's coverage
    (share of front points inside [Q05, Q95]; 0.90 is nominal) and the shares below and above it."""
    front = np.asarray(front_talents, np.float32)
    pred = np.asarray(jax.jit(predict_range)(model, front[:, 0], front[:, 1]))
    resid = front[:, 2] - pred
    band_lo, band_hi = (np.asarray(b) for b in jax.jit(cruise_band)(model, front[:, 0]))
    return {
        "n_points": int(len(front)),
        "range_degree": int(model.range_degree),
        "range_rmse_m": float(np.sqrt(np.mean(resid**2))),
        "range_r2": float(1.0 - np.sum(resid**2) / np.sum((front[:, 2] - front[:, 2].mean()) ** 2)),
        "quantile_coverage": float(np.mean((front[:, 1] >= band_lo) & (front[:, 1] <= band_hi))),
        "below_q05": float(np.mean(front[:, 1] < band_lo)),
        "above_q95": float(np.mean(front[:, 1] > band_hi)),
    }


# --------------------------------------------------------------------------------------------------
# The protocol on the quadcopter model
# --------------------------------------------------------------------------------------------------


def negated_talents(x: jnp.ndarray) -> jnp.ndarray:
    """NSGA-II objectives of a relaxed design: all three talents maximised (discrete values snapped)."""
    return -quadcopter.talents(quadcopter.snap(x))


def snapped_constraints(x: jnp.ndarray) -> jnp.ndarray:
    """The quadcopter constraints of a relaxed design, discrete values snapped."""
    return quadcopter.constraints(quadcopter.snap(x))


class Protocol(NamedTuple):
    """What :func:`run_protocol` found: front ``talents f32[K, 3]`` with their ``designs f32[K, D]``,
    and the fitted ``model``."""

    talents: np.ndarray
    designs: np.ndarray
    model: ParetoModel


@jax.jit
def _front_mask(x: jnp.ndarray, f: jnp.ndarray, feasible: jnp.ndarray):
    x = quadcopter.snap(x.reshape(-1, x.shape[-1]))
    f = f.reshape(-1, f.shape[-1])
    return x, -f, nsga2.non_dominated(f, feasible.reshape(-1))


def merge_front(result: nsga2.Result) -> tuple[np.ndarray, np.ndarray]:
    """Talents and snapped designs of the non-dominated feasible designs over all runs, duplicates removed."""
    designs, talents, keep = (np.asarray(a) for a in _front_mask(result.x, result.f, result.feasible))
    talents, designs = talents[keep], designs[keep]
    _, unique = np.unique(np.round(talents, 5), axis=0, return_index=True)
    return talents[np.sort(unique)], designs[np.sort(unique)]


def run_protocol(key: jax.Array, runs: int = 6, pop: int = 120, gens: int = 40) -> Protocol:
    """The paper's protocol: ``runs`` NSGA-II runs of ``pop`` x ``gens`` on f_M, merged, then fitted."""
    result = nsga2.minimize(
        negated_talents,
        quadcopter.LOWER,
        quadcopter.UPPER,
        key=key,
        pop_size=pop,
        n_gen=gens,
        n_runs=runs,
        constraints=snapped_constraints,
    )
    talents, designs = merge_front(result)
    return Protocol(talents=talents, designs=designs, model=fit_pareto(talents))


# --------------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------------

_ARRAYS = ("range_coef", "input_lo", "input_hi", "quantile_coef", "lo", "hi")


def save_pareto(path: str | os.PathLike, model: ParetoModel, extra: Optional[dict[str, Any]] = None) -> None:
    """Write ``model`` (and JSON-able ``extra`` facts such as the protocol settings) to ``path`` (.npz),
    atomically."""
    arrays = {name: np.asarray(getattr(model, name)) for name in _ARRAYS}
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez(
            tmp, range_degree=np.int32(model.range_degree), extra_json=np.array(json.dumps(extra or {})), **arrays
        )


def load_pareto(path: str | os.PathLike) -> ParetoModel:
    """Read a model written by :func:`save_pareto`.

    Raises:
        SwarmjaxError: the file is missing, not an npz, or lacks a field.
    """
    try:
        with np.load(path) as data:
            fields = {name: device_array(data[name], np.float32) for name in _ARRAYS}
            degree = int(data["range_degree"])
    except FileNotFoundError:
        raise SwarmjaxError(f"Pareto model file {path} does not exist; create one with `swarmjax pareto --out DIR`")
    except (KeyError, ValueError, OSError) as err:
        raise SwarmjaxError(f"{path} is not a Pareto model file written by `swarmjax pareto` ({err})")
    return ParetoModel(range_degree=degree, **fields)


def load_extra(path: str | os.PathLike) -> dict[str, Any]:
    """The ``extra`` dictionary saved with a model."""
    with np.load(path) as data:
        return json.loads(str(data["extra_json"]))


#: The shipped model, made by the paper protocol with :func:`regenerate_default`.
DEFAULT_PATH = Path(__file__).parent / "data" / "pareto_default.npz"
#: Seed and settings of the shipped model (the paper's protocol, 5.A).
DEFAULT_SEED, DEFAULT_RUNS, DEFAULT_POP, DEFAULT_GENS = 0, 6, 120, 40


def protocol_facts(protocol: Protocol, *, seed: int, runs: int, pop: int, gens: int) -> dict[str, Any]:
    """The JSON facts saved beside a model: settings, fit diagnostics, talent bounds, and the sweep
    power of the front's designs as a function of their talents (:func:`quadcopter.fit_sweep_power`,
    the source of :attr:`swarmjax.env.EnvConfig.sweep_power_coef`)."""
    coef, r2 = quadcopter.fit_sweep_power(protocol.designs)
    return {
        "protocol": {"seed": seed, "runs": runs, "pop": pop, "gens": gens},
        "diagnostics": diagnostics(protocol.model, protocol.talents),
        "talent_bounds": {"lo": np.asarray(protocol.model.lo).tolist(), "hi": np.asarray(protocol.model.hi).tolist()},
        "sweep_power": {
            "terms": list(quadcopter.SWEEP_POWER_TERMS),
            "coef": coef.tolist(),
            "r2": r2,
            "sweep_speed_mps": quadcopter.SWEEP_SPEED_MPS,
        },
    }


def regenerate_default(path: str | os.PathLike = DEFAULT_PATH) -> Protocol:
    """Re-run the paper protocol with the default seed and overwrite the shipped model file
    (``python -c "from swarmjax.design.pareto import regenerate_default; regenerate_default()"``)."""
    protocol = run_protocol(jax.random.PRNGKey(DEFAULT_SEED), DEFAULT_RUNS, DEFAULT_POP, DEFAULT_GENS)
    facts = protocol_facts(protocol, seed=DEFAULT_SEED, runs=DEFAULT_RUNS, pop=DEFAULT_POP, gens=DEFAULT_GENS)
    save_pareto(path, protocol.model, facts)
    return protocol


def default_pareto() -> ParetoModel:
    """The Pareto model shipped with swarmjax (paper protocol, seed 0)."""
    return load_pareto(DEFAULT_PATH)


# --------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------


def plot_pareto(model: ParetoModel, front_talents, *, ax=None):
    """Paper Fig. 7: front points coloured by range over the surrogate's range contours, with the
    Q05/Q95 cruise band, in the search-cruise plane; and the surrogate surface in 3-D.

    Draws on ``ax`` (two axes, the second a 3-D one) if given, else on a new figure; returns the figure.
    """
    from swarmjax.figures import new_figure, panels

    if ax is None:
        fig = new_figure((12, 5))
        ax = (fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2, projection="3d"))
    fig, (ax, ax3) = panels(ax, 1, 2, figsize=(12, 5))
    if ax3.name != "3d":
        raise SwarmjaxError("plot_pareto draws its second panel in 3-D: give axes made with projection='3d'")
    front = np.asarray(front_talents)
    s = np.linspace(float(model.lo[0]), float(model.hi[0]), 120)
    c = np.linspace(float(model.lo[1]), float(model.hi[1]), 120)
    ss, cc = np.meshgrid(s, c)
    rr = np.asarray(predict_range(model, jnp.asarray(ss, jnp.float32), jnp.asarray(cc, jnp.float32)))
    band_lo, band_hi = (np.asarray(b) for b in cruise_band(model, jnp.asarray(s, jnp.float32)))
    ax.contour(ss, cc, rr / 1000, levels=12, colors="0.6", linewidths=0.7)
    points = ax.scatter(front[:, 0], front[:, 1], c=front[:, 2] / 1000, cmap="viridis", s=14)
    ax.plot(s, band_lo, "r--", label="Q05 of cruise")
    ax.plot(s, band_hi, "r-", label="Q95 of cruise")
    ax.fill_between(s, band_lo, band_hi, color="r", alpha=0.08)
    ax.set(xlabel="search speed (-)", ylabel="cruise speed (m/s)", title="Talent Pareto front and decoder band")
    ax.legend(loc="upper right")
    fig.colorbar(points, ax=ax, label="flight range (km)")
    # The surface is drawn only inside the band: that is the part the decoder can reach.
    inside = (cc >= np.interp(ss, s, band_lo)) & (cc <= np.interp(ss, s, band_hi))
    ax3.plot_surface(ss, cc, np.where(inside, rr, np.nan) / 1000, cmap="viridis", alpha=0.5, linewidth=0)
    ax3.scatter(front[:, 0], front[:, 1], front[:, 2] / 1000, c="k", s=5)
    ax3.set(xlabel="search speed", ylabel="cruise (m/s)", zlabel="range (km)",
            title=f"range = f_S(search, cruise), degree {model.range_degree}")
    return fig


def plot_talent_space(key: jax.Array | None = None, n: int = 4000, front_talents=None, *, ax=None):
    """Talents of ``n`` random feasible designs, pairwise, to show that they conflict (paper 2.A,
    principle 4); the Pareto front is overlaid when given. Draws on ``ax`` (three axes) if given,
    else on a new figure; returns the figure."""
    from swarmjax.figures import panels

    x = quadcopter.sample(jax.random.PRNGKey(0) if key is None else key, n)
    t = np.asarray(quadcopter.batch_talents(x))
    feasible = np.all(np.asarray(quadcopter.batch_constraints(x)) <= 0, axis=1)
    t = t[feasible]
    labels = ("search speed (-)", "cruise speed (m/s)", "flight range (km)")
    scale = np.array([1.0, 1.0, 1e-3])
    fig, axes = panels(ax, 1, 3, figsize=(14, 4.2))
    for ax, (i, j) in zip(axes, ((0, 1), (0, 2), (1, 2))):
        ax.scatter(t[:, i] * scale[i], t[:, j] * scale[j], s=3, alpha=0.3, c="0.4", label="random feasible designs")
        if front_talents is not None:
            front = np.asarray(front_talents)
            ax.scatter(front[:, i] * scale[i], front[:, j] * scale[j], s=8, c="C3", label="Pareto front")
        ax.set(xlabel=labels[i], ylabel=labels[j])
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Talents of {len(t)} feasible random designs: more of one costs another")
    return fig
