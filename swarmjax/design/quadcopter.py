"""The morphology-to-talent model f_M of a quadcopter, from first principles (paper Eq. 2, SPEC 4.1).

A design is a flat vector ``x: f32[D]`` laid out as :data:`VARIABLES` (``x[ARM_LENGTH]`` etc.), in SI
units except the propeller diameter (inches, as sold). Two variables are discrete: the cell count
(:data:`CELL_COUNTS`) and the propeller diameter (:data:`PROPELLER_CATALOGUE_IN`); :func:`snap` moves
a relaxed design onto them. Everything here is pure JAX on one design and ``vmap``s over a population.

The chain (momentum theory for the rotors, a bluff-body drag model for the airframe):

1. masses: CFRP square-tube arms, a body of 1.5 x the arms plus avionics, motors by specific power,
   propellers by a cube law in diameter, the battery by specific energy, and the sensor payload;
2. hover power ``P_h = W^1.5 / (FM sqrt(2 rho A))`` over the four rotor disks;
3. forward flight: body drag ``D = 1/2 rho V^2 C_D S``, thrust ``T = sqrt(W^2 + D^2)``, induced velocity
   from ``v_i = v_h^2 / sqrt(V^2 + v_i^2)`` (with ``v_h^2 = T / (2 rho A)``), electrical power
   ``P(V) = (T v_i / FM + D V) / eta``;
4. cruise speed: the fastest ``V`` with ``P(V) <= 0.8`` of the installed motor power (bisection);
   range ``= V * DoD * E_battery / P(V)``.

Talents, in the order of :data:`swarmjax.env.types.TALENT_NAMES`: search speed (linear in the sensor
payload, mapped onto [0, 1] by the payload bounds: the paper assumes a heavier sensor searches faster),
cruise speed (m/s) and flight range (m). Constraints ``g(x) <= 0``: thrust-to-weight of at least 2,
propeller clearance between neighbouring rotors, and arm tip deflection under full thrust.
"""

from __future__ import annotations

import math
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from swarmjax.errors import SwarmjaxError

# --------------------------------------------------------------------------------------------------
# Design-variable layout, bounds and catalogues
# --------------------------------------------------------------------------------------------------

#: Names of the design variables, in the order of the design vector.
VARIABLES = (
    "arm_length_m",
    "arm_width_m",
    "motor_power_w",
    "battery_capacity_ah",
    "cells",
    "propeller_diameter_in",
    "payload_kg",
)
ARM_LENGTH, ARM_WIDTH, MOTOR_POWER, BATTERY_CAPACITY, CELLS, PROP_DIAMETER, PAYLOAD = range(len(VARIABLES))
N_VARIABLES = len(VARIABLES)

#: Lithium-polymer cell counts in series (3S to 6S packs are the common multicopter sizes).
CELL_COUNTS = (3.0, 4.0, 5.0, 6.0)
#: Propeller diameters on sale for 8 to 18 in multicopter props (one-inch steps), in inches.
PROPELLER_CATALOGUE_IN = tuple(float(d) for d in range(8, 19))

#: Lower bounds of the design vector (SPEC 4.1's prototype bounds).
LOWER = np.array([0.15, 0.010, 100.0, 2.0, CELL_COUNTS[0], PROPELLER_CATALOGUE_IN[0], 0.1], np.float32)
#: Upper bounds of the design vector.
UPPER = np.array([0.45, 0.040, 800.0, 16.0, CELL_COUNTS[-1], PROPELLER_CATALOGUE_IN[-1], 2.0], np.float32)

#: Which variables are discrete, and their allowed values (rows padded by repeating the last value).
DISCRETE = np.array([i in (CELLS, PROP_DIAMETER) for i in range(N_VARIABLES)])
_CATALOGUES = {CELLS: CELL_COUNTS, PROP_DIAMETER: PROPELLER_CATALOGUE_IN}


def discrete_table() -> np.ndarray:
    """Allowed values per variable, ``f32[D, K]``: discrete rows hold their catalogue (padded by
    repeating the last entry so nearest-value searches are unaffected); continuous rows are unused."""
    width = max(len(v) for v in _CATALOGUES.values())
    table = np.zeros((N_VARIABLES, width), np.float32)
    for i, values in _CATALOGUES.items():
        table[i] = list(values) + [values[-1]] * (width - len(values))
    return table


# --------------------------------------------------------------------------------------------------
# Physical constants
# --------------------------------------------------------------------------------------------------

#: Standard gravity, m/s^2 (CGPM 1901 / ISO 80000-3).
GRAVITY = 9.80665
#: Air density at sea level, kg/m^3 (International Standard Atmosphere, ISO 2533).
RHO_AIR = 1.225
#: Density of carbon-fibre reinforced polymer, kg/m^3 (SPEC 4.1; typical CFRP laminates 1550-1800).
RHO_CFRP = 1700.0
#: Young's modulus of a roll-wrapped CFRP tube along its axis, Pa (quasi-isotropic layups 50-70 GPa,
#: unidirectional pultrusions up to 135 GPa; the conservative end, as for commercial drone arms).
E_CFRP = 70e9
#: Wall thickness of the square arm tube, m (1 mm walls are the standard stock for 10-40 mm tubes).
ARM_WALL_M = 1.0e-3
#: Body mass as a multiple of the arm mass (SPEC 4.1: frame plates and fasteners scale with the arms).
BODY_TO_ARM_MASS = 1.5
#: Flight controller, GPS, ESCs and wiring, kg (a typical 0.2-0.4 kg avionics stack; an assumption).
AVIONICS_KG = 0.3
#: Brushless outrunner mass per watt of rated power, kg/W (SPEC 4.1: about 4 kW/kg).
MOTOR_KG_PER_W = 2.5e-4
#: Mass of one reference propeller, kg, and its diameter, m (SPEC 4.1: 15 g for an 11-inch prop).
PROP_REF_KG, PROP_REF_DIAMETER_M = 0.015, 0.2794
#: LiPo pack specific energy, Wh/kg (SPEC 4.1: 150-190 Wh/kg for packs; the middle).
BATTERY_WH_PER_KG = 170.0
#: Nominal LiPo cell voltage, V (manufacturer data sheets: 3.7 V per cell).
CELL_VOLTAGE = 3.7
#: Rotor figure of merit (SPEC 4.1; Leishman, Principles of Helicopter Aerodynamics, 0.6-0.8 for small rotors).
FIGURE_OF_MERIT = 0.7
#: Motor and ESC efficiency, shaft power over electrical power (SPEC 4.1).
ETA_ELECTRIC = 0.85
#: Usable depth of discharge of a LiPo pack (SPEC 4.1: 80 % preserves cycle life).
DEPTH_OF_DISCHARGE = 0.8
#: Share of the installed motor power available for sustained cruise (SPEC 4.1).
CRUISE_POWER_FRACTION = 0.8
#: Drag coefficient of the airframe and sensor pod, a bluff body (Hoerner, Fluid-Dynamic Drag: ~1.0).
DRAG_COEFF = 1.0
#: Frontal area of the bare body, m^2 (a 0.3 m x 0.2 m fuselage with landing gear; an assumption).
BODY_FRONTAL_M2 = 0.06
#: Frontal area added per kg of sensor payload, m^2/kg (a gimballed camera/LiDAR pod; an assumption).
PAYLOAD_FRONTAL_M2_PER_KG = 0.04
#: Minimum thrust-to-weight ratio for control authority (SPEC 4.1; common multicopter sizing rule).
MIN_THRUST_TO_WEIGHT = 2.0
#: Clearance factor between neighbouring propeller tips (SPEC 4.1: ``L >= D / sqrt(2) * 1.05``).
PROP_CLEARANCE = 1.05
#: Largest arm tip deflection under full thrust, as a fraction of the arm length (an assumption: a
#: stiffer arm keeps rotor planes aligned; 2 % is a common stiffness target for multicopter arms).
MAX_TIP_DEFLECTION = 0.02
#: Bracket and iterations of the cruise-speed bisection, m/s (60 m/s is beyond any design here;
#: 32 halvings resolve the speed to about 1e-8 m/s).
SPEED_BRACKET_MPS, BISECTION_STEPS = 60.0, 32
INCH = 0.0254


def _masses(x: jnp.ndarray) -> dict[str, jnp.ndarray]:
    """Component masses in kg of one design ``x: f32[D]``."""
    w = x[ARM_WIDTH]
    inner = jnp.maximum(w - 2 * ARM_WALL_M, 0.0)
    arms = 4 * RHO_CFRP * (w**2 - inner**2) * x[ARM_LENGTH]
    diameter = x[PROP_DIAMETER] * INCH
    return {
        "arms": arms,
        "body": BODY_TO_ARM_MASS * arms + AVIONICS_KG,
        "motors": 4 * MOTOR_KG_PER_W * x[MOTOR_POWER],
        "propellers": 4 * PROP_REF_KG * (diameter / PROP_REF_DIAMETER_M) ** 3,
        "battery": battery_energy_wh(x) / BATTERY_WH_PER_KG,
        "payload": x[PAYLOAD],
    }


def battery_energy_wh(x: jnp.ndarray) -> jnp.ndarray:
    """Nominal pack energy in Wh: capacity x cells x nominal cell voltage."""
    return x[BATTERY_CAPACITY] * x[CELLS] * CELL_VOLTAGE


def total_mass(x: jnp.ndarray) -> jnp.ndarray:
    """All-up mass in kg of one design."""
    return sum(_masses(x).values())


def _disk_area(x: jnp.ndarray) -> jnp.ndarray:
    return 4 * math.pi * (x[PROP_DIAMETER] * INCH / 2) ** 2


def _frontal_area(x: jnp.ndarray) -> jnp.ndarray:
    # Two of the four arms face the flow broadside in the usual X configuration.
    return BODY_FRONTAL_M2 + PAYLOAD_FRONTAL_M2_PER_KG * x[PAYLOAD] + 2 * x[ARM_LENGTH] * x[ARM_WIDTH]


def electric_power(x: jnp.ndarray, speed: jnp.ndarray) -> jnp.ndarray:
    """Electrical power in W to fly one design level at ``speed`` m/s.

    The induced-velocity relation ``v_i = v_h^2 / sqrt(V^2 + v_i^2)`` is a quadratic in ``v_i^2``, so it
    is solved in closed form instead of by fixed-point iteration (which converges slowly near hover).
    """
    weight = total_mass(x) * GRAVITY
    area = _disk_area(x)
    drag = 0.5 * RHO_AIR * speed**2 * DRAG_COEFF * _frontal_area(x)
    thrust = jnp.sqrt(weight**2 + drag**2)
    vh2 = thrust / (2 * RHO_AIR * area)
    vi = jnp.sqrt(0.5 * (jnp.sqrt(speed**4 + 4 * vh2**2) - speed**2))
    return (thrust * vi / FIGURE_OF_MERIT + drag * speed) / ETA_ELECTRIC


def installed_power(x: jnp.ndarray) -> jnp.ndarray:
    """Total rated electrical power of the four motors, W."""
    return 4 * x[MOTOR_POWER]


def cruise_speed(x: jnp.ndarray) -> jnp.ndarray:
    """Fastest level speed in m/s whose power stays within the cruise share of the installed power.

    ``P(V)`` falls and then rises with speed, so ``{V : P(V) <= limit}`` is an interval and bisection
    on ``P(mid) <= limit`` finds its upper end (0 when even hovering exceeds the limit).
    """
    limit = CRUISE_POWER_FRACTION * installed_power(x)

    def halve(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        ok = electric_power(x, mid) <= limit
        return jnp.where(ok, mid, lo), jnp.where(ok, hi, mid)

    lo, _ = jax.lax.fori_loop(0, BISECTION_STEPS, halve, (jnp.zeros(()), jnp.full((), SPEED_BRACKET_MPS)))
    return lo


def search_speed(x: jnp.ndarray) -> jnp.ndarray:
    """Search-speed talent in [0, 1], linear in the sensor payload (paper 5.A)."""
    return (x[PAYLOAD] - LOWER[PAYLOAD]) / (UPPER[PAYLOAD] - LOWER[PAYLOAD])


def talents(x: jnp.ndarray) -> jnp.ndarray:
    """Talents ``f32[3]`` of one design ``x: f32[D]``: search speed in [0, 1], cruise speed m/s, range m."""
    x = jnp.asarray(x, jnp.float32)
    speed = cruise_speed(x)
    energy_j = battery_energy_wh(x) * 3600.0
    flight_range = speed * DEPTH_OF_DISCHARGE * energy_j / electric_power(x, speed)
    return jnp.stack([search_speed(x), speed, flight_range])


#: Flight speed along a facade while a UAV sweeps it, m/s: the UAV search speed of SHaSTA, the
#: simulator the paper's SWARM-CAE environment extends (SPEC section 3: "UAV search 2").
SWEEP_SPEED_MPS = 2.0


def sweep_power_ratio(x: jnp.ndarray, sweep_speed: float = SWEEP_SPEED_MPS) -> jnp.ndarray:
    """Electrical power of a facade sweep over the power of cruise flight, ``P(v_sweep) / P(V_cruise)``.

    The flight range is the cruise distance the usable energy buys, ``R = V P(V)^-1 DoD E``; a second
    of sweeping spends the energy of ``V P(v_sweep) / P(V)`` metres of that range. At a walking pace the
    rotors carry the weight with almost no help from forward flight, so the ratio is close to the
    hover power over the cruise power (which is :data:`CRUISE_POWER_FRACTION` of the installed power).
    """
    x = jnp.asarray(x, jnp.float32)
    return electric_power(x, jnp.float32(sweep_speed)) / electric_power(x, cruise_speed(x))


#: Names of the inputs of :func:`fit_sweep_power`'s linear model, in coefficient order.
SWEEP_POWER_TERMS = ("1", "search_speed", "cruise_speed_mps", "range_km")


def fit_sweep_power(designs, sweep_speed: float = SWEEP_SPEED_MPS) -> tuple[np.ndarray, float]:
    """Least-squares fit of :func:`sweep_power_ratio` over ``designs f32[K, D]`` as a linear function
    of their talents (:data:`SWEEP_POWER_TERMS`), so the mission simulator, which sees talents and
    not designs, can spend range while sweeping. Returns ``(coef f64[4], r2)``."""
    designs = jnp.asarray(designs, jnp.float32)
    # One program: run op by op, the vmapped model would compile every operation on its own.
    ratio = np.asarray(jax.jit(jax.vmap(lambda x: sweep_power_ratio(x, sweep_speed)))(designs), np.float64)
    t = np.asarray(batch_talents(designs), np.float64)
    features = np.stack([np.ones(len(t)), t[:, 0], t[:, 1], t[:, 2] / 1000.0], axis=1)
    coef = np.linalg.lstsq(features, ratio, rcond=None)[0]
    residual = ratio - features @ coef
    return coef, float(1.0 - residual @ residual / np.sum((ratio - ratio.mean()) ** 2))


def max_thrust(x: jnp.ndarray) -> jnp.ndarray:
    """Static thrust in N of all four rotors at the installed power (momentum theory with FM and eta)."""
    shaft = ETA_ELECTRIC * installed_power(x)
    return (FIGURE_OF_MERIT * shaft * jnp.sqrt(2 * RHO_AIR * _disk_area(x))) ** (2.0 / 3.0)


#: Names of the constraint values returned by :func:`constraints`.
CONSTRAINTS = ("thrust_to_weight", "propeller_clearance", "arm_deflection")


def constraints(x: jnp.ndarray) -> jnp.ndarray:
    """Constraint values ``f32[3]`` of one design (feasible where all are <= 0), each dimensionless:

    * ``1 - (T_max / W) / 2``: thrust-to-weight of at least :data:`MIN_THRUST_TO_WEIGHT`;
    * ``1 - L / (1.05 D / sqrt 2)``: neighbouring propeller tips clear each other;
    * ``deflection / (0.02 L) - 1``: cantilever tip deflection ``F L^3 / (3 E I)`` of a thin-walled
      square tube under a quarter of the static thrust.
    """
    x = jnp.asarray(x, jnp.float32)
    weight = total_mass(x) * GRAVITY
    thrust = max_thrust(x)
    needed = PROP_CLEARANCE * x[PROP_DIAMETER] * INCH / math.sqrt(2.0)
    w = x[ARM_WIDTH]
    inner = jnp.maximum(w - 2 * ARM_WALL_M, 0.0)
    inertia = (w**4 - inner**4) / 12.0
    deflection = (thrust / 4) * x[ARM_LENGTH] ** 3 / (3 * E_CFRP * inertia)
    return jnp.stack(
        [
            1.0 - thrust / weight / MIN_THRUST_TO_WEIGHT,
            1.0 - x[ARM_LENGTH] / needed,
            deflection / (MAX_TIP_DEFLECTION * x[ARM_LENGTH]) - 1.0,
        ]
    )


#: :func:`talents` and :func:`constraints` of a batch of designs ``f32[N, D]``, compiled once per
#: batch shape (for reports, figures and tests; the optimisers inline the single-design functions).
batch_talents = jax.jit(jax.vmap(talents))
batch_constraints = jax.jit(jax.vmap(constraints))


def snap(x: jnp.ndarray) -> jnp.ndarray:
    """Move the discrete entries of designs ``x: f32[..., D]`` to their nearest catalogue values and
    clip everything to the bounds (continuous optimisers search the relaxed space through this)."""
    x = jnp.clip(jnp.asarray(x, jnp.float32), LOWER, UPPER)
    table = jnp.asarray(discrete_table())
    nearest = jnp.take_along_axis(
        jnp.broadcast_to(table, x.shape + table.shape[-1:]),
        jnp.argmin(jnp.abs(x[..., None] - table), axis=-1)[..., None],
        axis=-1,
    )[..., 0]
    return jnp.where(jnp.asarray(DISCRETE), nearest, x)


# --------------------------------------------------------------------------------------------------
# Named designs (the user-facing form) and their validation
# --------------------------------------------------------------------------------------------------


def to_dict(x) -> dict[str, float]:
    """A design vector as ``{variable name: value}`` (plain floats, discrete values as they are)."""
    x = np.asarray(x, np.float64)
    return {name: float(x[i]) for i, name in enumerate(VARIABLES)}


def from_dict(design: Mapping[str, float]) -> np.ndarray:
    """A validated design vector ``f32[D]`` from ``{variable name: value}``.

    Raises:
        SwarmjaxError: a variable is missing or unknown, not finite, outside its bounds, or a discrete
            variable is not in its catalogue.
    """
    unknown = set(design) - set(VARIABLES)
    missing = [n for n in VARIABLES if n not in design]
    if unknown or missing:
        raise SwarmjaxError(
            f"design has unknown variables {sorted(unknown)} or lacks {missing}; expected {list(VARIABLES)}"
        )
    x = np.array([float(design[n]) for n in VARIABLES], np.float32)
    validate(x)
    return x


def validate(x) -> None:
    """Raise :class:`SwarmjaxError` unless ``x: f32[D]`` is a buildable design (finite, within bounds,
    discrete variables in their catalogues)."""
    x = np.asarray(x, np.float64)
    if x.shape != (N_VARIABLES,):
        raise SwarmjaxError(f"a design has {N_VARIABLES} variables {list(VARIABLES)}, got shape {x.shape}")
    for i, name in enumerate(VARIABLES):
        if not np.isfinite(x[i]):
            raise SwarmjaxError(f"design variable {name} is {x[i]}; give a finite number")
        if i in _CATALOGUES:
            if not np.any(np.isclose(x[i], _CATALOGUES[i])):
                raise SwarmjaxError(f"{name} = {x[i]:g} is not in the catalogue {list(_CATALOGUES[i])}")
        elif not LOWER[i] - 1e-6 <= x[i] <= UPPER[i] + 1e-6:
            raise SwarmjaxError(f"{name} = {x[i]:g} is outside its bounds [{LOWER[i]:g}, {UPPER[i]:g}]")


def sample(key: jax.Array, n: int) -> jnp.ndarray:
    """``n`` designs uniform in the bounds with discrete values drawn from their catalogues, ``f32[n, D]``."""
    u = jax.random.uniform(key, (n, N_VARIABLES))
    relaxed = jnp.asarray(LOWER) + u * jnp.asarray(UPPER - LOWER)
    # Uniform over the catalogue entries, not over the relaxed interval, so end values are not halved.
    counts = jnp.array([len(_CATALOGUES.get(i, (0,))) for i in range(N_VARIABLES)])
    index = jnp.minimum((u * counts).astype(jnp.int32), counts - 1)
    picked = jnp.take_along_axis(jnp.broadcast_to(jnp.asarray(discrete_table()), (n,) + discrete_table().shape),
                                 index[..., None], axis=-1)[..., 0]
    return jnp.where(jnp.asarray(DISCRETE), picked, relaxed)
