//! Parameter schemas of `ess.json` (pack) and `accessories.json` (HV accessory load), with
//! validation that names the JSON path of the offending field.
//!
//! Keys keep the units of the files (`cell_capacity_Ah`, `mass_kg`, `initial_temp_degC`); the
//! models convert at their boundary (degC -> K, Ah -> C).

use plant_core::params::{
    check_efficiency, check_finite, check_non_negative, check_positive, check_range,
};
use plant_core::{ParamError, Table1D, Table2D};
use serde::{Deserialize, Serialize};

/// Which equivalent circuit the pack uses (SPEC 3.9: chosen by the run's configuration, not by
/// the presence of `dual_polarization`), and which one identification writes. JSON `"rc1"` /
/// `"rc2"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ModelKind {
    /// Thevenin 1-RC, equations B2-B3 (the reference). JSON `"rc1"`.
    #[default]
    #[serde(rename = "rc1")]
    Rc1,
    /// Dual polarisation 2-RC, equation B6 (tables of `dual_polarization`). JSON `"rc2"`.
    #[serde(rename = "rc2")]
    Rc2,
}

impl ModelKind {
    /// Number of RC branches of the circuit (1 or 2).
    pub fn branches(self) -> usize {
        match self {
            ModelKind::Rc1 => 1,
            ModelKind::Rc2 => 2,
        }
    }

    /// The JSON name of the model (`"rc1"`, `"rc2"`): the `model` key of `ess.json`.
    pub fn key(self) -> &'static str {
        match self {
            ModelKind::Rc1 => "rc1",
            ModelKind::Rc2 => "rc2",
        }
    }
}

/// `ess.json` `dual_polarization`: the two-branch tables of the 2-RC model (B6), each over
/// (SOC %, cell temperature degC).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DualPolarizationParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Fast-branch resistance R1, ohm (per cell).
    pub r1: Table2D,
    /// Fast-branch capacitance C1, F (per cell).
    pub c1: Table2D,
    /// Slow-branch resistance R2, ohm (per cell).
    pub r2: Table2D,
    /// Slow-branch capacitance C2, F (per cell).
    pub c2: Table2D,
}

/// `ess.json` `slow_polarization`: one more RC branch beside those of `model`, for the
/// polarisation that builds over minutes (solid-state diffusion), over (SOC %, cell
/// temperature degC).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlowPolarizationParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Branch resistance, ohm (per cell).
    pub r: Table2D,
    /// Branch capacitance, F (per cell).
    pub c: Table2D,
}

/// `ess.json` `thermal`: lumped thermal model of B5.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalParams {
    /// Lumped thermal mass m, kg (> 0).
    pub mass_kg: f64,
    /// Specific heat cp, J/(kg K) (> 0).
    #[serde(rename = "specific_heat_J_per_kg_K")]
    pub specific_heat_j_per_kg_k: f64,
    /// Heat transfer to ambient hA, W/K (>= 0; 0 = adiabatic).
    #[serde(rename = "heat_transfer_to_ambient_W_per_K")]
    pub heat_transfer_to_ambient_w_per_k: f64,
}

/// Model extensions of `ess.thevenin` (the `ext` object). Every field is optional and neutral
/// by default; each is a real change of the equations:
///
/// - `r0_scale`: R0 -> `r0_scale * R0`;
/// - `capacity_scale`: cell capacity -> `capacity_scale * Q` (B1);
/// - `r1_scale`: R1 (and R2) -> `r1_scale * R`, with the time constants kept;
/// - `tau_scale`: every RC time constant -> `tau_scale * tau`. Together with `r1_scale`:
///   `C' = C * tau_scale / r1_scale`;
/// - `ocv_offset_low_V` / `ocv_offset_high_V`: cell OCV offset, V, linear in SOC, `low` at 0 %
///   and `high` at 100 %;
/// - `rate_polarization_per_C`: added to the `k` of `rate_polarization_per_C` (0 without
///   that table): each branch resistance -> `R asinh(x) / x`, `x = k |i| / Q` (the C-rate
///   times `k`), time constants kept;
/// - `heat_capacity_scale`: m cp -> `heat_capacity_scale * m cp` (B5);
/// - `heat_transfer_scale`: hA -> `heat_transfer_scale * hA` (B5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EssExt {
    /// Factor on R0, - (> 0).
    pub r0_scale: f64,
    /// Factor on the cell capacity, - (> 0).
    pub capacity_scale: f64,
    /// Factor on R1 and R2 (time constants kept), - (> 0).
    pub r1_scale: f64,
    /// Factor on every RC time constant, - (> 0).
    pub tau_scale: f64,
    /// Cell OCV offset at 0 % SOC, V.
    #[serde(rename = "ocv_offset_low_V")]
    pub ocv_offset_low_v: f64,
    /// Cell OCV offset at 100 % SOC, V.
    #[serde(rename = "ocv_offset_high_V")]
    pub ocv_offset_high_v: f64,
    /// Added to the rate-polarisation `k`, h (per C-rate; >= 0).
    #[serde(rename = "rate_polarization_per_C")]
    pub rate_polarization_per_c: f64,
    /// Factor on the heat capacity m cp, - (> 0).
    pub heat_capacity_scale: f64,
    /// Factor on the heat transfer hA, - (> 0).
    pub heat_transfer_scale: f64,
}

impl Default for EssExt {
    fn default() -> Self {
        EssExt {
            r0_scale: 1.0,
            capacity_scale: 1.0,
            r1_scale: 1.0,
            tau_scale: 1.0,
            ocv_offset_low_v: 0.0,
            ocv_offset_high_v: 0.0,
            rate_polarization_per_c: 0.0,
            heat_capacity_scale: 1.0,
            heat_transfer_scale: 1.0,
        }
    }
}

impl EssExt {
    /// True when every field has its neutral value (the model without extensions).
    pub fn is_neutral(&self) -> bool {
        *self == EssExt::default()
    }

    /// Checks every field (`ext.<field>` paths).
    pub fn validate(&self) -> Result<(), ParamError> {
        check_positive("ext.r0_scale", self.r0_scale)?;
        check_positive("ext.capacity_scale", self.capacity_scale)?;
        check_positive("ext.r1_scale", self.r1_scale)?;
        check_positive("ext.tau_scale", self.tau_scale)?;
        check_finite("ext.ocv_offset_low_V", self.ocv_offset_low_v)?;
        check_finite("ext.ocv_offset_high_V", self.ocv_offset_high_v)?;
        check_non_negative("ext.rate_polarization_per_C", self.rate_polarization_per_c)?;
        check_positive("ext.heat_capacity_scale", self.heat_capacity_scale)?;
        check_positive("ext.heat_transfer_scale", self.heat_transfer_scale)?;
        Ok(())
    }
}

/// `ess.json` (SPEC 3.9) plus the component options `model`, `initial_temp_degC` and `ext`.
///
/// Deserialize with [`plant_core::params::from_value`] (names the failing path), then
/// [`EssParams::validate`] (done by [`crate::Pack::new`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EssParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Ns, cells in series (>= 1), B4-B5.
    pub cells_series: u32,
    /// Np, cells in parallel (>= 1); cell current i = I / Np.
    pub cells_parallel: u32,
    /// Cell capacity, Ah (> 0), B1.
    #[serde(rename = "cell_capacity_Ah")]
    pub cell_capacity_ah: f64,
    /// k_c applied while charging (B1), in (0, 1].
    pub coulombic_efficiency: f64,
    /// Cell open-circuit voltage over SOC: axis `%`, values V (B3).
    pub ocv: Table1D,
    /// The OCV's change with cell temperature: an offset over (SOC %, cell temperature degC),
    /// V, added to `ocv` (0 at the temperature `ocv` holds; held constant beyond the
    /// temperatures of the table). Absent: the OCV does not depend on temperature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ocv_temperature_offset: Option<Table2D>,
    /// The charge available at a cell temperature, as a factor on `cell_capacity_Ah`: axis
    /// cell temperature degC, values - (> 0; held constant beyond the temperatures of the
    /// table). The cell counts its charge at `cell_capacity_Ah` (`battery_soc`); the OCV and
    /// the R/C tables read the available SOC `100 - (100 - SOC) / factor(T)`, so a cold cell
    /// reaches its empty voltage with charge left, which it gives back as it warms.
    /// Absent: the whole capacity is available at every temperature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capacity_temperature_scale: Option<Table1D>,
    /// Polarisation that grows slower than the current (charge transfer, Butler-Volmer-like):
    /// `k` over cell temperature, axis degC, values h (per C-rate, >= 0: the inverse of the
    /// C-rate `i0 / Q` at which the polarisation leaves its linear range; held beyond the
    /// temperatures of the table). Each RC branch's resistance is its table's value times
    /// `asinh(x) / x`, `x = k |i| / Q` (`Q` the cell capacity, Ah), with its time constant
    /// kept: the tables hold the small-current resistances. Absent (or 0): linear branches.
    #[serde(
        default,
        rename = "rate_polarization_per_C",
        skip_serializing_if = "Option::is_none"
    )]
    pub rate_polarization_per_c: Option<Table1D>,
    /// Series resistance R0 over (SOC %, cell temperature degC), ohm (> 0).
    pub r0: Table2D,
    /// 1-RC polarisation resistance R1 over (SOC %, degC), ohm (> 0).
    pub r1: Table2D,
    /// 1-RC polarisation capacitance C1 over (SOC %, degC), F (> 0).
    pub c1: Table2D,
    /// 2-RC tables (B6); required only with `model: "rc2"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dual_polarization: Option<DualPolarizationParams>,
    /// A slow RC branch added to those of `model` (time constants of minutes). Absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slow_polarization: Option<SlowPolarizationParams>,
    /// Lumped thermal model (B5).
    pub thermal: ThermalParams,
    /// Bottom of the usable window, % (information for HSC/BMS; not a plant limit).
    pub soc_min_pct: f64,
    /// Top of the usable window, % (information; not a plant limit).
    pub soc_max_pct: f64,
    /// SOC at t = 0, % (B7), in [0, 100].
    pub initial_soc_pct: f64,
    /// Must be `true` (B7: cell temperature at t = 0 = ambient) unless `initial_temp_degC`
    /// is given; `false` has no defined meaning (SPEC 1.1) and is rejected.
    pub initial_temp_equals_ambient: bool,
    /// HV isolation resistance, ohm (> 0), published on `insulation_resistance`.
    #[serde(rename = "insulation_resistance_ohm")]
    pub insulation_resistance_ohm: f64,
    /// Nominal cell voltage, V (> 0, information: rated energy).
    #[serde(rename = "nominal_cell_voltage_V")]
    pub nominal_cell_voltage_v: f64,
    /// Equivalent circuit: `"rc1"` (default) or `"rc2"`; anything else is rejected.
    #[serde(default)]
    pub model: ModelKind,
    /// Initial cell temperature, degC; overrides the ambient rule of B7 (benches).
    #[serde(
        default,
        rename = "initial_temp_degC",
        skip_serializing_if = "Option::is_none"
    )]
    pub initial_temp_degc: Option<f64>,
    /// Model extensions (all neutral by default; not written when neutral).
    #[serde(default, skip_serializing_if = "EssExt::is_neutral")]
    pub ext: EssExt,
}

fn check_table_positive(path: &str, t: &Table2D) -> Result<(), ParamError> {
    let m = t.min();
    if m > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            format!("{path}.values"),
            format!("must be positive everywhere, found {m}"),
        ))
    }
}

impl EssParams {
    /// Parses a JSON value (`from_value`, path-naming errors) and validates it.
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        let p: EssParams = plant_core::params::from_value(value)?;
        p.validate()?;
        Ok(p)
    }

    /// Parses a JSON string and validates it.
    pub fn from_json_str(text: &str) -> Result<Self, ParamError> {
        let v: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| ParamError::new("", format!("invalid JSON: {e}")))?;
        Self::from_json(&v)
    }

    /// The SOC, %, of a cell at rest that shows `cell_v` (V) at the cell temperature `temp_c`
    /// (degC; `None`: the temperature tables are not read): the OCV curve inverted, with the
    /// OCV's temperature offset at that SOC (a few fixed-point steps), and the available SOC
    /// turned into the SOC the cell counts (`capacity_temperature_scale`). The model
    /// extensions are not applied: they stay what a diagnosis fits.
    ///
    /// # Errors
    /// `ocv` when the OCV table is not invertible.
    pub fn rest_soc_pct(&self, cell_v: f64, temp_c: Option<f64>) -> Result<f64, ParamError> {
        let inv = self
            .ocv
            .inverse()
            .map_err(|e| ParamError::new("ocv", format!("is not invertible: {e}")))?;
        let mut soc = inv.eval(cell_v).clamp(0.0, 100.0);
        let Some(t) = temp_c else {
            return Ok(soc);
        };
        if let Some(off) = &self.ocv_temperature_offset {
            for _ in 0..5 {
                soc = inv.eval(cell_v - off.eval(soc, t)).clamp(0.0, 100.0);
            }
        }
        if let Some(f) = &self.capacity_temperature_scale {
            soc = (100.0 - (100.0 - soc) * f.eval(t)).clamp(0.0, 100.0);
        }
        Ok(soc)
    }

    /// Range checks; errors carry the JSON path (`thermal.mass_kg`, `r0.values`, ...).
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.cells_series < 1 {
            return Err(ParamError::new(
                "cells_series",
                "must be at least 1, found 0",
            ));
        }
        if self.cells_parallel < 1 {
            return Err(ParamError::new(
                "cells_parallel",
                "must be at least 1, found 0",
            ));
        }
        check_positive("cell_capacity_Ah", self.cell_capacity_ah)?;
        check_efficiency("coulombic_efficiency", self.coulombic_efficiency)?;
        if let Some(t) = &self.capacity_temperature_scale {
            check_positive("capacity_temperature_scale.values", t.min())?;
        }
        if let Some(t) = &self.rate_polarization_per_c {
            check_non_negative("rate_polarization_per_C.values", t.min())?;
        }
        check_table_positive("r0", &self.r0)?;
        check_table_positive("r1", &self.r1)?;
        check_table_positive("c1", &self.c1)?;
        match &self.dual_polarization {
            Some(dp) => {
                check_table_positive("dual_polarization.r1", &dp.r1)?;
                check_table_positive("dual_polarization.c1", &dp.c1)?;
                check_table_positive("dual_polarization.r2", &dp.r2)?;
                check_table_positive("dual_polarization.c2", &dp.c2)?;
            }
            None if self.model == ModelKind::Rc2 => {
                return Err(ParamError::new(
                    "dual_polarization",
                    "required by model \"rc2\"",
                ));
            }
            None => {}
        }
        if let Some(sp) = &self.slow_polarization {
            check_table_positive("slow_polarization.r", &sp.r)?;
            check_table_positive("slow_polarization.c", &sp.c)?;
        }
        check_positive("thermal.mass_kg", self.thermal.mass_kg)?;
        check_positive(
            "thermal.specific_heat_J_per_kg_K",
            self.thermal.specific_heat_j_per_kg_k,
        )?;
        check_non_negative(
            "thermal.heat_transfer_to_ambient_W_per_K",
            self.thermal.heat_transfer_to_ambient_w_per_k,
        )?;
        check_range("soc_min_pct", self.soc_min_pct, 0.0, 100.0)?;
        check_range("soc_max_pct", self.soc_max_pct, 0.0, 100.0)?;
        if self.soc_min_pct >= self.soc_max_pct {
            return Err(ParamError::new(
                "soc_max_pct",
                format!(
                    "must exceed soc_min_pct ({}), found {}",
                    self.soc_min_pct, self.soc_max_pct
                ),
            ));
        }
        check_range("initial_soc_pct", self.initial_soc_pct, 0.0, 100.0)?;
        match self.initial_temp_degc {
            Some(t) => {
                check_finite("initial_temp_degC", t)?;
                if t <= -273.15 {
                    return Err(ParamError::new(
                        "initial_temp_degC",
                        format!("must be above -273.15, found {t}"),
                    ));
                }
            }
            None if !self.initial_temp_equals_ambient => {
                return Err(ParamError::new(
                    "initial_temp_equals_ambient",
                    "only true is defined (B7: the cell starts at the ambient temperature); give initial_temp_degC to set another start",
                ));
            }
            None => {}
        }
        check_positive("insulation_resistance_ohm", self.insulation_resistance_ohm)?;
        check_positive("nominal_cell_voltage_V", self.nominal_cell_voltage_v)?;
        self.ext.validate()
    }
}

/// `accessories.json` (SPEC 3.11, A1) plus the `ext` object of `ess.accessory`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccessoryParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Nominal HV-side current drawn while enabled, A (>= 0, positive = drawn from the bus).
    #[serde(rename = "hv_current_A")]
    pub hv_current_a: f64,
    /// DC-DC efficiency, in (0, 1]; accepted and checked but not used (load given on the HV side).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dcdc_efficiency: Option<f64>,
    /// Model extensions of `ess.accessory` (neutral by default; not written when neutral).
    #[serde(default, skip_serializing_if = "AccessoryExt::is_neutral")]
    pub ext: AccessoryExt,
}

/// Extensions of `ess.accessory`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccessoryExt {
    /// Extra electrical load on the HV bus, W (`accessory.load`): adds `extra_power_W / V_bus`
    /// to the current while enabled and `V_bus > 1 V`. Default 0.
    #[serde(rename = "extra_power_W")]
    pub extra_power_w: f64,
}

impl AccessoryExt {
    /// True when every field has its neutral value (no extra load).
    pub fn is_neutral(&self) -> bool {
        *self == AccessoryExt::default()
    }
}

impl AccessoryParams {
    /// Range checks with JSON paths.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_non_negative("hv_current_A", self.hv_current_a)?;
        if let Some(e) = self.dcdc_efficiency {
            check_efficiency("dcdc_efficiency", e)?;
        }
        check_finite("ext.extra_power_W", self.ext.extra_power_w)?;
        Ok(())
    }
}
