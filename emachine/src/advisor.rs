//! ADVISOR e-machine maps (CSV, `data/measured/component_maps_advisor`) as parameters of
//! `emachine.map`.
//!
//! Input format: `#` comment lines, then a CSV header and rows.
//!
//! - Efficiency: long-format grid `speed_rpm,torque_Nm,efficiency` (every speed x torque
//!   pair exactly once, any order). The values are taken as they are: a map that holds zeros
//!   (ADVISOR fill values at 0 rpm / 0 Nm) is reproduced, not repaired; only the efficiency
//!   floor of (M3) acts.
//! - Limits: `speed_rpm,<motoring>[,<generating>]`. With two torque columns the first is the
//!   motoring limit (>= 0) and the second the generating limit (<= 0; a column whose name
//!   contains `gen` is taken as generating whatever its position). With one column the
//!   generating limit is its mirror image (ADVISOR's symmetric assumption). The file gives one
//!   set of curves, so the continuous curves equal the peak curves (the thermal derating then
//!   has no effect on the limits).
//!
//! Defaults ([`AdvisorOptions::default`]), none of them from the ADVISOR CSVs:
//! - inverter efficiency 1.0: both shipped maps (Honda: motor + controller; Prius: motor x
//!   0.95 inverter factor) already include the inverter;
//! - inverter / MCU levels of the reference `mcu.json` (250..400 V, 8200 rpm, 150 degC), with
//!   the over-speed level raised to 1.025 x `max_speed_rpm` when that is higher;
//! - `max_speed_rpm` = last speed of the limits file;
//! - `curve_reference_dc_voltage_V` = the inverter's `dc_voltage_min_V` (250 V), so the curves
//!   hold unchanged over the whole operating voltage range (no field-weakening information in
//!   the files);
//! - thermal block of the reference machine (C_w 6000 J/K, R_w 0.038 K/W, coolant 65 degC,
//!   derating 130..145 degC): placeholders, not data of these machines;
//! - rotor inertia 0 kg m2 (not in the CSVs), efficiency floor 0.01 (SPEC M3).

use plant_core::{ParamError, Table1D, Table2D};

use crate::{
    EMachine, EMachineExt, EMachineParams, InverterParams, MachineParams, ThermalParams,
    RPM_PER_RAD_S, TORQUE_COMMAND_SATURATION,
};

/// Options of [`params_from_maps`]; see the module documentation for the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct AdvisorOptions {
    /// Description written into the machine file.
    pub description: String,
    /// The inverter file written next to the machine (`inverter_efficiency` 1.0 by default).
    pub inverter: InverterParams,
    /// Thermal block (reference machine's by default).
    pub thermal: ThermalParams,
    /// Rotor inertia, kg m2.
    pub rotor_inertia_kg_m2: f64,
    /// Efficiency floor of (M3).
    pub efficiency_floor: f64,
    /// Maximum speed, rpm (`None`: last speed of the limits file).
    pub max_speed_rpm: Option<f64>,
    /// Curve reference voltage, V (`None`: `inverter.dc_voltage_min_V`).
    pub curve_reference_dc_voltage_V: Option<f64>,
}

impl Default for AdvisorOptions {
    fn default() -> Self {
        AdvisorOptions {
            description: "ADVISOR map (converted by plant_emachine::advisor)".into(),
            inverter: InverterParams {
                description: Some(
                    "Reference MCU levels; inverter_efficiency 1.0 because the map includes the inverter.".into(),
                ),
                inverter_efficiency: 1.0,
                dc_voltage_min_V: 250.0,
                dc_voltage_max_V: 400.0,
                torque_command_saturation: TORQUE_COMMAND_SATURATION.into(),
                over_voltage_warning_V: 380.0,
                over_voltage_severe_warning_V: 390.0,
                over_voltage_fault_V: 400.0,
                over_speed_fault_rpm: 8200.0,
                over_temperature_fault_degC: 150.0,
                dc_link_capacitance_F: 0.001,
            },
            thermal: ThermalParams {
                heat_capacity_J_per_K: 6000.0,
                thermal_resistance_K_per_W: 0.038,
                coolant_temp_degC: 65.0,
                derate_start_degC: 130.0,
                derate_end_degC: 145.0,
            },
            rotor_inertia_kg_m2: 0.0,
            efficiency_floor: 0.01,
            max_speed_rpm: None,
            curve_reference_dc_voltage_V: None,
        }
    }
}

/// Rows of a CSV text without comment and blank lines: (1-based line number, fields).
fn csv_rows<'a>(text: &'a str) -> impl Iterator<Item = (usize, Vec<&'a str>)> + 'a {
    text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            None
        } else {
            Some((i + 1, l.split(',').map(str::trim).collect()))
        }
    })
}

fn parse_num(file: &str, line: usize, field: &str) -> Result<f64, ParamError> {
    let v: f64 = field.parse().map_err(|_| {
        ParamError::new(
            format!("{file}:{line}"),
            format!("not a number: \"{field}\""),
        )
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ParamError::new(
            format!("{file}:{line}"),
            format!("not a finite number: \"{field}\""),
        ))
    }
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Parses a long-format efficiency grid `speed_rpm,torque_Nm,efficiency` into a 2-D table
/// (speed (rpm) x torque (Nm) -> -). Errors name `efficiency_csv:<line>`.
pub fn efficiency_table(csv: &str) -> Result<Table2D, ParamError> {
    const F: &str = "efficiency_csv";
    let mut rows = csv_rows(csv);
    let (hl, header) = rows
        .next()
        .ok_or_else(|| ParamError::new(F, "no header line"))?;
    if header.len() != 3 {
        return Err(ParamError::new(
            format!("{F}:{hl}"),
            format!("expected the 3 columns speed_rpm,torque_Nm,efficiency, found {header:?}"),
        ));
    }
    let mut pts = Vec::new();
    for (line, f) in rows {
        if f.len() != 3 {
            return Err(ParamError::new(
                format!("{F}:{line}"),
                format!("expected 3 fields, found {}", f.len()),
            ));
        }
        pts.push((
            line,
            parse_num(F, line, f[0])?,
            parse_num(F, line, f[1])?,
            parse_num(F, line, f[2])?,
        ));
    }
    let speeds = sorted_unique(pts.iter().map(|p| p.1).collect());
    let torques = sorted_unique(pts.iter().map(|p| p.2).collect());
    let mut z = vec![vec![f64::NAN; torques.len()]; speeds.len()];
    for &(line, s, t, e) in &pts {
        let i = speeds.partition_point(|&v| v < s);
        let j = torques.partition_point(|&v| v < t);
        if !z[i][j].is_nan() {
            return Err(ParamError::new(
                format!("{F}:{line}"),
                format!("duplicate grid point {s} rpm, {t} Nm"),
            ));
        }
        z[i][j] = e;
    }
    for (i, row) in z.iter().enumerate() {
        if let Some(j) = row.iter().position(|v| v.is_nan()) {
            return Err(ParamError::new(
                F,
                format!(
                    "incomplete grid: no value at {} rpm, {} Nm",
                    speeds[i], torques[j]
                ),
            ));
        }
    }
    Table2D::with_names(["speed", "torque"], ["rpm", "Nm"], "-", speeds, torques, z)
        .map_err(|e| ParamError::new(F, e.to_string()))
}

/// Parses a limits file into (motoring, generating) curves (speed (rpm) -> Nm).
pub fn limit_curves(csv: &str) -> Result<(Table1D, Table1D), ParamError> {
    const F: &str = "limits_csv";
    let mut rows = csv_rows(csv);
    let (hl, header) = rows
        .next()
        .ok_or_else(|| ParamError::new(F, "no header line"))?;
    if header.len() != 2 && header.len() != 3 {
        return Err(ParamError::new(
            format!("{F}:{hl}"),
            format!("expected speed_rpm and one or two torque columns, found {header:?}"),
        ));
    }
    let gen_col = if header.len() == 3 {
        Some(if header[1].to_ascii_lowercase().contains("gen") {
            1
        } else {
            2
        })
    } else {
        None
    };
    let mot_col = match gen_col {
        Some(1) => 2,
        _ => 1,
    };
    let (mut n, mut tm, mut tg) = (Vec::new(), Vec::new(), Vec::new());
    for (line, f) in rows {
        if f.len() != header.len() {
            return Err(ParamError::new(
                format!("{F}:{line}"),
                format!("expected {} fields, found {}", header.len(), f.len()),
            ));
        }
        n.push(parse_num(F, line, f[0])?);
        let m = parse_num(F, line, f[mot_col])?;
        tm.push(m);
        tg.push(match gen_col {
            Some(c) => parse_num(F, line, f[c])?,
            None => -m,
        });
    }
    let mk = |y: Vec<f64>| {
        Table1D::with_names("speed", "rpm", "Nm", n.clone(), y)
            .map_err(|e| ParamError::new(F, e.to_string()))
    };
    Ok((mk(tm)?, mk(tg)?))
}

/// Builds a complete, validated `emachine.map` parameter object
/// `{"machine": {...}, "inverter": {...}}` from an ADVISOR efficiency grid and a limits file
/// (formats and defaults in the module documentation). The information fields are derived from
/// the motoring curve: `peak_torque_Nm` its maximum, `peak_power_W` the largest `T w` on it,
/// `base_speed_rpm = peak_power / peak_torque`.
pub fn params_from_maps(
    efficiency_csv: &str,
    limits_csv: &str,
    options: &AdvisorOptions,
) -> Result<serde_json::Value, ParamError> {
    let efficiency = efficiency_table(efficiency_csv)?;
    let (mot, gen) = limit_curves(limits_csv)?;
    let peak_torque = mot.max();
    let peak_power = mot
        .x()
        .iter()
        .zip(mot.y())
        .map(|(n, t)| n / RPM_PER_RAD_S * t)
        .fold(0.0, f64::max);
    let base_speed_rpm = if peak_torque > 0.0 {
        peak_power / peak_torque * RPM_PER_RAD_S
    } else {
        0.0
    };
    let max_speed_rpm = options
        .max_speed_rpm
        .unwrap_or_else(|| *mot.x().last().unwrap_or(&0.0));
    let mut inverter = options.inverter.clone();
    inverter.over_speed_fault_rpm = inverter.over_speed_fault_rpm.max(1.025 * max_speed_rpm);
    let machine = MachineParams {
        description: Some(options.description.clone()),
        max_speed_rpm,
        rotor_inertia_kg_m2: options.rotor_inertia_kg_m2,
        peak_torque_Nm: peak_torque,
        peak_power_W: peak_power,
        base_speed_rpm,
        peak_torque_motoring: mot.clone(),
        peak_torque_generating: gen.clone(),
        continuous_torque_motoring: mot,
        continuous_torque_generating: gen,
        efficiency,
        efficiency_floor: options.efficiency_floor,
        curve_reference_dc_voltage_V: options
            .curve_reference_dc_voltage_V
            .unwrap_or(inverter.dc_voltage_min_V),
        thermal: options.thermal.clone(),
        loss_model: None,
    };
    let params = EMachineParams {
        machine,
        inverter,
        ext: EMachineExt::default(),
    };
    EMachine::new(params.clone())?;
    let mut v = serde_json::to_value(&params).map_err(|e| ParamError::new("", e.to_string()))?;
    if let Some(o) = v.as_object_mut() {
        o.remove("ext");
    }
    Ok(v)
}
