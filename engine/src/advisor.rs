//! Measured ADVISOR engine maps (`data/measured/component_maps_advisor`) as parameters of
//! `engine.mean_value` in map-only mode (see [`MapOnlyParams`]).
//!
//! Input format: `#` comment lines, then a CSV header and rows.
//! - fuel map: `speed_rpm,torque_Nm,fuel_g_per_s`, a full rectangular grid, speed-major;
//! - WOT curve: `speed_rpm,max_torque_Nm`.
//!
//! What the loader builds (everything not in the maps is stated here and in
//! [`AdvisorEngineInfo`]):
//! - `fuel_rate` = the measured grid, with the points above the WOT curve *masked*: ADVISOR
//!   extrapolated them, so each is replaced by the fuel rate at WOT of its speed row (linear
//!   through the two highest measured points at or below WOT). Below the lowest measured torque
//!   the table is clamped (the fuel of the lowest measured load).
//! - `wot_torque` = the WOT file.
//! - friction: the maps carry none, so the SPEC's Heywood correlation (c0 0.97 bar, c1 0.15
//!   bar/krpm, c2 0.05 bar/krpm^2) with the given displacement; `friction_torque` and
//!   `motoring_torque` tabulate it on the WOT speed axis.
//! - `throttle_for_torque` and `ecm.pedal_to_throttle` invert the map-only torque law
//!   (throttle = load fraction between motoring and WOT), so the ECM works unchanged.
//! - `ecm` scalars from [`AdvisorEngineInfo`], the idle PI and DFCO of the reference.
//! - bore = stroke (square engine) from the displacement (information only).

use std::f64::consts::PI;

use plant_core::{ParamError, Table1D, Table2D};

use crate::params::{EngineExt, EngineParams, FrictionParams, FuelParams, MapOnlyParams};

/// What the ADVISOR maps do not hold: geometry, fuel and ECM settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AdvisorEngineInfo {
    /// Human text for `description`.
    pub description: String,
    /// Displacement, m3 (friction E8).
    pub displacement_m3: f64,
    /// Number of cylinders (air per cylinder, E6; bore from the displacement).
    pub cylinders: u32,
    /// Compression ratio (information).
    pub compression_ratio: f64,
    /// Crank inertia, kg m2 (information).
    pub crank_inertia_kg_m2: f64,
    /// Fuel properties (stoichiometric AFR, heating value, carbon fraction; E10, E11).
    pub fuel: FuelParams,
    /// ECM idle speed, rpm.
    pub idle_speed_rpm: f64,
    /// ECM rev limit, rpm.
    pub rev_limit_rpm: f64,
    /// ECM minimum fuelling speed, rpm.
    pub fuel_on_min_speed_rpm: f64,
}

impl AdvisorEngineInfo {
    /// Gasoline engine with the ADVISOR fuel (LHV 42.6 MJ/kg, density 749 kg/m3), AFR 14.7,
    /// carbon fraction 0.866; compression 10, crank inertia 0.1 kg m2; rev limit 6000 rpm;
    /// minimum fuelling speed 400 rpm.
    pub fn gasoline(
        description: &str,
        displacement_m3: f64,
        cylinders: u32,
        idle_speed_rpm: f64,
    ) -> Self {
        AdvisorEngineInfo {
            description: description.to_string(),
            displacement_m3,
            cylinders,
            compression_ratio: 10.0,
            crank_inertia_kg_m2: 0.1,
            fuel: FuelParams {
                name: "gasoline (ADVISOR)".into(),
                stoichiometric_afr: 14.7,
                lower_heating_value_J_per_kg: 42.6e6,
                density_kg_per_m3: 749.0,
                carbon_mass_fraction: 0.866,
                composition_note: None,
            },
            idle_speed_rpm,
            rev_limit_rpm: 6000.0,
            fuel_on_min_speed_rpm: 400.0,
        }
    }
}

/// Data rows of a `#`-commented CSV with the expected header; each row has `header.len()`
/// numbers.
fn csv_rows(text: &str, what: &str, header: &[&str]) -> Result<Vec<Vec<f64>>, ParamError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, h) = lines
        .next()
        .ok_or_else(|| ParamError::new(what, "no header line"))?;
    let names: Vec<&str> = h.split(',').map(str::trim).collect();
    if names != header {
        return Err(ParamError::new(
            what,
            format!("expected header {}, found {h}", header.join(",")),
        ));
    }
    let mut rows = Vec::new();
    for (i, l) in lines {
        let row: Result<Vec<f64>, _> = l.split(',').map(|c| c.trim().parse::<f64>()).collect();
        let row =
            row.map_err(|e| ParamError::new(format!("{what} line {}", i + 1), e.to_string()))?;
        if row.len() != header.len() || row.iter().any(|v| !v.is_finite()) {
            return Err(ParamError::new(
                format!("{what} line {}", i + 1),
                format!("expected {} finite numbers", header.len()),
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The WOT curve `speed_rpm,max_torque_Nm` as a table over rpm, Nm.
pub fn parse_max_torque(csv: &str) -> Result<Table1D, ParamError> {
    let rows = csv_rows(csv, "max_torque_csv", &["speed_rpm", "max_torque_Nm"])?;
    let (x, y): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| (r[0], r[1])).unzip();
    Table1D::with_names("speed", "rpm", "Nm", x, y)
        .map_err(|e| ParamError::new("max_torque_csv", e.to_string()))
}

/// The raw fuel grid `speed_rpm,torque_Nm,fuel_g_per_s` (speed-major, rectangular) as a table
/// over (rpm, Nm), g/s, without masking.
pub fn parse_fuel_map(csv: &str) -> Result<Table2D, ParamError> {
    let what = "fuel_map_csv";
    let rows = csv_rows(csv, what, &["speed_rpm", "torque_Nm", "fuel_g_per_s"])?;
    let mut speeds: Vec<f64> = Vec::new();
    for r in &rows {
        if speeds.last() != Some(&r[0]) {
            speeds.push(r[0]);
        }
    }
    if speeds.is_empty() || rows.len() % speeds.len() != 0 {
        return Err(ParamError::new(
            what,
            "not a rectangular speed x torque grid",
        ));
    }
    let nt = rows.len() / speeds.len();
    let torques: Vec<f64> = rows[..nt].iter().map(|r| r[1]).collect();
    let mut z = Vec::with_capacity(speeds.len());
    for (i, &s) in speeds.iter().enumerate() {
        let block = &rows[i * nt..(i + 1) * nt];
        for (j, r) in block.iter().enumerate() {
            if r[0] != s || (r[1] - torques[j]).abs() > 1e-9 {
                return Err(ParamError::new(
                    what,
                    format!("row {} breaks the speed x torque grid", i * nt + j + 1),
                ));
            }
        }
        z.push(block.iter().map(|r| r[2]).collect());
    }
    Table2D::with_names(
        ["speed", "brake_torque"],
        ["rpm", "Nm"],
        "g/s",
        speeds,
        torques,
        z,
    )
    .map_err(|e| ParamError::new(what, e.to_string()))
}

/// Masks the grid points above `wot(N)`: each becomes the fuel at WOT of its row, linear through
/// the two highest points at or below WOT (one point: held; none: the row's first value).
pub fn mask_above_wot(fuel: &Table2D, wot: &Table1D) -> Result<Table2D, ParamError> {
    let ts = fuel.y().to_vec();
    let mut rows = fuel.rows();
    for (i, row) in rows.iter_mut().enumerate() {
        let t_wot = wot.eval(fuel.x()[i]);
        let valid: Vec<usize> = (0..ts.len()).filter(|&j| ts[j] <= t_wot).collect();
        let at_wot = match valid.len() {
            0 => row[0],
            1 => row[valid[0]],
            n => {
                let (a, b) = (valid[n - 2], valid[n - 1]);
                row[b] + (row[b] - row[a]) / (ts[b] - ts[a]) * (t_wot - ts[b])
            }
        };
        for (j, v) in row.iter_mut().enumerate() {
            if ts[j] > t_wot {
                *v = at_wot;
            }
        }
    }
    Table2D::with_names(
        ["speed", "brake_torque"],
        ["rpm", "Nm"],
        "g/s",
        fuel.x().to_vec(),
        ts,
        rows,
    )
    .map_err(|e| ParamError::new("fuel_map_csv", e.to_string()))
}

fn table_err(path: &str) -> impl Fn(plant_core::TableError) -> ParamError + '_ {
    move |e| ParamError::new(path, e.to_string())
}

/// A valid map-only parameter set of `engine.mean_value` from an ADVISOR fuel map and WOT curve
/// (see the module text for every assumption). Serialize it with `serde_json::to_value` to get
/// the JSON form.
pub fn engine_params_from_maps(
    fuel_map_csv: &str,
    max_torque_csv: &str,
    info: &AdvisorEngineInfo,
) -> Result<EngineParams, ParamError> {
    let wot = parse_max_torque(max_torque_csv)?;
    let raw = parse_fuel_map(fuel_map_csv)?;
    let fuel_rate = mask_above_wot(&raw, &wot)?;
    let friction = FrictionParams {
        fmep_c0_bar: 0.97,
        fmep_c1_bar_per_krpm: 0.15,
        fmep_c2_bar_per_krpm2: 0.05,
    };
    let vd = info.displacement_m3;
    let friction_model = crate::friction::Friction::new(&friction, vd);
    let tf = |n: f64| friction_model.torque(n);
    let ws = wot.x().to_vec();
    let friction_torque = Table1D::with_names(
        "speed",
        "rpm",
        "Nm",
        ws.clone(),
        ws.iter().map(|&n| tf(n)).collect(),
    )
    .map_err(table_err("friction_torque"))?;
    let motoring_torque = Table1D::with_names(
        "speed",
        "rpm",
        "Nm",
        ws.clone(),
        ws.iter().map(|&n| -tf(n)).collect(),
    )
    .map_err(table_err("motoring_torque"))?;
    // throttle_for_torque on the fuel-map speeds and a torque axis from the largest motoring
    // torque to the largest WOT torque
    let speeds = fuel_rate.x().to_vec();
    let t_lo = -speeds
        .iter()
        .chain(ws.iter())
        .map(|&n| tf(n))
        .fold(0.0, f64::max)
        .ceil();
    let t_hi = wot.max().ceil();
    let nt = 25;
    let taxis: Vec<f64> = (0..nt)
        .map(|j| t_lo + (t_hi - t_lo) * j as f64 / (nt - 1) as f64)
        .collect();
    let tft_rows: Vec<Vec<f64>> = speeds
        .iter()
        .map(|&n| {
            let (f, w) = (tf(n), wot.eval(n));
            taxis
                .iter()
                .map(|&t| (100.0 * (t + f) / (w + f)).clamp(0.0, 100.0))
                .collect()
        })
        .collect();
    let throttle_for_torque = Table2D::with_names(
        ["speed", "brake_torque"],
        ["rpm", "Nm"],
        "%",
        speeds.clone(),
        taxis,
        tft_rows,
    )
    .map_err(table_err("throttle_for_torque"))?;
    let pedal = Table2D::with_names(
        ["speed", "accel_pedal"],
        ["rpm", "%"],
        "%",
        speeds.clone(),
        vec![0.0, 100.0],
        vec![vec![0.0, 100.0]; speeds.len()],
    )
    .map_err(table_err("ecm.pedal_to_throttle"))?;
    let ecm = serde_json::json!({
        "pedal_to_throttle": pedal,
        "idle_speed_rpm": info.idle_speed_rpm,
        "rev_limit_rpm": info.rev_limit_rpm,
        "rev_limit_resume_rpm": info.rev_limit_rpm - 100.0,
        "fuel_on_min_speed_rpm": info.fuel_on_min_speed_rpm,
        "idle_pi": {"kp_pct_per_rpm": 0.12, "ki_pct_per_rpm_s": 0.05, "active_accel_pedal_max_pct": 1.0,
                    "output_min_pct": 0.0, "output_max_pct": 30.0},
        "dfco": {"torque_request_max_Nm": 0.0, "min_speed_above_idle_rpm": 250.0, "resume_speed_above_idle_rpm": 150.0}
    });
    let bore = (4.0 * vd / (PI * info.cylinders.max(1) as f64)).cbrt();
    let p = EngineParams {
        description: Some(info.description.clone()),
        fuel: info.fuel.clone(),
        displacement_m3: vd,
        cylinders: info.cylinders,
        bore_m: bore,
        stroke_m: bore,
        compression_ratio: info.compression_ratio,
        crank_inertia_kg_m2: info.crank_inertia_kg_m2,
        intake: None,
        volumetric_efficiency: None,
        indicated_efficiency: None,
        friction,
        friction_torque,
        brake_torque: None,
        boost: None,
        wot_torque: wot,
        motoring_torque,
        fuel_rate,
        emissions: None,
        throttle_for_torque,
        ecm,
        map_only: Some(MapOnlyParams {
            torque_time_constant_s: 0.0,
            description: Some("ADVISOR measured maps: no air path".into()),
        }),
        ext: EngineExt::default(),
    };
    p.validate()?;
    Ok(p)
}
