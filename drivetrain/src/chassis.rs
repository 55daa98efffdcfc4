//! `drivetrain.chassis`: road load, friction brakes and longitudinal dynamics (SPEC C1-C8).
//!
//! ```text
//! rho     = p_amb / (R_air T_amb)                                 (C1)
//! theta   = atan(grade / 100)                                     (C2)
//! F_aero  = 0.5 rho c_d A v^2                                     (C3)
//! F_rr    = m g cos(theta) (c0 + c1 v)       for v > 0            (C4)
//! F_grade = m g sin(theta)                                        (C5)
//! T_brake = brake_torque + brake_torque_max * brake_pedal / 100, clamped to [0, max]   (C6)
//! m_eq dv/dt = (T_axle - T_brake) / r - F_aero - F_rr - F_grade   (C7)
//! m_eq    = m + J_wheels / r^2 + drive_inertia / r^2
//! w_wheel = v / r                                                 (C8)
//! ```
//!
//! `drive_inertia` is the inertia of the driveline reflected at the axle by the final drive
//! (`(J_trans_in + L J_shaft) (i_g i_fd)^2` of C7).
//!
//! Standstill (C7 at v = 0): the vehicle stays at rest while
//! `T_axle / r - F_grade - F_extra <= T_brake / r + m g cos(theta) c0`; otherwise it leaves
//! rest with `((T_axle - T_brake) / r - F_grade - F_extra) / m_eq` (no rolling resistance, no
//! aero, no road-load extension at v = 0). Forward Euler: `distance += v(t_k) dt`,
//! `v = max(v + a dt, 0)` (no rolling back).
//!
//! `extra_force` (optional input) is an additional force opposing forward motion, N (a
//! negative value pushes); it acts at every speed like the grade force.
//!
//! Extensions (`ext`, neutral by default): `road_load_a_N`, `road_load_b_N_s_per_m`,
//! `road_load_c_N_s2_per_m2` add `A + B v + C v^2` opposing motion for v > 0 (the
//! `chassis.road_load` extension); `extra_mass_kg` adds to `m` wherever it appears (C4, C5,
//! C7 and the standstill rule; the `chassis.mass` extension).

use plant_core::params::{check_finite, check_non_negative, check_positive};
use plant_core::ParamError;
use serde::{Deserialize, Serialize};

pub mod component;

/// Model extensions of the chassis (all neutral by default).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisExt {
    /// Extra constant road load A for v > 0, N.
    #[serde(default, rename = "road_load_a_N")]
    pub road_load_a_n: f64,
    /// Extra road load B v, N s/m.
    #[serde(default, rename = "road_load_b_N_s_per_m")]
    pub road_load_b_n_s_per_m: f64,
    /// Extra road load C v^2, N s2/m2.
    #[serde(default, rename = "road_load_c_N_s2_per_m2")]
    pub road_load_c_n_s2_per_m2: f64,
    /// Added to the test mass m everywhere, kg.
    #[serde(default)]
    pub extra_mass_kg: f64,
}

impl ChassisExt {
    /// True when every field has its neutral value (the model without extensions).
    pub fn is_neutral(&self) -> bool {
        *self == ChassisExt::default()
    }
}

/// `chassis.json` (SPEC 3.2), keys as in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Test mass m (C4, C5, C7), kg.
    pub mass_kg: f64,
    /// Frontal area A (C3), m2.
    pub frontal_area_m2: f64,
    /// Drag coefficient c_d (C3), -.
    pub drag_coefficient: f64,
    /// Rolling radius r (C7, C8), m.
    pub wheel_rolling_radius_m: f64,
    /// Rolling-resistance coefficient c0 (C4), -.
    pub rolling_resistance_c0: f64,
    /// Speed term c1 of the rolling resistance (C4), s/m.
    pub rolling_resistance_c1_s_per_m: f64,
    /// Four wheels, tyres, axles and brakes J_wheels (C7), kg m2.
    pub wheel_inertia_total_kg_m2: f64,
    /// g (C4, C5), m/s2.
    pub gravity_m_per_s2: f64,
    /// R_air (C1), J/(kg K).
    #[serde(rename = "air_gas_constant_J_per_kg_K")]
    pub air_gas_constant_j_per_kg_k: f64,
    /// Friction brake torque at 100 % pedal, total (C6), Nm.
    #[serde(rename = "brake_torque_max_Nm")]
    pub brake_torque_max_nm: f64,
    /// Model extensions (neutral by default; not written when neutral).
    #[serde(default, skip_serializing_if = "ChassisExt::is_neutral")]
    pub ext: ChassisExt,
}

impl ChassisParams {
    /// Parses and validates `chassis.json`; errors name the JSON path.
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ParamError> {
        let p: ChassisParams = plant_core::params::from_value(v)?;
        p.validate()?;
        Ok(p)
    }

    /// Range checks.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_positive("mass_kg", self.mass_kg)?;
        check_positive("frontal_area_m2", self.frontal_area_m2)?;
        check_non_negative("drag_coefficient", self.drag_coefficient)?;
        check_positive("wheel_rolling_radius_m", self.wheel_rolling_radius_m)?;
        check_non_negative("rolling_resistance_c0", self.rolling_resistance_c0)?;
        check_non_negative(
            "rolling_resistance_c1_s_per_m",
            self.rolling_resistance_c1_s_per_m,
        )?;
        check_non_negative("wheel_inertia_total_kg_m2", self.wheel_inertia_total_kg_m2)?;
        check_positive("gravity_m_per_s2", self.gravity_m_per_s2)?;
        check_positive(
            "air_gas_constant_J_per_kg_K",
            self.air_gas_constant_j_per_kg_k,
        )?;
        check_non_negative("brake_torque_max_Nm", self.brake_torque_max_nm)?;
        check_finite("ext.road_load_a_N", self.ext.road_load_a_n)?;
        check_finite("ext.road_load_b_N_s_per_m", self.ext.road_load_b_n_s_per_m)?;
        check_finite(
            "ext.road_load_c_N_s2_per_m2",
            self.ext.road_load_c_n_s2_per_m2,
        )?;
        check_finite("ext.extra_mass_kg", self.ext.extra_mass_kg)?;
        if self.mass_kg + self.ext.extra_mass_kg <= 0.0 {
            return Err(ParamError::new(
                "ext.extra_mass_kg",
                format!(
                    "mass_kg + extra_mass_kg must be positive, found {}",
                    self.mass_kg + self.ext.extra_mass_kg
                ),
            ));
        }
        Ok(())
    }
}

pub use component::{input, output};

/// The road and the vehicle body: forces, brakes and the speed/distance states.
///
/// Embedded without the assembly, from the reference parameters: with no axle torque and no
/// brake on a flat road the vehicle decelerates by road load over equivalent mass, and it
/// coasts down.
///
/// ```
/// use plant_drivetrain::{Chassis, ChassisInputs, ChassisParams};
/// let text = include_str!("../../data/reference/wsu_p2/chassis.json");
/// let p = ChassisParams::from_json(&serde_json::from_str(text).unwrap()).unwrap();
/// let mut ch = Chassis::new(&p).unwrap();
/// ch.set_speed(25.0); // m/s
/// let u = ChassisInputs::default(); // no torque, no brake, flat road, 25 degC, 101.325 kPa
/// let rho = ch.air_density(u.ambient_temp_k, u.ambient_pressure_pa);
/// let a = ch.forces(25.0, &u).acceleration;
/// assert!((a + ch.road_load(25.0, rho) / ch.m_eq(0.0)).abs() < 1e-9);
/// for _ in 0..1000 {
///     ch.step(0.01, &u); // 10 s
/// }
/// assert!(ch.speed() < 25.0 + 10.0 * a / 2.0 && ch.speed() > 25.0 + 10.0 * a * 1.5);
/// assert!(ch.distance() > 200.0 && ch.distance() < 250.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Chassis {
    mass: f64,
    area_cd_half: f64,
    radius: f64,
    c0: f64,
    c1: f64,
    wheel_inertia: f64,
    g: f64,
    r_air: f64,
    brake_max: f64,
    ext_a: f64,
    ext_b: f64,
    ext_c: f64,
    v: f64,
    distance: f64,
}

/// Operating conditions of one chassis evaluation (the inputs of the component).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisInputs {
    /// Axle torque, Nm.
    pub axle_torque: f64,
    /// Friction brake torque (before the pedal part), Nm.
    pub brake_torque: f64,
    /// Brake pedal, %.
    pub brake_pedal: f64,
    /// Reflected driveline inertia at the axle, kg m2.
    pub drive_inertia: f64,
    /// Road grade, %.
    pub road_grade_pct: f64,
    /// Ambient temperature, K.
    pub ambient_temp_k: f64,
    /// Ambient pressure, Pa.
    pub ambient_pressure_pa: f64,
    /// Extra force opposing motion, N.
    pub extra_force: f64,
}

impl Default for ChassisInputs {
    fn default() -> Self {
        ChassisInputs {
            axle_torque: 0.0,
            brake_torque: 0.0,
            brake_pedal: 0.0,
            drive_inertia: 0.0,
            road_grade_pct: 0.0,
            ambient_temp_k: 298.15,
            ambient_pressure_pa: 101_325.0,
            extra_force: 0.0,
        }
    }
}

/// Forces and the resulting acceleration at one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisForces {
    /// dv/dt, m/s2.
    pub acceleration: f64,
    /// Equivalent mass m_eq, kg.
    pub m_eq: f64,
    /// Aerodynamic drag (C3), N.
    pub aero: f64,
    /// Rolling resistance (C4) + road-load extension + extra force, N (0 at rest except extra).
    pub rolling: f64,
    /// Grade force (C5), N.
    pub grade: f64,
    /// Applied friction brake torque (C6), Nm.
    pub brake_torque: f64,
}

impl Chassis {
    /// The registered component kind of the chassis.
    pub const KIND: &'static str = "drivetrain.chassis";

    /// A chassis at rest from validated parameters.
    pub fn new(p: &ChassisParams) -> Result<Self, ParamError> {
        p.validate()?;
        Ok(Chassis {
            mass: p.mass_kg + p.ext.extra_mass_kg,
            area_cd_half: 0.5 * p.drag_coefficient * p.frontal_area_m2,
            radius: p.wheel_rolling_radius_m,
            c0: p.rolling_resistance_c0,
            c1: p.rolling_resistance_c1_s_per_m,
            wheel_inertia: p.wheel_inertia_total_kg_m2,
            g: p.gravity_m_per_s2,
            r_air: p.air_gas_constant_j_per_kg_k,
            brake_max: p.brake_torque_max_nm,
            ext_a: p.ext.road_load_a_n,
            ext_b: p.ext.road_load_b_n_s_per_m,
            ext_c: p.ext.road_load_c_n_s2_per_m2,
            v: 0.0,
            distance: 0.0,
        })
    }

    /// Vehicle speed state, m/s.
    pub fn speed(&self) -> f64 {
        self.v
    }
    /// Distance state, m.
    pub fn distance(&self) -> f64 {
        self.distance
    }
    /// Sets the speed state (benches), m/s, clamped at 0.
    pub fn set_speed(&mut self, v: f64) {
        self.v = v.max(0.0);
    }
    /// Rolling radius r, m.
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Mass m (with the extension), kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Equivalent mass m + J_wheels / r^2 + drive_inertia / r^2, kg.
    pub fn m_eq(&self, drive_inertia: f64) -> f64 {
        self.mass + (self.wheel_inertia + drive_inertia) / (self.radius * self.radius)
    }
    /// Air density (C1) from ambient temperature (K) and pressure (Pa), kg/m3.
    pub fn air_density(&self, ambient_temp_k: f64, ambient_pressure_pa: f64) -> f64 {
        ambient_pressure_pa / (self.r_air * ambient_temp_k)
    }

    /// Flat-road road load at speed `v` > 0 m/s with air density `rho`, N: aero + rolling +
    /// the road-load extension (0 at v <= 0).
    pub fn road_load(&self, v: f64, rho: f64) -> f64 {
        if v <= 0.0 {
            return 0.0;
        }
        rho * self.area_cd_half * v * v
            + self.mass * self.g * (self.c0 + self.c1 * v)
            + self.ext_a
            + self.ext_b * v
            + self.ext_c * v * v
    }

    /// Forces and acceleration at speed `v` m/s (C1-C7 with the standstill rule).
    #[inline]
    pub fn forces(&self, v: f64, u: &ChassisInputs) -> ChassisForces {
        let rho = self.air_density(u.ambient_temp_k, u.ambient_pressure_pa);
        // sin and cos of theta = atan(g): exact identities, without the trigonometric calls.
        let g = u.road_grade_pct / 100.0;
        let cos = 1.0 / (1.0 + g * g).sqrt();
        let sin = g * cos;
        let m_eq = self.m_eq(u.drive_inertia);
        let brake =
            (u.brake_torque + self.brake_max * u.brake_pedal / 100.0).clamp(0.0, self.brake_max);
        let grade = self.mass * self.g * sin;
        let r = self.radius;
        if v > 0.0 {
            let aero = rho * self.area_cd_half * v * v;
            let rolling = self.mass * self.g * cos * (self.c0 + self.c1 * v)
                + self.ext_a
                + self.ext_b * v
                + self.ext_c * v * v
                + u.extra_force;
            let acc = ((u.axle_torque - brake) / r - aero - rolling - grade) / m_eq;
            ChassisForces {
                acceleration: acc,
                m_eq,
                aero,
                rolling,
                grade,
                brake_torque: brake,
            }
        } else {
            let drive = u.axle_torque / r - grade - u.extra_force;
            let hold = brake / r + self.mass * self.g * cos * self.c0;
            let acc = if drive <= hold {
                0.0
            } else {
                ((u.axle_torque - brake) / r - grade - u.extra_force) / m_eq
            };
            ChassisForces {
                acceleration: acc,
                m_eq,
                aero: 0.0,
                rolling: u.extra_force,
                grade,
                brake_torque: brake,
            }
        }
    }

    /// One forward-Euler step of `dt` s (plain API); returns the forces of the step.
    pub fn step(&mut self, dt: f64, u: &ChassisInputs) -> ChassisForces {
        let f = self.forces(self.v, u);
        self.distance += self.v * dt;
        self.v = (self.v + f.acceleration * dt).max(0.0);
        f
    }
}
