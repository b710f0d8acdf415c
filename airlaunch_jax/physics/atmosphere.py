"""International Standard Atmosphere (US Standard Atmosphere 1976), 0-20 km.

Troposphere: T = T0 - L h up to 11 km; isothermal lower stratosphere (216.65 K) to 20 km.
Pressure from the hydrostatic relation, density from the ideal gas law (US Standard Atmosphere 1976, NOAA-S/T 76-1562, Table 4). Heights are
geopotential metres; the difference from geometric height (0.16 % at 10 km) is neglected.
The two layers are joined with a `jnp.where` whose branches are both finite, so the
functions are differentiable everywhere except at the tropopause itself.
"""
from dataclasses import dataclass

import jax
import jax.numpy as jnp

G0_MPS2 = 9.80665          # standard gravity, US 1976
R_AIR_JPKGK = 287.05287    # specific gas constant of dry air, US 1976
GAMMA_AIR = 1.4            # ratio of specific heats
T0_K = 288.15              # sea-level temperature
P0_PA = 101_325.0          # sea-level pressure
LAPSE_KPM = 0.0065         # tropospheric lapse rate
H_TROPOPAUSE_M = 11_000.0
T_TROPOPAUSE_K = T0_K - LAPSE_KPM * H_TROPOPAUSE_M   # 216.65 K
P_TROPOPAUSE_PA = P0_PA * (T_TROPOPAUSE_K / T0_K) ** (G0_MPS2 / (R_AIR_JPKGK * LAPSE_KPM))
ALTITUDE_RANGE_M = (0.0, 20_000.0)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class AirData:
    """Air state at one height: SI units, arrays broadcast with the height given."""
    temperature_k: jax.Array
    pressure_pa: jax.Array
    density_kgpm3: jax.Array
    speed_of_sound_mps: jax.Array


def air_data(altitude_m) -> AirData:
    """ISA air data at a geopotential altitude (m); valid 0-20 km."""
    h = jnp.asarray(altitude_m, dtype=jnp.result_type(float))
    t_tropo = T0_K - LAPSE_KPM * h
    p_tropo = P0_PA * (t_tropo / T0_K) ** (G0_MPS2 / (R_AIR_JPKGK * LAPSE_KPM))
    p_strat = P_TROPOPAUSE_PA * jnp.exp(-G0_MPS2 * (h - H_TROPOPAUSE_M) / (R_AIR_JPKGK * T_TROPOPAUSE_K))
    below = h <= H_TROPOPAUSE_M
    # keep both branches finite so the unused one never feeds a NaN into the gradient
    t = jnp.where(below, t_tropo, T_TROPOPAUSE_K)
    p = jnp.where(below, p_tropo, p_strat)
    rho = p / (R_AIR_JPKGK * t)
    a = jnp.sqrt(GAMMA_AIR * R_AIR_JPKGK * t)
    return AirData(temperature_k=t, pressure_pa=p, density_kgpm3=rho, speed_of_sound_mps=a)


def density(altitude_m):
    return air_data(altitude_m).density_kgpm3
