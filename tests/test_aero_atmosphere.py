"""Atmosphere (ISA / US 1976), Jorgensen strip air loads in uniform flow, and the carrier wake.

Expected values are published data (US 1976 tables, Jorgensen's tables), closed forms (Jorgensen's
C_N and C_m for a cone-cylinder, Burnham-Hallock vortex pair, the shielding law's limits) or
an independent numerical integration (the hydrostatic equation).
"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from airlaunch_jax.physics.atmosphere import G0_MPS2, air_data, density
from airlaunch_jax.physics import vehicle_aero, vehicle_body, wake
from airlaunch_jax.physics.rotation import quat_from_yaw_pitch, quat_to_matrix
from airlaunch_jax.model.scenario import Aero, Carrier, Hold, Scenario, Vehicle


def BODY(**kw):
    """The vehicle's body alone (no cradle or flare planform): what Jorgensen's closed forms describe."""
    return Vehicle(cradle_crossflow_width_m=0.0, aft_flare_width_m=0.0, **kw)

R_AIR, GAMMA = 287.05287, 1.4          # US Standard Atmosphere 1976
EARTH_RADIUS_M = 6_356_766.0           # US 1976 effective radius for geopotential height


def _half_unit(value, digits):
    """Half a unit in the last of `digits` significant figures: the rounding of a table."""
    return 0.5 * 10.0 ** (np.floor(np.log10(abs(value))) - digits + 1)


def _geopotential(z_geometric):
    return EARTH_RADIUS_M * z_geometric / (EARTH_RADIUS_M + z_geometric)


# ----------------------------------------------------------------------------- atmosphere

def test_isa_sea_level():
    a = air_data(0.0)
    np.testing.assert_allclose(a.temperature_k, 288.15, rtol=1e-15)
    np.testing.assert_allclose(a.pressure_pa, 101_325.0, rtol=1e-15)
    assert abs(float(a.density_kgpm3) - 1.225) <= _half_unit(1.225, 4)
    assert abs(float(a.speed_of_sound_mps) - 340.29) <= _half_unit(340.29, 5)


def test_isa_10_km_reference_values():
    # rho 0.4135 kg/m^3 and a 299.5 m/s at 10 km (US 1976 tables, geometric
    # height); air_data takes geopotential height, so convert before comparing to 4 figures.
    a = air_data(_geopotential(10_000.0))
    assert abs(float(a.density_kgpm3) - 0.4135) <= _half_unit(0.4135, 4)
    assert abs(float(a.speed_of_sound_mps) - 299.5) <= _half_unit(299.5, 4)
    # Fed 10 000 m directly (as the scenario does) the 15.7 m height difference moves the
    # density by |d ln rho / dh| * 15.7 m = (g/(R L) - 1) L / T * 15.7 = 0.2 %: allow 0.25 %.
    np.testing.assert_allclose(density(10_000.0), 0.4135, rtol=2.5e-3)


def test_isa_tropopause_continuity():
    eps = 1e-6
    below, above = air_data(11_000.0 - eps), air_data(11_000.0 + eps)
    for name in ("temperature_k", "pressure_pa", "density_kgpm3", "speed_of_sound_mps"):
        # values change by at most |d ln x / dh| eps ~ 2e-10 across 2 micrometres
        np.testing.assert_allclose(getattr(below, name), getattr(above, name), rtol=1e-9)
    np.testing.assert_allclose(below.temperature_k, 216.65, rtol=1e-9)


def test_isa_20_km_and_stratosphere():
    a = air_data(20_000.0)
    np.testing.assert_allclose(a.temperature_k, 216.65, rtol=1e-15)
    np.testing.assert_allclose(air_data(15_000.0).temperature_k, 216.65, rtol=1e-15)
    np.testing.assert_allclose(a.speed_of_sound_mps, np.sqrt(GAMMA * R_AIR * 216.65), rtol=1e-14)


def test_isa_pressure_integrates_hydrostatic_equation():
    """dp/dh = -g0 p / (R T(h)) integrated numerically from sea level with the US 1976
    temperature profile reproduces the model's closed-form pressure."""
    def temperature(h):
        return 288.15 - 0.0065 * min(h, 11_000.0)

    heights = np.array([2_000.0, 6_000.0, 10_000.0, 11_000.0, 14_000.0, 20_000.0])
    sol = solve_ivp(lambda h, p: -G0_MPS2 * p / (R_AIR * temperature(h)), (0.0, 20_000.0),
                    [101_325.0], t_eval=heights, rtol=1e-12, atol=1e-9, method="DOP853",
                    first_step=10.0, max_step=500.0)
    got = air_data(heights)
    # the integrator's tolerance is 1e-12 per step; 1e-9 allows for the kink at 11 km
    np.testing.assert_allclose(got.pressure_pa, sol.y[0], rtol=1e-9)
    np.testing.assert_allclose(got.density_kgpm3, got.pressure_pa / (R_AIR * got.temperature_k), rtol=1e-14)


@pytest.mark.parametrize("h", [500.0, 8_000.0, 10_999.0, 11_001.0, 19_000.0])
def test_isa_gradient_is_hydrostatic(h):
    dpdh = jax.grad(lambda x: air_data(x).pressure_pa)(h)
    np.testing.assert_allclose(dpdh, -float(density(h)) * G0_MPS2, rtol=1e-12)


def test_isa_density_decreasing():
    rho = np.asarray(density(np.linspace(0.0, 20_000.0, 401)))
    assert np.all(np.diff(rho) < 0.0)
    assert np.all(rho > 0.0)


# ------------------------------------------------------------------- Jorgensen strip model

ETA_TABLE = ([5.0, 7.0, 10.0, 15.0, 20.0], [0.62, 0.65, 0.68, 0.72, 0.75])          # Jorgensen, NASA TR R-474
CDN_TABLE = ([0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0], [1.29, 1.34, 1.41, 1.51, 1.66, 1.85, 2.00])


@pytest.mark.parametrize("fineness", [5.0, 6.0, 9.136, 12.5, 20.0])
def test_crossflow_factor_table(fineness):
    vehicle = Vehicle(length_m=2.2 * fineness, diameter_m=2.2)
    np.testing.assert_allclose(vehicle_aero.crossflow_factor(vehicle, Aero()),
                               np.interp(fineness, *ETA_TABLE), rtol=1e-12)
    np.testing.assert_allclose(vehicle_aero.crossflow_factor(vehicle, Aero(crossflow_factor=0.5)), 0.5)


def test_crossflow_drag_coefficient_table():
    mach = np.linspace(0.4, 1.0, 25)
    np.testing.assert_allclose(vehicle_aero.crossflow_drag_coefficient(mach), np.interp(mach, *CDN_TABLE),
                               rtol=1e-12)
    # subcritical value (Jorgensen: 1.2)
    np.testing.assert_allclose(vehicle_aero.crossflow_drag_coefficient(np.array([0.0, 0.1])), 1.2, rtol=1e-14)


def _jorgensen(vehicle, alpha, c_dn):
    """Closed-form normal force and nose-up moment about the CG, per unit q S_ref (moment per
    q S_ref, i.e. C_m * l_ref), of the cone-cylinder; x measured aft from the nose."""
    r, length, l_nose = 0.5 * vehicle.diameter_m, vehicle.length_m, vehicle.nose_length_m
    s_b = np.pi * r * r
    s_ref = s_b
    v_b = np.pi * r * r * (length - l_nose) + np.pi * r * r * l_nose / 3.0
    cone, cyl = r * l_nose, 2.0 * r * (length - l_nose)
    a_p = cone + cyl
    x_c = (cone * 2.0 * l_nose / 3.0 + cyl * (l_nose + 0.5 * (length - l_nose))) / a_p
    x_m = (1.0 - vehicle.cg_from_nozzle_fraction) * length
    eta = np.interp(length / vehicle.diameter_m, *ETA_TABLE)
    pot = np.sin(2 * alpha) * np.cos(alpha / 2)
    visc = eta * c_dn * (a_p / s_ref) * np.sin(alpha) ** 2
    c_n = (s_b / s_ref) * pot + visc
    c_m_lref = (v_b - s_b * (length - x_m)) / s_ref * pot + visc * (x_m - x_c)
    return c_n, c_m_lref


def _strip_sums(vehicle, w_body, rho, sound, c_a0=0.4):
    """Normal force, axial force and nose-up moment about the CG summed over the strips."""
    x, dx, width, d_area = vehicle_aero.strip_geometry(vehicle)
    n = x.shape[0]
    s_ref = np.pi * (0.5 * vehicle.diameter_m) ** 2
    eta = np.interp(vehicle.length_m / vehicle.diameter_m, *ETA_TABLE)
    f = vehicle_aero.strip_loads_body(jnp.broadcast_to(w_body, (n, 3)), rho, sound, width, dx, d_area,
                                      eta, c_a0, s_ref)
    # nose-up = rotation from x toward z = about -y: moment x * F_z for a force at body x
    return float(jnp.sum(f[:, 2])), float(jnp.sum(f[:, 0])), float(jnp.sum(x * f[:, 2])), f, x


# (speed, alpha): a crossflow Mach on the 1.2 plateau, and one inside the 0.4-0.5 segment
SOUND, RHO = 300.0, 0.4
CASES = [(100.0, np.deg2rad(4.0)), (100.0, np.deg2rad(25.0)), (250.0, np.arcsin(0.45 * SOUND / 250.0))]


def _c_dn(speed, alpha):
    m_c = speed * np.sin(alpha) / SOUND
    return 1.2 if m_c <= 0.2 else float(np.interp(m_c, *CDN_TABLE))


@pytest.mark.parametrize("speed, alpha", CASES)
@pytest.mark.parametrize("stations, rtol", [
    # Strip sums are midpoint rules (moments) and a trapezoid of the piecewise-linear diameter
    # with a kink at the cone-cylinder junction (planform area): errors O(dx^2). At 16 strips
    # (dx = 1.26 m) the kink alone can cost (2r/l_nose) dx^2 / 8 / A_p = 2.7e-3 of A_p, the
    # tolerance used (observed: < 1e-3). At 1024 strips the same bounds are ~1e-6.
    (16, 3e-3), (1024, 1e-5)])
def test_strip_sum_matches_jorgensen_closed_form(speed, alpha, stations, rtol):
    vehicle = dataclasses.replace(BODY(), body_stations=stations)
    # moving forward through still air, nose pitched up by alpha above the velocity
    w = speed * jnp.array([np.cos(alpha), 0.0, -np.sin(alpha)])
    f_n, f_a, m_up, _, _ = _strip_sums(vehicle, w, RHO, SOUND)
    q, s_ref = 0.5 * RHO * speed**2, np.pi * 1.1**2
    c_n, c_m_lref = _jorgensen(vehicle, alpha, _c_dn(speed, alpha))
    np.testing.assert_allclose(f_n, q * s_ref * c_n, rtol=rtol)
    np.testing.assert_allclose(m_up, q * s_ref * c_m_lref, rtol=rtol)
    # axial: C_A = C_A0 cos a |cos a|, a drag (against the forward motion)
    np.testing.assert_allclose(f_a, -q * s_ref * 0.4 * np.cos(alpha) ** 2, rtol=1e-12)


def test_strip_sum_converges_with_stations():
    speed, alpha = CASES[1]
    c_n, c_m_lref = _jorgensen(BODY(), alpha, _c_dn(speed, alpha))
    w = speed * jnp.array([np.cos(alpha), 0.0, -np.sin(alpha)])
    q_s = 0.5 * RHO * speed**2 * np.pi * 1.1**2
    errors = []
    for n in (16, 128, 1024):
        f_n, _, m_up, _, _ = _strip_sums(dataclasses.replace(BODY(), body_stations=n), w, RHO, SOUND)
        errors.append(max(abs(f_n / (q_s * c_n) - 1), abs(m_up / (q_s * c_m_lref) - 1)))
    # O(dx^2): 8x more strips should gain well over 8x (allowing for where the kink falls)
    assert errors[1] < errors[0] / 8 and errors[2] < errors[1] / 8


def test_air_loads_in_uniform_flow_match_closed_form():
    """Through `air_loads` (wake switched off: no shielding, no downwash) with the air data of
    the carrier altitude: the angle of attack is carrier pitch + vehicle pitch."""
    carrier = Carrier(pitch_deg=5.0, speed_mps=210.0)
    vehicle = dataclasses.replace(BODY(), body_stations=1024)
    aero = Aero(hold_shield_factor=1.0, wake_downwash=0.0, axial_coefficient=0.3)
    scen = Scenario(carrier=carrier, vehicle=vehicle, aero=aero)
    pitch = np.deg2rad(40.0)                # alpha 45 deg: crossflow Mach ~0.5, tabled
    rot = quat_to_matrix(quat_from_yaw_pitch(0.0, pitch))
    air = air_data(carrier.altitude_m)
    f_c, m_c = vehicle_aero.air_loads(jnp.zeros(3), rot, jnp.zeros(3), jnp.zeros(3), air, scen)
    f_b, m_b = rot.T @ f_c, rot.T @ m_c
    alpha = np.deg2rad(5.0) + pitch
    rho, sound = float(air.density_kgpm3), float(air.speed_of_sound_mps)
    m_c_cross = 210.0 * np.sin(alpha) / sound
    assert 0.4 < m_c_cross < 1.0
    c_n, c_m_lref = _jorgensen(vehicle, alpha, float(np.interp(m_c_cross, *CDN_TABLE)))
    q_s = 0.5 * rho * 210.0**2 * np.pi * 1.1**2
    # 1024 strips: discretisation ~1e-6 (see above)
    np.testing.assert_allclose(f_b[2], q_s * c_n, rtol=1e-5)
    np.testing.assert_allclose(-m_b[1], q_s * c_m_lref, rtol=1e-5)
    np.testing.assert_allclose(f_b[0], -q_s * 0.3 * np.cos(alpha) ** 2, rtol=1e-10)
    # symmetric flow: no side force, no yaw or roll moment
    np.testing.assert_allclose([f_b[1], m_b[0], m_b[2]], 0.0, atol=1e-8 * q_s)


def test_small_alpha_nose_force_is_destabilising():
    """At small positive alpha the potential force sits on the nose cone, ahead of the CG,
    and pushes up: the moment is nose-up (raises alpha) and grows with alpha."""
    speed = 100.0

    def loads(alpha):
        w = speed * jnp.array([np.cos(alpha), 0.0, -np.sin(alpha)])
        return _strip_sums(BODY(), w, RHO, SOUND)

    f_n, _, m_up, f, x = loads(np.deg2rad(2.0))
    on_nose = np.asarray(x) > vehicle_body.nose_x(BODY()) - BODY().nose_length_m - 0.5 * 20.1 / 16
    nose_moment = float(jnp.sum(jnp.where(on_nose, x * f[:, 2], 0.0)))
    assert f_n > 0.0 and float(jnp.sum(jnp.where(on_nose, f[:, 2], 0.0))) > 0.0
    assert nose_moment > 0.0 and m_up > 0.0
    # the nose carries most of the moment at 2 deg (viscous crossflow is O(alpha^2))
    assert nose_moment > 0.5 * m_up
    assert loads(np.deg2rad(3.0))[2] > m_up


# ---------------------------------------------------------------------------------- wake

def _pt(x, y, z):
    return jnp.array([[x, y, z]], dtype=float)


SHARP = Aero(shield_edge_m=0.01)


def test_shield_factor_inside_hold():
    hold = Hold()
    deep = _pt(10.0, 0.0, 2.0)
    # sharp shear layers: every edge window is 1 to within exp(-2/0.01)
    np.testing.assert_allclose(wake.shield_factor(deep, hold, SHARP), SHARP.hold_shield_factor, rtol=1e-10)
    # default 0.5 m layers: 1 - prod(sigmoid) <= sum exp(-d_i / e) over the four walls
    aero = Aero()
    d = np.array([0.5 * hold.width_m, 0.5 * hold.width_m, 2.0, hold.ceiling_height_m - 2.0])
    bound = (1.0 - aero.hold_shield_factor) * np.sum(np.exp(-d / aero.shield_edge_m))
    f = float(wake.shield_factor(deep, hold, aero)[0])
    assert aero.hold_shield_factor <= f <= aero.hold_shield_factor + bound


@pytest.mark.parametrize("point", [(-200.0, 0.0, 2.0), (10.0, 0.0, -60.0), (10.0, 40.0, 2.0),
                                   (10.0, 0.0, 40.0)])
def test_shield_factor_recovers_far_from_hold(point):
    np.testing.assert_allclose(wake.shield_factor(_pt(*point), Hold(), Aero()), 1.0, atol=1e-12)


@pytest.mark.parametrize("aft", [1.0, 4.0, 9.0])
def test_shield_recovery_aft_of_sill(aft):
    # S_x = exp(x / recovery) behind the sill: f = 1 - (1 - f_hold) exp(-aft / recovery)
    f = wake.shield_factor(_pt(-aft, 0.0, 2.0), Hold(), SHARP)
    expected = 1.0 - (1.0 - SHARP.hold_shield_factor) * np.exp(-aft / SHARP.shield_recovery_m)
    np.testing.assert_allclose(f, expected, rtol=1e-9)


def _pair(carrier):
    b0 = 0.25 * np.pi * carrier.wingspan_m
    gamma = carrier.mass_kg * G0_MPS2 / (float(density(carrier.altitude_m)) * carrier.speed_mps * b0)
    return b0, gamma


def test_vortex_circulation_closed_form():
    carrier = Carrier()
    b0, gamma = _pair(carrier)
    np.testing.assert_allclose(wake.vortex_circulation(carrier), gamma, rtol=1e-14)
    # Ahmad, Proctor et al. (AIAA 2014) closed form: 500-740 m^2/s at 10 km, 210 m/s and 180-265 t
    assert 500.0 < gamma < 740.0


@pytest.mark.parametrize("core", [2.6, 0.1])
def test_vortex_downwash_far_behind_wing(core):
    carrier = Carrier(vortex_core_radius_m=core)
    b0, gamma = _pair(carrier)
    u = wake.vortex_downwash(_pt(-1.0e5, 0.0, carrier.vortex_height_m), carrier)[0]
    # two Burnham-Hallock vortices at +-b0/2: 2 G b0/2 / (2 pi ((b0/2)^2 + rc^2)) each side
    burnham_hallock = 2.0 * gamma / (np.pi * b0) / (1.0 + (2.0 * core / b0) ** 2)
    # the semi-infinite factor differs from 1 by (r^2 + rc^2) / (4 aft^2) ~ 1e-8 here
    np.testing.assert_allclose(u[2], -burnham_hallock, rtol=1e-7)
    np.testing.assert_allclose(u[:2], 0.0, atol=1e-12)
    # small core: the infinite line-vortex value 2 G0 / (pi b0), within (2 rc / b0)^2
    np.testing.assert_allclose(-u[2], 2.0 * gamma / (np.pi * b0), rtol=1.01 * (2.0 * core / b0) ** 2 + 1e-7)
    if core == 2.6:
        assert 8.0 < -float(u[2]) < 12.0     # closed form: 8-12 m/s far behind a C-17


def test_vortex_downwash_abeam_wing_is_half():
    carrier = Carrier()
    b0, gamma = _pair(carrier)
    at_wing = wake.vortex_downwash(_pt(carrier.wing_ahead_of_sill_m, 0.0, carrier.vortex_height_m), carrier)
    two_d = 2.0 * gamma / (np.pi * b0) / (1.0 + (2.0 * carrier.vortex_core_radius_m / b0) ** 2)
    # semi-infinite vortex seen from its starting plane: (1 + cos 90 deg) / 2 of the 2-D value
    np.testing.assert_allclose(at_wing[0, 2], -0.5 * two_d, rtol=1e-12)


def test_vortex_downwash_mirror_symmetric():
    carrier = Carrier()
    pts = jnp.array([[-30.0, 3.0, 1.0], [5.0, 8.0, -2.0], [-80.0, 25.0, 9.0]])
    mirrored = pts * jnp.array([1.0, -1.0, 1.0])
    u, um = wake.vortex_downwash(pts, carrier), wake.vortex_downwash(mirrored, carrier)
    # the pair is symmetric about y = 0: u_y flips, u_z does not
    np.testing.assert_allclose(um, u * jnp.array([1.0, -1.0, 1.0]), rtol=1e-12, atol=1e-14)
