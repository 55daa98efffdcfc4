//! `drivetrain.transmission`: the 8-speed gearbox (SPEC D1-D3).
//!
//! ```text
//! w_t    = w_out * i_g(gear)                                   (D1)
//! T_spin = a + b w_t  for w_t > 0, 0 for w_t = 0               (D2)
//! T_n    = T_t - T_spin
//! T_out  = i_g T_n eta_g  if T_n >= 0,  i_g T_n / eta_g  if T_n < 0   (D3)
//! ```
//!
//! Gear input: an `Index`, rounded to the nearest integer and clamped to 8 at the top.
//! Gear 0 (or below, or NaN) is **neutral** (the SPEC has no neutral in drive; neutral is for
//! benches such as a coast-down): the input is disconnected from the output, so the output
//! torque, the input speed, the `ratio` output, the reflected inertia and the loss are all 0.
//! A `ratio` of 0 tells `drivetrain.torque_converter` that its turbine runs free (no converter
//! torque, clutch treated as open).

use plant_core::ParamError;

use crate::driveline::DrivelineParams;

pub mod component;

/// Number of forward gears.
pub const NUM_GEARS: usize = 8;

pub use component::{input, output};

/// The 8-speed transmission of `driveline.json` (D1-D3), stateless.
#[derive(Debug, Clone, PartialEq)]
pub struct Transmission {
    ratios: [f64; NUM_GEARS],
    efficiency: [f64; NUM_GEARS],
    spin_a: f64,
    spin_b: f64,
    input_inertia: f64,
}

/// One evaluation of the transmission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransmissionOutput {
    /// Input speed, rad/s.
    pub input_speed: f64,
    /// Output torque, Nm.
    pub output_torque: f64,
    /// Spin loss torque at the input, Nm (>= 0).
    pub spin_torque: f64,
    /// Loss power, W (>= 0).
    pub loss_power: f64,
}

impl Transmission {
    /// The registered component kind of the transmission.
    pub const KIND: &'static str = "drivetrain.transmission";

    /// A transmission from validated driveline parameters (`ext` spin losses added to a, b).
    pub fn new(p: &DrivelineParams) -> Result<Self, ParamError> {
        p.validate()?;
        let mut ratios = [0.0; NUM_GEARS];
        ratios.copy_from_slice(&p.gear_ratios);
        let mut efficiency = [0.0; NUM_GEARS];
        efficiency.copy_from_slice(&p.gear_efficiency);
        Ok(Transmission {
            ratios,
            efficiency,
            spin_a: p.spin_loss_a_nm + p.ext.spin_loss_a_nm,
            spin_b: p.spin_loss_b_nm_s_per_rad + p.ext.spin_loss_b_nm_s_per_rad,
            input_inertia: p.transmission_input_inertia_kg_m2,
        })
    }

    /// Gear number from an `Index` bus value: rounded, 0 (neutral) for values below 0.5 or NaN,
    /// clamped to 8.
    #[inline]
    pub fn gear_index(gear: f64) -> usize {
        let g = gear.round();
        if g >= NUM_GEARS as f64 {
            NUM_GEARS
        } else if g >= 1.0 {
            g as usize
        } else {
            0
        }
    }

    /// Ratio i_g of gear 1..8 (clamped into 1..8; see [`Transmission::ratio_output`] for
    /// neutral), -.
    #[inline]
    pub fn ratio(&self, gear: usize) -> f64 {
        self.ratios[gear.clamp(1, NUM_GEARS) - 1]
    }

    /// The `ratio` output: i_g of gear 1..8, 0 in neutral (gear 0), -.
    #[inline]
    pub fn ratio_output(&self, gear: usize) -> f64 {
        if gear == 0 {
            0.0
        } else {
            self.ratio(gear)
        }
    }

    /// Mesh efficiency eta_g of gear 1..8 (neutral: that of gear 1), -.
    #[inline]
    pub fn efficiency(&self, gear: usize) -> f64 {
        self.efficiency[gear.clamp(1, NUM_GEARS) - 1]
    }

    /// Spin loss torque at the input (D2) at input speed `w_t` rad/s, Nm: `a + b w_t` for
    /// `w_t > 0`, 0 otherwise.
    #[inline]
    pub fn spin_loss(&self, w_t: f64) -> f64 {
        if w_t > 0.0 {
            self.spin_a + self.spin_b * w_t
        } else {
            0.0
        }
    }

    /// Reflected inertia at the output, kg m2: `(J_trans_in + input_inertia) i_g^2`, 0 in
    /// neutral.
    #[inline]
    pub fn reflected_inertia(&self, gear: usize, input_inertia: f64) -> f64 {
        if gear == 0 {
            0.0
        } else {
            let i = self.ratio(gear);
            (self.input_inertia + input_inertia) * i * i
        }
    }

    /// D1-D3 for gear `gear` (0..8), input torque `t_in` Nm and output speed `w_out` rad/s.
    /// Neutral (gear 0) gives all zeros.
    #[inline]
    pub fn evaluate(&self, gear: usize, t_in: f64, w_out: f64) -> TransmissionOutput {
        if gear == 0 {
            return TransmissionOutput {
                input_speed: 0.0,
                output_torque: 0.0,
                spin_torque: 0.0,
                loss_power: 0.0,
            };
        }
        let i_g = self.ratio(gear);
        let w_t = w_out * i_g;
        let spin = self.spin_loss(w_t);
        let t_n = t_in - spin;
        let eta = self.efficiency(gear);
        let t_out = if t_n >= 0.0 {
            i_g * t_n * eta
        } else {
            i_g * t_n / eta
        };
        TransmissionOutput {
            input_speed: w_t,
            output_torque: t_out,
            spin_torque: spin,
            loss_power: t_in * w_t - t_out * w_out,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trans() -> Transmission {
        let v: serde_json::Value =
            serde_json::from_str(include_str!("../../data/reference/wsu_p2/driveline.json"))
                .expect("json");
        Transmission::new(&DrivelineParams::from_json(&v).expect("params")).expect("trans")
    }

    #[test]
    fn gear_index_rounds_and_clamps() {
        assert_eq!(Transmission::gear_index(3.4), 3);
        assert_eq!(Transmission::gear_index(2.6), 3);
        assert_eq!(Transmission::gear_index(0.2), 0);
        assert_eq!(Transmission::gear_index(-4.0), 0);
        assert_eq!(Transmission::gear_index(f64::NAN), 0);
        assert_eq!(Transmission::gear_index(11.0), 8);
    }

    #[test]
    fn d1_to_d3_by_hand() {
        let t = trans();
        // 3rd gear, 100 Nm in, w_out 50 rad/s: w_t = 103.5, spin = 2 + 1.035 = 3.035 Nm.
        let r = t.evaluate(3, 100.0, 50.0);
        assert!((r.input_speed - 103.5).abs() < 1e-12);
        let t_out = 2.07 * (100.0 - 3.035) * 0.966;
        assert!((r.output_torque - t_out).abs() < 1e-9);
        assert!((r.loss_power - (100.0 * 103.5 - t_out * 50.0)).abs() < 1e-9);
        // Power flowing back: -100 Nm, divided by eta.
        let r = t.evaluate(3, -100.0, 50.0);
        assert!((r.output_torque - 2.07 * (-103.035) / 0.966).abs() < 1e-9);
        assert!(r.loss_power > 0.0);
        // At rest no spin loss.
        let r = t.evaluate(8, 10.0, 0.0);
        assert_eq!(r.spin_torque, 0.0);
        assert!((r.output_torque - 0.66 * 10.0 * 0.975).abs() < 1e-12);
        // Neutral.
        let r = t.evaluate(0, 50.0, 20.0);
        assert_eq!(
            (r.output_torque, r.input_speed, r.loss_power),
            (0.0, 0.0, 0.0)
        );
        assert_eq!(t.ratio_output(0), 0.0);
        assert_eq!(t.reflected_inertia(0, 0.25), 0.0);
        assert!((t.reflected_inertia(2, 0.25) - 0.3 * 3.04 * 3.04).abs() < 1e-12);
    }
}
