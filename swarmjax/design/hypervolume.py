"""Exact hypervolume of a set of points (minimisation) for two and three objectives, in pure JAX.

The hypervolume is the measure of the region dominated by the points and bounded by a reference
point. Points that do not dominate the reference point contribute nothing; dominated points are
handled by the sweep itself, so no non-dominated filtering is needed first.

* 2 objectives: sort by the first objective and sum the strips under the running minimum of the
  second (O(N log N)).
* 3 objectives: sweep along the third objective; each slab between consecutive third-objective
  values has the 2-D hypervolume of the points at or below it (O(N^2 log N), exact).
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp

from swarmjax.errors import SwarmjaxError


def _hv2(f: jnp.ndarray, ref: jnp.ndarray, mask: jnp.ndarray) -> jnp.ndarray:
    # Masked-out points move onto the reference point, where they have zero width and height.
    f = jnp.where(mask[:, None], jnp.minimum(f, ref), ref)
    order = jnp.argsort(f[:, 0])
    x, y = f[order, 0], f[order, 1]
    height = ref[1] - jax.lax.cummin(y)
    width = jnp.concatenate([x[1:], ref[:1]]) - x
    return jnp.sum(width * height)


def hypervolume(f: jnp.ndarray, ref, mask: Optional[jnp.ndarray] = None) -> jnp.ndarray:
    """Hypervolume ``f32[]`` of points ``f: f32[N, M]`` (M = 2 or 3) with respect to ``ref: f32[M]``.

    Args:
        f: objective vectors, minimised.
        ref: reference point.
        mask: ``bool[N]`` points to include (e.g. the feasible ones); non-finite points are always
            excluded.

    Raises:
        SwarmjaxError: ``f`` is not ``[N, 2]`` or ``[N, 3]``, or ``ref`` does not match it.
    """
    f = jnp.asarray(f, jnp.float32)
    ref = jnp.asarray(ref, jnp.float32)
    if f.ndim != 2 or f.shape[1] not in (2, 3) or ref.shape != (f.shape[1],):
        raise SwarmjaxError(
            f"hypervolume needs points [N, 2] or [N, 3] and a matching reference point, got {f.shape} and {ref.shape}"
        )
    valid = jnp.all(jnp.isfinite(f), axis=1)
    mask = valid if mask is None else mask & valid
    f = jnp.where(valid[:, None], f, ref)
    if f.shape[1] == 2:
        return _hv2(f, ref, mask)
    # Slab i spans [z_i, z_{i+1}) along the third objective and contains the points sorted before it.
    z_order = jnp.argsort(jnp.where(mask, f[:, 2], ref[2]))
    fz, mz = f[z_order], mask[z_order]
    z = jnp.minimum(jnp.where(mz, fz[:, 2], ref[2]), ref[2])
    depth = jnp.concatenate([z[1:], ref[2:]]) - z
    n = f.shape[0]
    upto = jnp.arange(n)[None, :] <= jnp.arange(n)[:, None]
    areas = jax.vmap(lambda m: _hv2(fz[:, :2], ref[:2], m & mz))(upto)
    return jnp.sum(areas * depth)
