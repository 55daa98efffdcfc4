//! `driveline.json`: the 8L45 transmission, final drive and shaft inertias (SPEC 3.3).

use plant_core::params::{check_efficiency, check_finite, check_non_negative, check_positive};
use plant_core::ParamError;
use serde::{Deserialize, Serialize};

use crate::transmission::NUM_GEARS;

/// Split of the shaft inertia (information; the generator asserts the sum).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaftInertiaBreakdown {
    /// Engine crank and flywheel share, kg m2.
    pub engine: f64,
    /// E-machine rotor share, kg m2.
    pub rotor: f64,
}

/// The `driveline.spin_loss` extension: added to the spin-loss coefficients of (D2).
/// Neutral (0, 0) by default. Only `drivetrain.transmission` uses it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivelineExt {
    /// Added to the constant spin loss `a`, Nm.
    #[serde(default, rename = "spin_loss_a_Nm")]
    pub spin_loss_a_nm: f64,
    /// Added to the speed term `b`, Nm s/rad.
    #[serde(default, rename = "spin_loss_b_Nm_s_per_rad")]
    pub spin_loss_b_nm_s_per_rad: f64,
}

impl DrivelineExt {
    /// True when every field has its neutral value (the model without extensions).
    pub fn is_neutral(&self) -> bool {
        *self == DrivelineExt::default()
    }
}

/// `driveline.json` (SPEC 3.3), keys as in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivelineParams {
    /// Human text (not used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// `i_g` for gears 1..8 (D1, D3, C7), -.
    pub gear_ratios: Vec<f64>,
    /// Reverse ratio (not used by forward simulations), -.
    pub reverse_ratio: f64,
    /// `i_fd` (D1, D4, C7), -.
    pub final_drive_ratio: f64,
    /// Mesh efficiency `eta_g` per gear 1..8 (D3), -.
    pub gear_efficiency: Vec<f64>,
    /// `eta_d` (D4), -.
    pub differential_efficiency: f64,
    /// Constant spin loss `a` at the input (D2), Nm.
    #[serde(rename = "spin_loss_a_Nm")]
    pub spin_loss_a_nm: f64,
    /// Speed term `b` of the spin loss (D2), Nm s/rad.
    #[serde(rename = "spin_loss_b_Nm_s_per_rad")]
    pub spin_loss_b_nm_s_per_rad: f64,
    /// Turbine + input shaft `J_trans_in` (C7), kg m2.
    pub transmission_input_inertia_kg_m2: f64,
    /// Engine + rotor + pump shaft `J_shaft` (T5, C7), kg m2.
    pub shaft_inertia_kg_m2: f64,
    /// Split of `J_shaft` (information).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaft_inertia_breakdown_kg_m2: Option<ShaftInertiaBreakdown>,
    /// Model extensions (neutral by default; not written when neutral).
    #[serde(default, skip_serializing_if = "DrivelineExt::is_neutral")]
    pub ext: DrivelineExt,
}

impl DrivelineParams {
    /// Parses and validates `driveline.json`; errors name the JSON path.
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ParamError> {
        let p: DrivelineParams = plant_core::params::from_value(v)?;
        p.validate()?;
        Ok(p)
    }

    /// Range checks: 8 positive gear ratios, 8 efficiencies in (0, 1], positive final drive
    /// ratio and shaft inertia, non-negative spin losses (with the extension) and inertias.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.gear_ratios.len() != NUM_GEARS {
            return Err(ParamError::new(
                "gear_ratios",
                format!(
                    "needs {NUM_GEARS} ratios (gears 1..{NUM_GEARS}), found {}",
                    self.gear_ratios.len()
                ),
            ));
        }
        for (i, &r) in self.gear_ratios.iter().enumerate() {
            check_positive(&format!("gear_ratios[{i}]"), r)?;
        }
        if self.gear_efficiency.len() != NUM_GEARS {
            return Err(ParamError::new(
                "gear_efficiency",
                format!(
                    "needs {NUM_GEARS} efficiencies (gears 1..{NUM_GEARS}), found {}",
                    self.gear_efficiency.len()
                ),
            ));
        }
        for (i, &e) in self.gear_efficiency.iter().enumerate() {
            check_efficiency(&format!("gear_efficiency[{i}]"), e)?;
        }
        check_positive("reverse_ratio", self.reverse_ratio)?;
        check_positive("final_drive_ratio", self.final_drive_ratio)?;
        check_efficiency("differential_efficiency", self.differential_efficiency)?;
        check_non_negative("spin_loss_a_Nm", self.spin_loss_a_nm)?;
        check_non_negative("spin_loss_b_Nm_s_per_rad", self.spin_loss_b_nm_s_per_rad)?;
        check_non_negative(
            "transmission_input_inertia_kg_m2",
            self.transmission_input_inertia_kg_m2,
        )?;
        check_positive("shaft_inertia_kg_m2", self.shaft_inertia_kg_m2)?;
        if let Some(b) = &self.shaft_inertia_breakdown_kg_m2 {
            check_non_negative("shaft_inertia_breakdown_kg_m2.engine", b.engine)?;
            check_non_negative("shaft_inertia_breakdown_kg_m2.rotor", b.rotor)?;
        }
        check_finite("ext.spin_loss_a_Nm", self.ext.spin_loss_a_nm)?;
        check_finite(
            "ext.spin_loss_b_Nm_s_per_rad",
            self.ext.spin_loss_b_nm_s_per_rad,
        )?;
        check_non_negative(
            "ext.spin_loss_a_Nm",
            self.spin_loss_a_nm + self.ext.spin_loss_a_nm,
        )
        .map_err(|e| {
            ParamError::new(
                e.path,
                format!("spin_loss_a_Nm + ext.spin_loss_a_Nm {}", e.message),
            )
        })?;
        check_non_negative(
            "ext.spin_loss_b_Nm_s_per_rad",
            self.spin_loss_b_nm_s_per_rad + self.ext.spin_loss_b_nm_s_per_rad,
        )
        .map_err(|e| {
            ParamError::new(
                e.path,
                format!(
                    "spin_loss_b_Nm_s_per_rad + ext.spin_loss_b_Nm_s_per_rad {}",
                    e.message
                ),
            )
        })?;
        Ok(())
    }
}
