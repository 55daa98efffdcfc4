//! Parameter schema of `engine.mean_value`: the reference engine files
//! (`engine_lea.json`, `engine_stock.json`, SPEC 3.6) plus the optional `ext` and `map_only`
//! blocks.
//!
//! Keys keep the units of the files (rpm, kPa, g/s, bar, ...); the model converts at its
//! boundary. Every struct denies unknown fields; [`EngineParams::validate`] checks ranges and
//! names the JSON path of a bad value (`displacement_m3: must be positive, found -1`).

#![allow(non_snake_case)] // keys mirror the files (`_J_per_kg`, `_K_per_unit_pr`)

use plant_core::params::{check_efficiency, check_finite, check_non_negative, check_positive};
use plant_core::{ParamError, Table1D, Table2D};
use serde::{Deserialize, Serialize};

/// Fuel properties (`fuel` block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuelParams {
    /// Fuel name (information).
    pub name: String,
    /// Stoichiometric air/fuel mass ratio, - (E7, E10).
    pub stoichiometric_afr: f64,
    /// Lower heating value, J/kg (E7, fuel power).
    pub lower_heating_value_J_per_kg: f64,
    /// Fuel density, kg/m3 (information for volume bookkeeping).
    pub density_kg_per_m3: f64,
    /// Carbon mass fraction w_C, - (E11 carbon balance).
    pub carbon_mass_fraction: f64,
    /// How the blend values were derived (information).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub composition_note: Option<String>,
}

/// Intake air path (`intake` block, E2-E5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntakeParams {
    /// Manifold + port volume V_man, m3 (E5).
    pub manifold_volume_m3: f64,
    /// Throttle bore diameter, m (E2).
    pub throttle_bore_m: f64,
    /// Throttle discharge coefficient Cd, - (E3), in (0, 1].
    pub throttle_discharge_coefficient: f64,
    /// Heat capacity ratio k, - (E3), > 1.
    pub heat_capacity_ratio: f64,
    /// Gas constant R, J/(kg K) (E3-E5).
    pub gas_constant_J_per_kg_K: f64,
    /// Effective area fraction A_eff / A_bore over throttle %, values in [0, 1] (E2).
    pub throttle_area_fraction: Table1D,
}

/// Heywood friction correlation (`friction` block, E8):
/// FMEP (bar) = c0 + c1 (N/1000) + c2 (N/1000)^2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionParams {
    /// c0, bar.
    pub fmep_c0_bar: f64,
    /// c1, bar per 1000 rpm.
    pub fmep_c1_bar_per_krpm: f64,
    /// c2, bar per (1000 rpm)^2.
    pub fmep_c2_bar_per_krpm2: f64,
}

/// Quasi-static boost of the turbo engine (`boost` block, E1; stock file only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoostParams {
    /// PR(N rpm, throttle %) = p_up / p_amb, - (>= 1 in the reference).
    pub pressure_ratio: Table2D,
    /// Charge-air temperature rise per unit of (PR - 1), K.
    pub charge_air_temp_rise_K_per_unit_pr: f64,
}

/// NOx emission-index coefficients, g/kg fuel (information: they generated the maps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoxIndex {
    /// Base index, g/kg.
    pub base: f64,
    /// Coefficient of load^1.5, g/kg.
    pub load_1p5: f64,
}

/// CO emission-index coefficients, g/kg fuel (information).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoIndex {
    /// Base index, g/kg.
    pub base: f64,
    /// Rise from 85 % to 100 % load, g/kg.
    pub above_85pct_load: f64,
}

/// HC emission-index coefficients, g/kg fuel (information).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HcIndex {
    /// Base index, g/kg.
    pub base: f64,
    /// Coefficient of (1 - load)^2, g/kg.
    pub unload_sq: f64,
}

/// The emission-index model that generated the NOx/CO/HC maps (information, not used).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissionIndexModel {
    /// NOx coefficients.
    pub nox: NoxIndex,
    /// CO coefficients.
    pub co: CoIndex,
    /// HC coefficients.
    pub hc: HcIndex,
}

/// Engine-out emission maps over (speed rpm, brake torque Nm), g/s (E11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissionParams {
    /// CO2, g/s.
    pub co2: Table2D,
    /// NOx, g/s.
    pub nox: Table2D,
    /// CO, g/s.
    pub co: Table2D,
    /// HC, g/s.
    pub hc: Table2D,
    /// Coefficients of the generating model (information).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emission_index_model_g_per_kg_fuel: Option<EmissionIndexModel>,
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

/// Map-only mode (an extension of the same kind, for measured maps without an air path such
/// as the ADVISOR engines).
///
/// With this block present the air-path fields (`intake`, `volumetric_efficiency`,
/// `indicated_efficiency`, `brake_torque`, `boost`) are not needed (and ignored when given), and:
/// - the load fraction `x` (0..1) follows the throttle through a first-order lag with time
///   constant `torque_time_constant_s` (0: `x` of step k+1 = throttle of step k / 100, the same
///   one-step delay as the manifold state of the mean-value model);
/// - fuelled brake torque `T_b = -T_f(N) + x (wot_torque(N) + T_f(N))` (motoring to WOT, as the
///   pedal map H3 of the SPEC), unfuelled `-T_f(N)`, `T_f` from the formula E8;
/// - fuel from `fuel_rate(N, min(T_b, wot_torque(N)))` (the map user's clip of SPEC 3.6);
/// - `manifold_pressure` = ambient pressure (no air path), `air_mass_flow` = the fuel the load
///   takes times AFR;
/// - emissions from the `emissions` maps when given, else CO2 from the carbon balance of the
///   fuel (`44.01/12.011 w_C m_fuel`) and CO/HC/NOx 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MapOnlyParams {
    /// Time constant of the torque response to the throttle, s (>= 0, default 0).
    #[serde(default)]
    pub torque_time_constant_s: f64,
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

fn one() -> f64 {
    1.0
}

/// Model extensions (`ext`, all neutral by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineExt {
    /// Multiplies the fuel rate, fuel used, fuel power and the emission rates, - (default 1).
    #[serde(default = "one")]
    pub fuel_scale: f64,
    /// Multiplies the manifold volume V_man of (E5), - (default 1).
    #[serde(default = "one")]
    pub manifold_volume_scale: f64,
}

impl Default for EngineExt {
    fn default() -> Self {
        EngineExt {
            fuel_scale: 1.0,
            manifold_volume_scale: 1.0,
        }
    }
}

fn is_default_ext(e: &EngineExt) -> bool {
    *e == EngineExt::default()
}

/// Parameters of `engine.mean_value`: one reference engine file (SPEC 3.6), both the LEA and the
/// stock (turbo, with `boost`) layouts, plus `ext` and the optional `map_only` block.
///
/// The air-path fields are `Option` only so that a `map_only` parameter set may leave them out;
/// without `map_only` [`validate`](EngineParams::validate) requires them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Fuel properties.
    pub fuel: FuelParams,
    /// Displacement V_d, m3 (E4, E8).
    pub displacement_m3: f64,
    /// Number of cylinders (E6).
    pub cylinders: u32,
    /// Bore, m (information).
    pub bore_m: f64,
    /// Stroke, m (information).
    pub stroke_m: f64,
    /// Compression ratio, - (information).
    pub compression_ratio: f64,
    /// Crank + flywheel inertia, kg m2 (part of the driveline's shaft inertia; not used here).
    pub crank_inertia_kg_m2: f64,
    /// Intake air path (required unless `map_only`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intake: Option<IntakeParams>,
    /// VE(N rpm, MAP kPa), - (E4; required unless `map_only`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volumetric_efficiency: Option<Table2D>,
    /// eta_i(N rpm, m_cyl mg), - (information: generated `brake_torque`; required unless
    /// `map_only`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub indicated_efficiency: Option<Table2D>,
    /// Heywood friction coefficients (E8).
    pub friction: FrictionParams,
    /// T_f(N) at the axis points, Nm (information: the model uses the formula).
    pub friction_torque: Table1D,
    /// Map (a): T_b(N rpm, air g/s), Nm (E7; required unless `map_only`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brake_torque: Option<Table2D>,
    /// Quasi-static boost (E1), turbo engine only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boost: Option<BoostParams>,
    /// Map (c): steady WOT brake torque over N rpm, Nm.
    pub wot_torque: Table1D,
    /// Map (d): -T_f(N), Nm (information).
    pub motoring_torque: Table1D,
    /// Map (b): fuel rate (N rpm, T_b Nm), g/s (E10).
    pub fuel_rate: Table2D,
    /// Emission maps (E11; required unless `map_only`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emissions: Option<EmissionParams>,
    /// ECM open-loop throttle (N rpm, T Nm), % (read by `soft_ecus.ecm`; checked here as a table).
    pub throttle_for_torque: Table2D,
    /// The ECM block (read and validated by `soft_ecus.ecm`; must be an object).
    pub ecm: serde_json::Value,
    /// Map-only mode (see [`MapOnlyParams`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_only: Option<MapOnlyParams>,
    /// Model extensions (`ext`), neutral by default.
    #[serde(default, skip_serializing_if = "is_default_ext")]
    pub ext: EngineExt,
}

fn missing(path: &str) -> ParamError {
    ParamError::new(path, "missing field (required unless `map_only` is given)")
}

fn check_table_range(
    path: &str,
    values: &[f64],
    lo: f64,
    hi: f64,
    lo_open: bool,
) -> Result<(), ParamError> {
    for (i, &v) in values.iter().enumerate() {
        let ok = if lo_open {
            v > lo && v <= hi
        } else {
            v >= lo && v <= hi
        };
        if !ok {
            let l = if lo_open { "(" } else { "[" };
            return Err(ParamError::new(
                path,
                format!("value {v} at flat index {i} is outside {l}{lo}, {hi}]"),
            ));
        }
    }
    Ok(())
}

impl EngineParams {
    /// Deserializes (naming the failing JSON path) and validates.
    pub fn from_value(v: &serde_json::Value) -> Result<Self, ParamError> {
        let p: EngineParams = plant_core::params::from_value(v)?;
        p.validate()?;
        Ok(p)
    }

    /// Range checks (tables check their axes when deserialized). Errors name the JSON path.
    pub fn validate(&self) -> Result<(), ParamError> {
        let f = &self.fuel;
        check_positive("fuel.stoichiometric_afr", f.stoichiometric_afr)?;
        check_positive(
            "fuel.lower_heating_value_J_per_kg",
            f.lower_heating_value_J_per_kg,
        )?;
        check_positive("fuel.density_kg_per_m3", f.density_kg_per_m3)?;
        check_efficiency("fuel.carbon_mass_fraction", f.carbon_mass_fraction)?;
        check_positive("displacement_m3", self.displacement_m3)?;
        if self.cylinders == 0 {
            return Err(ParamError::new("cylinders", "must be at least 1, found 0"));
        }
        check_positive("bore_m", self.bore_m)?;
        check_positive("stroke_m", self.stroke_m)?;
        check_positive("compression_ratio", self.compression_ratio)?;
        check_non_negative("crank_inertia_kg_m2", self.crank_inertia_kg_m2)?;
        crate::friction::validate(&self.friction)?;
        check_table_range(
            "fuel_rate",
            self.fuel_rate.values(),
            0.0,
            f64::INFINITY,
            false,
        )?;
        check_table_range(
            "throttle_for_torque",
            self.throttle_for_torque.values(),
            0.0,
            100.0,
            false,
        )?;
        if !self.ecm.is_object() {
            return Err(ParamError::new("ecm", "must be an object"));
        }
        check_positive("ext.fuel_scale", self.ext.fuel_scale)?;
        check_positive("ext.manifold_volume_scale", self.ext.manifold_volume_scale)?;
        if let Some(e) = &self.emissions {
            for (name, t) in [
                ("co2", &e.co2),
                ("nox", &e.nox),
                ("co", &e.co),
                ("hc", &e.hc),
            ] {
                check_table_range(
                    &format!("emissions.{name}"),
                    t.values(),
                    0.0,
                    f64::INFINITY,
                    false,
                )?;
            }
        }
        if let Some(m) = &self.map_only {
            check_non_negative("map_only.torque_time_constant_s", m.torque_time_constant_s)?;
            return Ok(());
        }
        let i = self.intake.as_ref().ok_or_else(|| missing("intake"))?;
        check_positive("intake.manifold_volume_m3", i.manifold_volume_m3)?;
        check_positive("intake.throttle_bore_m", i.throttle_bore_m)?;
        check_efficiency(
            "intake.throttle_discharge_coefficient",
            i.throttle_discharge_coefficient,
        )?;
        check_finite("intake.heat_capacity_ratio", i.heat_capacity_ratio)?;
        if i.heat_capacity_ratio <= 1.0 {
            return Err(ParamError::new(
                "intake.heat_capacity_ratio",
                format!("must be larger than 1, found {}", i.heat_capacity_ratio),
            ));
        }
        check_positive("intake.gas_constant_J_per_kg_K", i.gas_constant_J_per_kg_K)?;
        check_table_range(
            "intake.throttle_area_fraction",
            i.throttle_area_fraction.y(),
            0.0,
            1.0,
            false,
        )?;
        let ve = self
            .volumetric_efficiency
            .as_ref()
            .ok_or_else(|| missing("volumetric_efficiency"))?;
        // VE above 1 is physical for tuned intakes; 1.5 catches unit mistakes (% instead of -).
        check_table_range("volumetric_efficiency", ve.values(), 0.0, 1.5, true)?;
        let eta = self
            .indicated_efficiency
            .as_ref()
            .ok_or_else(|| missing("indicated_efficiency"))?;
        check_table_range("indicated_efficiency", eta.values(), 0.0, 1.0, true)?;
        self.brake_torque
            .as_ref()
            .ok_or_else(|| missing("brake_torque"))?;
        if self.emissions.is_none() {
            return Err(missing("emissions"));
        }
        if let Some(b) = &self.boost {
            check_table_range(
                "boost.pressure_ratio",
                b.pressure_ratio.values(),
                0.0,
                10.0,
                true,
            )?;
            check_non_negative(
                "boost.charge_air_temp_rise_K_per_unit_pr",
                b.charge_air_temp_rise_K_per_unit_pr,
            )?;
        }
        Ok(())
    }
}
