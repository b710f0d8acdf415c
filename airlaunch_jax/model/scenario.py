"""The scenario: frozen-dataclass PyTrees for everything static about one extraction.

A `Scenario` is the model (geometry, masses, coefficients, options); the state that
changes every step lives in `airlaunch_jax.sim.state`. Every float field is a PyTree leaf,
so `jax.jit`, `jax.vmap` and `jax.grad` reach it; options that change array shapes or the
code path (integer counts, the parachute model, the time grid) are static metadata.

Each field's metadata holds its physical range (checked by `airlaunch_jax.model.validation`
before tracing) and its source: a paper equation, a report, or "[est]" for an engineering
estimate.
"""
import dataclasses
import enum
from dataclasses import dataclass, field

import jax

from ..physics.wake_field import FittedWake


def _param(default, lo, hi, source, *, lo_open=False, static=False):
    """A scenario field with its allowed range [lo, hi] (or (lo, hi]) and its source."""
    return field(default=default, metadata=dict(range=(lo, hi), lo_open=lo_open,
                                                source=source, static=static))


def _pytree(cls):
    """Frozen dataclass registered as a PyTree; fields marked static become metadata."""
    cls = dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    meta = [f.name for f in fields if f.metadata.get("static", False)]
    data = [f.name for f in fields if not f.metadata.get("static", False)]
    return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)


class ChuteModel(enum.Enum):
    """How the guide parachute acts on the vehicle."""
    KIRCHHOFF = "kirchhoff"   # 6-DOF canopy body, paper Eq. (2)-(3), elastic riser
    SIMPLE = "simple"         # tension q*CA along the nozzle's air velocity, paper ref. [9]


@_pytree
class Carrier:
    """The carrying aircraft: level flight at constant pitch (paper section 3)."""
    altitude_m: float = _param(10_000.0, 0.0, 20_000.0, "paper section 3")
    speed_mps: float = _param(210.0, 50.0, 300.0, "paper section 3", lo_open=False)
    pitch_deg: float = _param(5.0, 0.0, 20.0, "paper sections 3.1-3.3 (3-8 deg studied)")
    mass_kg: float = _param(200_000.0, 50_000.0, 600_000.0,
                            "[est] C-17 at 180-265 t in cruise")
    wingspan_m: float = _param(51.75, 10.0, 100.0, "C-17 span, manufacturer's data")
    wing_ahead_of_sill_m: float = _param(25.0, 0.0, 60.0,
                                         "[est] wing quarter chord to ramp sill, C-17 class")
    vortex_height_m: float = _param(5.0, -10.0, 20.0,
                                    "[est] trailing vortices above the floor plane (high wing)")
    vortex_core_radius_m: float = _param(2.6, 0.1, 10.0,
                                         "[est] 0.05 x span (cf. Ahmad, Proctor et al., AIAA 2014)")


@_pytree
class CarrierMotion:
    """The carrier's longitudinal response to the load (`physics.carrier_motion`): a rigid
    airframe with short-period and phugoid derivatives and a pitch-hold autopilot, coupled
    both ways with the vehicle through the floor. `Scenario.carrier_motion = None` (the
    default) keeps the paper's carrier at constant speed and pitch. `carrier.mass_kg` is the
    gross mass, load included."""
    pitch_gyration_m: float = _param(10.1, 1.0, 50.0,
                                     "[est] Roskam (Airplane Design, part V) nondimensional radius of gyration "
                                     "0.38 for jet transports, times half the C-17's 53.0 m length", lo_open=True)
    wing_area_m2: float = _param(353.0, 10.0, 2000.0, "C-17 wing area 3,800 ft^2, manufacturer's data",
                                 lo_open=True)
    mean_chord_m: float = _param(6.82, 0.5, 30.0, "[est] wing area over span (353 / 51.75 m)", lo_open=True)
    lift_curve_slope_per_rad: float = _param(5.6, 0.0, 10.0,
                                             "[est] USAF DATCOM (Polhamus) for aspect ratio 7.6, M 0.70 and "
                                             "~22 deg half-chord sweep: 5.6 /rad")
    lift_to_drag: float = _param(17.0, 5.0, 40.0, "[est] jet transports in cruise, 15-20")
    cm_alpha_per_rad: float = _param(-1.2, -5.0, 0.0,
                                     "[est] static margin 0.21 of the mean chord times the lift slope "
                                     "(transports 0.05-0.25)")
    cm_q_per_rad: float = _param(-20.0, -60.0, 0.0, "[est] pitch damping of transports, -15 to -30")
    cm_alpha_dot_per_rad: float = _param(-6.0, -30.0, 0.0, "[est] tail lag, about a third of C_mq")
    cg_ahead_of_sill_m: float = _param(25.0, 0.0, 60.0,
                                       "[est] near the wing's quarter chord (carrier.wing_ahead_of_sill_m)")
    cg_above_floor_m: float = _param(1.5, -5.0, 10.0, "[est] about a third of the hold's height")
    autopilot_pitch_gain_ps2: float = _param(1.0, 0.0, 20.0,
                                             "[est] pitch hold, nose-down acceleration per radian of pitch error "
                                             "(Stevens and Lewis, section 4.5: a pitch-attitude hold loop)")
    autopilot_rate_gain_ps: float = _param(1.0, 0.0, 20.0, "[est] pitch-rate damper, per rad/s")
    autopilot_integral_gain_ps3: float = _param(0.2, 0.0, 20.0, "[est] integral of the pitch error")


@_pytree
class Hold:
    """Cargo hold geometry and contact laws; carrier frame has its origin on the sill.

    x runs forward along the floor, z up normal to the floor, y to the left. The floor
    and the ramp (in line with it for airdrop) cover 0 <= x <= floor + ramp length.
    """
    floor_length_m: float = _param(20.7, 1.0, 60.0, "C-17 cargo floor, manufacturer's data")
    ramp_length_m: float = _param(6.1, 0.0, 15.0, "C-17 ramp, in line for airdrop, manufacturer's data")
    width_m: float = _param(5.49, 1.0, 10.0, "C-17 floor width, manufacturer's data")
    ceiling_height_m: float = _param(4.11, 1.0, 10.0, "C-17 height aft of the wing box, manufacturer's data")
    ceiling_aft_x_m: float = _param(0.0, 0.0, 30.0,
                                    "[est] the raised aft door's lip stands above the sill: the ceiling "
                                    "runs over the ramp to x = 0")
    friction_coefficient: float = _param(0.02, 0.0, 1.0,
                                         "[est] rolling, along the cradle: roller conveyors 0.01-0.03")
    side_friction_coefficient: float = _param(0.4, 0.0, 2.0,
                                              "[est] cradle wheels side-slipping; skin sliding on metal")
    floor_stiffness_npm2: float = _param(3.5e6, 1.0e4, 1.0e9,
                                         "[est] conveyor support per metre of rail: ~3 mm static "
                                         "deflection under the default vehicle", lo_open=True)
    floor_damping_nspm2: float = _param(3.0e4, 0.0, 1.0e8, "[est] per metre of rail, ~0.25 of critical")
    sill_radius_m: float = _param(0.1, 1.0e-3, 1.0,
                                  "[est] rounded aft edge of the ramp: a cylinder joining the floor to "
                                  "the ramp's underside (~0.2 m thick)", lo_open=True)
    sill_stiffness_npm: float = _param(4.0e7, 1.0e4, 1.0e9,
                                       "[est] rail on the steel sill roller, ramp aft structure in series: "
                                       "~4 mm under half the vehicle's weight per rail", lo_open=True)
    sill_damping_nspm: float = _param(3.0e5, 0.0, 1.0e8, "[est] per rail, ~0.25 of critical")
    contact_stiffness_npm: float = _param(3.0e6, 1.0e4, 1.0e9,
                                          "[est] skin on ceiling or wall, per body station")
    contact_damping_nspm: float = _param(5.0e4, 0.0, 1.0e8, "[est] per body station, ~0.25 of critical")
    contact_smoothing_m: float = _param(2.0e-3, 1.0e-5, 0.05,
                                        "[est] width of the smoothed onset of every contact; clear by more "
                                        "than this, a contact exerts no force", lo_open=True)
    rolling_slip_mps: float = _param(0.01, 1.0e-4, 1.0,
                                     "[est] creep speed of the regularised rolling-resistance law "
                                     "(multibody stiction speeds are 1e-3 to 1e-1 m/s)", lo_open=True)
    friction_slip_mps: float = _param(0.1, 1.0e-4, 1.0,
                                      "[est] Coulomb regularisation speed of side slip and sliding skin",
                                      lo_open=True)
    release_delay_s: float = _param(0.0, 0.0, 10.0, "sequence: the restraint lets go after this delay")
    restraint_stiffness_npm: float = _param(1.3e7, 0.0, 1.0e9, "[est] 20 rad/s on 32.7 t")
    restraint_damping_nspm: float = _param(1.3e6, 0.0, 1.0e9, "[est] critical on 32.7 t")


@_pytree
class Vehicle:
    """The launch vehicle with its cradle, one rigid body (cradle mass lumped in).

    Body frame: origin at the centre of gravity, x toward the nose, z away from the cradle.
    """
    length_m: float = _param(20.1, 2.0, 60.0, "QuickReach 65.8 ft dummy booster (Air Force Magazine, 7 Oct 2005)")
    mass_kg: float = _param(32_700.0, 100.0, 200_000.0, "QuickReach drop 3, 72 klb (AFFTC release, 2006)",
                            lo_open=True)
    diameter_m: float = _param(2.2, 0.2, 6.0, "[est] QuickReach diameter not published", lo_open=True)
    cg_from_nozzle_fraction: float = _param(0.4428, 0.2, 0.8,
                                            "calibrated to the paper's section 3.2 outcome: posterior mean 0.4428 +- 0.0061, prior uniform[0.40, 0.50] (airlaunch calibrate data/paper_experiments.toml --priors data/paper_priors.toml --method importance --prior-draws 4096, results/calibration_paper)")
    nose_length_m: float = _param(4.0, 0.1, 15.0, "[est] conical fairing, ~1.8 diameters")
    cradle_height_m: float = _param(0.4, 0.05, 2.0, "[est] cradle standoff under the body")
    cradle_aft_m: float = _param(0.5, 0.0, 30.0, "[est] cradle aft end, from the nozzle end")
    cradle_fwd_m: float = _param(15.0, 0.5, 60.0,
                                 "[est] cradle forward end, from the nozzle end: under ~3/4 of the length")
    cradle_half_width_m: float = _param(0.8, 0.05, 3.0, "[est] rail half spacing")
    rail_tip_radius_m: float = _param(20.0, 0.1, 100.0,
                                      "[est] skid tip beyond each rail's forward end: a 20 m arc, 2 cm "
                                      "up over its first 0.9 m, so the cradle leaves the sill roller "
                                      "over decimetres, not at a square corner", lo_open=True)
    nozzle_to_sill_m: float = _param(6.1, 0.0, 60.0, "[est] nozzle at the ramp hinge at t = 0")
    lateral_offset_m: float = _param(0.0, -2.0, 2.0, "initial lateral offset (0 = symmetric case)")
    yaw_deg: float = _param(0.0, -10.0, 10.0, "initial yaw relative to the hold axis")
    # appendages in the air loads: planform added to the body's strips (physics page, section 7)
    cradle_crossflow_width_m: float = _param(0.38, 0.0, 5.0,
                                             "crossflow width the cradle adds to the body's strips from "
                                             "cradle_aft_m to cradle_fwd_m (0 = the body alone); "
                                             "calibrated to the paper's section 3.2 outcome: posterior mean 0.38 +- 0.24, prior uniform[0, 0.8], not identified (airlaunch calibrate data/paper_experiments.toml --priors data/paper_priors.toml --method importance --prior-draws 4096, results/calibration_paper)")
    aft_flare_width_m: float = _param(0.29, 0.0, 5.0,
                                      "crossflow width a nozzle bell or skirt flare adds over the aft "
                                      "aft_flare_length_m (0 = none); "
                                      "calibrated to the paper's section 3.2 outcome: posterior mean 0.29 +- 0.18, prior uniform[0, 0.6], not identified (airlaunch calibrate data/paper_experiments.toml --priors data/paper_priors.toml --method importance --prior-draws 4096, results/calibration_paper)")
    aft_flare_length_m: float = _param(1.5, 0.0, 10.0, "[est] length of that flare from the nozzle end")
    # mass properties: measured radii of gyration about the CG, or 0 for the first estimate of
    # physics.vehicle_body (a solid cylinder of the length and diameter above)
    roll_gyration_m: float = _param(0.0, 0.0, 30.0,
                                    "measured, about the long axis; 0 = [est] solid cylinder, r / sqrt 2")
    pitch_gyration_m: float = _param(6.02, 0.0, 60.0,
                                     "about a transverse axis (0 = [est] solid cylinder, sqrt((3 r^2 + L^2) / 12)); "
                                     "calibrated to the paper's section 3.2 outcome: posterior mean 6.02 +- 0.58, prior uniform[5, 7], not identified (airlaunch calibrate data/paper_experiments.toml --priors data/paper_priors.toml --method importance --prior-draws 4096, results/calibration_paper)")
    # static: resolution of the load and skin-contact stations along the body
    body_stations: int = _param(16, 4, 128, "stations for air loads, ceiling and walls", static=True)


@_pytree
class Aero:
    """Vehicle air loads: Jorgensen slender-body model on strips in the local wake flow."""
    axial_coefficient: float = _param(0.396, 0.0, 2.0,
                                      "C_A0 of a blunt-based cylinder at M 0.7; "
                                      "calibrated to the paper's section 3.2 outcome: posterior mean 0.396 +- 0.099, prior truncated normal(0.4, 0.1, [0.1, 0.8]), not identified (airlaunch calibrate data/paper_experiments.toml --priors data/paper_priors.toml --method importance --prior-draws 4096, results/calibration_paper)")
    crossflow_factor: float = _param(-1.0, -1.0, 1.0,
                                     "Jorgensen eta; -1 = from the table vs L/D (NASA TR R-474)")
    hold_shield_factor: float = _param(0.1, 0.0, 1.0, "[est] flow speed ratio inside the hold")
    shield_recovery_m: float = _param(4.0, 0.1, 50.0, "[est] deficit length behind the sill")
    shield_edge_m: float = _param(0.5, 0.01, 10.0, "[est] shear-layer thickness at the hold edges")
    wake_downwash: float = _param(1.0, 0.0, 2.0, "scale on the vortex-pair downwash (1 = Ahmad et al.)")
    # the carrier's wake: None = the analytic model of `physics.wake` (the shield fields above);
    # a FittedWake (`physics.wake_field`) = a field fitted to flow-field tables. In a scenario
    # file: wake = "analytic", "cfd" (the shipped CFD fit) or the path of a fitted .npz.
    wake: FittedWake | None = field(default=None, metadata=dict(
        toml="wake", source="analytic (estimates above); \"cfd\" = fitted to the shipped OpenFOAM solutions"))


@_pytree
class Chute:
    """Guide parachute on the nozzle: canopy, suspension lines and riser."""
    drag_area_m2: float = _param(3.0, 0.0, 50.0, "paper section 3.3 (CA 2, 3, 4 m^2)", lo_open=True)
    drag_coefficient: float = _param(0.6, 0.3, 1.0, "Knacke: ring slot 0.56-0.65", lo_open=True)
    fill_constant: float = _param(14.0, 1.0, 30.0, "Knacke: n = 14 ring slot (t_f = n D0 / V)")
    fill_exponent: float = _param(1.0, 0.5, 8.0, "Knacke: j = 1 ring slot")
    mass_kg: float = _param(10.0, 0.1, 500.0, "[est] 2.5 m canopy, lines and riser", lo_open=True)
    added_mass_coefficient: float = _param(0.5, 0.0, 2.0, "[est] on rho x hemisphere volume (cf. Lingard, RAE TR 79141)")
    riser_length_m: float = _param(30.0, 1.0, 200.0, "[est] canopy clear of the near wake", lo_open=True)
    line_length_ratio: float = _param(1.0, 0.3, 3.0, "[est] suspension lines / D0")
    riser_rated_load_n: float = _param(100_000.0, 1_000.0, 1.0e7, "[est] ~3x the steady pull")
    riser_rated_strain: float = _param(0.2, 0.01, 0.5, "nylon 20-25 % at rated load (Knacke, Parachute Recovery Systems Design Manual)")
    riser_damping_ratio: float = _param(0.3, 0.0, 2.0, "[est] of the canopy-on-riser mode")
    rotational_damping: float = _param(0.5, 0.0, 10.0, "[est] canopy pitch/yaw damping coefficient")
    model: ChuteModel = _param(ChuteModel.KIRCHHOFF, None, None, "paper Eq. (2)-(3), or the tension model of its ref. [9]",
                               static=True)
    # the riser with mass (`physics.riser_line`): 1 segment = the massless riser above
    riser_segments: int = _param(1, 1, 64, "lumped-mass line of N elastic segments; 1 = the massless riser "
                                 "(the paper's, its conclusion lists line dynamics as future work)", static=True)
    riser_line_density_kgpm: float = _param(0.1, 1.0e-4, 5.0,
                                            "[est] webbing rated ~100 kN: 0.06-0.15 kg/m (Knacke, table of "
                                            "riser materials: nylon and Kevlar tapes)", lo_open=True)
    riser_width_m: float = _param(0.05, 0.001, 0.5, "[est] 2-inch webbing", lo_open=True)
    riser_drag_coefficient: float = _param(1.2, 0.0, 2.5,
                                           "crossflow drag of a line normal to the flow: 1.2, a circular "
                                           "cylinder's subcritical value (Hoerner, Fluid-Dynamic Drag, ch. 3) [est]")
    in_wake: bool = _param(False, None, None,
                           "the canopy's drag in the carrier's local wake flow (the scenario's wake, analytic or "
                           "fitted) instead of the free stream; False = the paper's assumption (its section 2.2), "
                           "which its conclusion lists as future work", static=True)


@_pytree
class Turbulence:
    """Atmospheric turbulence along the flight path: Dryden gusts (MIL-F-8785C, 3.7).

    One intensity for the three components and one scale length, as the specification gives
    above 2,000 ft. The realisation is drawn from a random key passed to `simulate`, not
    stored here: the scenario says how rough the air is, the key which gusts it meets.
    """
    intensity_mps: float = _param(0.0, 0.0, 30.0,
                                  "0 = calm (the default); MIL-F-8785C high-altitude exceedance chart at 10 km: light 0.28, "
                                  "moderate 1.63, severe 5.15 m/s")
    scale_length_m: float = _param(533.4, 10.0, 5000.0, "MIL-F-8785C: L = 1,750 ft above 2,000 ft",
                                   lo_open=True)


@_pytree
class Sim:
    """Time grid: static, since it fixes the number of steps and the output shape."""
    dt_s: float = _param(0.01, 1.0e-5, 0.05, "converged: tests/test_convergence.py", lo_open=True,
                         static=True)
    duration_s: float = _param(12.0, 0.01, 120.0, "12 s of flight", lo_open=True, static=True)
    output_interval_s: float = _param(0.02, 1.0e-5, 10.0, "saved samples", lo_open=True, static=True)
    sill_substeps: int = _param(4, 1, 64, "RK4 sub-steps while a rail's end is on the sill: "
                                "tests/test_gradient_fidelity.py, results/gradient_map.md", static=True)


@_pytree
class Slosh:
    """Propellant slosh (`physics.slosh`): equal cylindrical tanks on the vehicle's axis, one
    equivalent pendulum each. `Scenario.slosh = None` (the default) keeps the liquid frozen in
    the rigid vehicle, as the paper does."""
    tanks: int = _param(2, 1, 4, "tanks along the axis", static=True)
    tank_diameter_m: float = _param(2.0, 0.1, 6.0, "[est] the 2.2 m body less wall and insulation", lo_open=True)
    tank_length_m: float = _param(4.0, 0.1, 30.0, "[est] two tanks that hold 88 % of the vehicle's mass when full", lo_open=True)
    fill_fraction: float = _param(0.5, 0.05, 1.0,
                                  "[est] liquid depth over tank length under axial acceleration; the study "
                                  "varies it")
    liquid_density_kgpm3: float = _param(1141.0, 100.0, 2000.0, "liquid oxygen at its normal boiling point "
                                         "(NIST Chemistry WebBook)", lo_open=True)
    liquid_viscosity_m2ps: float = _param(1.7e-7, 0.0, 1.0e-3, "liquid oxygen: 1.9e-4 Pa s over 1141 kg/m^3 "
                                          "(NIST Chemistry WebBook)")
    first_tank_from_nozzle_fraction: float = _param(0.25, 0.0, 1.0, "[est] first tank's centre from the nozzle")
    tank_spacing_fraction: float = _param(0.35, 0.0, 1.0, "[est] between tank centres, of the length")
    baffle_damping_ratio: float = _param(0.0, 0.0, 0.5,
                                         "damping added by baffles (ring baffles 0.01-0.05, SP-106 ch. 4); "
                                         "0 = smooth walls")
    rod_frequency_radps: float = _param(80.0, 1.0, 500.0,
                                        "[numerical] stiffness of the pendulum's rod, about 20x the slosh frequency "
                                        "in 1 g; halved and doubled in tests/test_slosh.py", lo_open=True)
    rod_damping_ratio: float = _param(1.0, 0.0, 5.0, "[numerical] damping of the rod's stretch")
    lock_frequency_radps: float = _param(0.0, 0.0, 2000.0,
                                         "0 = free liquid; > 0 holds each slosh mass at its hinge (a frozen "
                                         "liquid, for checks)")


@_pytree
class Scenario:
    """One extraction: carrier, hold, vehicle, air loads, parachute, turbulence and time grid."""
    carrier: Carrier = field(default_factory=Carrier)
    hold: Hold = field(default_factory=Hold)
    vehicle: Vehicle = field(default_factory=Vehicle)
    aero: Aero | None = field(default_factory=Aero)
    chute: Chute | None = field(default_factory=Chute)
    turbulence: Turbulence = field(default_factory=Turbulence)
    sim: Sim = field(default_factory=Sim)
    # the paper's future work (issues 29 and 30): off by default
    carrier_motion: CarrierMotion | None = None
    slosh: Slosh | None = None


def default_scenario() -> Scenario:
    """The paper's baseline: 10 km, 210 m/s, carrier pitch 5 deg, parachute CA 3 m^2."""
    return Scenario()
