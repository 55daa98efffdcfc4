//! One Thevenin cell: OCV(SOC), series resistance R0, one (B2-B3) or two (B6) RC polarisation
//! branches, coulomb counting (B1).
//!
//! Sign convention: cell current `i` in A, positive = discharge. Voltages in V, SOC in %,
//! temperature in K at the API (the tables are over degC: converted here).
//!
//! Discretisation of [`Cell::step`] (SPEC 3.9, section 2): the coefficients (OCV, R0, R_k, C_k)
//! are read once per step at the state of `t_k`; with the current held over the step each RC
//! branch is advanced exactly, `V <- V e^(-dt/tau) + R i (1 - e^(-dt/tau))`, `tau = R C`, and
//! the SOC is integrated exactly (it is linear in the held current).

use plant_core::units::ZERO_CELSIUS_K;
use plant_core::{ParamError, Table1D, Table2D};

use crate::params::ModelKind;

/// Tables of one RC polarisation branch over (SOC %, cell temperature degC).
#[derive(Debug, Clone, PartialEq)]
pub struct RcBranch {
    /// Branch resistance, ohm (> 0).
    pub r: Table2D,
    /// Branch capacitance, F (> 0).
    pub c: Table2D,
}

/// Everything a cell looks up, with the model extensions already applied.
#[derive(Debug, Clone, PartialEq)]
pub struct CellTables {
    /// OCV over SOC (%), V.
    pub ocv: Table1D,
    /// Additive OCV offset at 0 % SOC, V (linear in SOC up to `ocv_offset_high_v` at 100 %).
    pub ocv_offset_low_v: f64,
    /// Additive OCV offset at 100 % SOC, V.
    pub ocv_offset_high_v: f64,
    /// OCV offset over (SOC %, degC), V: the OCV's change with temperature.
    pub ocv_temperature_offset: Option<Table2D>,
    /// Available charge over cell temperature (degC), a factor on the capacity: the tables
    /// are read at the available SOC `100 - (100 - SOC) / factor`.
    pub capacity_temperature_scale: Option<Table1D>,
    /// Rate-polarisation `k` over cell temperature (degC), h (per C-rate).
    pub rate_polarization_per_c: Option<Table1D>,
    /// Added to that `k`, h (the extension).
    pub rate_polarization_ext_per_c: f64,
    /// Series resistance over (SOC %, degC), ohm.
    pub r0: Table2D,
    /// One (1-RC) or two (2-RC) polarisation branches, and after them the slow one when
    /// `slow_branch` is set.
    pub branches: Vec<RcBranch>,
    /// The last branch is the slow one of `slow_polarization` (not counted in the model's
    /// order).
    pub slow_branch: bool,
}

/// Cell coefficients evaluated at one state (SOC, T): what a step reads at `t_k`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CellCoeffs {
    /// Open-circuit voltage (with the extension offset), V.
    pub ocv_v: f64,
    /// Series resistance, ohm.
    pub r0_ohm: f64,
    /// Branch resistances, ohm (unused branch: 0).
    pub r_ohm: [f64; 3],
    /// Branch capacitances, F (unused branch: 0).
    pub c_f: [f64; 3],
    /// Branch time constants R C, s (unused branch: 0).
    pub tau_s: [f64; 3],
    /// Rate-polarisation `k`, h (per C-rate): a step with the current `i` uses the branch
    /// resistances `R asinh(x) / x`, `x = k |i| / Q`, and keeps the time constants (0: linear
    /// branches).
    pub rate_per_c: f64,
}

/// The factor `asinh(x) / x` on a branch resistance at `x = k |i| / Q` (1 at `x = 0`; its series
/// `1 - x^2 / 6` below 1e-4, where the quotient loses digits).
#[inline]
pub fn rate_factor(x: f64) -> f64 {
    let x = x.abs();
    if x < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.asinh() / x
    }
}

/// Energies of one cell over one step, J (positive = leaving the chemistry / entering the
/// named sink). Exact for the held current and the coefficients of `t_k`:
/// `chemical = terminal + joule + rc_stored_delta` and `chemical = terminal + heat_b5`
/// up to the difference between the exact branch integral and B5's value at `t_k`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepEnergy {
    /// `OCV(t_k) i dt`: chemical energy released.
    pub chemical_j: f64,
    /// `integral of v_cell i dt` (exact over the step): energy delivered at the terminals.
    pub terminal_j: f64,
    /// `integral of (i^2 R0 + sum V_k^2 / R_k) dt` (exact): resistive dissipation.
    pub joule_j: f64,
    /// `sum 0.5 C_k (V_k(t_k+1)^2 - V_k(t_k)^2)`: change of the energy held in the capacitors.
    pub rc_stored_delta_j: f64,
    /// `Q dt` with B5's `Q = i^2 R0 + sum V_k i` at `t_k`: the heat the thermal model receives.
    pub heat_b5_j: f64,
}

/// Advances one RC branch exactly over `dt` (s) with the current `i` (A) held:
/// `v e^(-dt/tau) + r i (1 - e^(-dt/tau))`. Returns the new branch voltage, V.
#[inline]
pub fn rc_exact_step(v: f64, r_ohm: f64, tau_s: f64, i: f64, dt: f64) -> f64 {
    let one_minus_e = -(-dt / tau_s).exp_m1();
    v + (r_ohm * i - v) * one_minus_e
}

/// A Thevenin cell (1-RC or 2-RC) with its state: SOC (%), branch voltages (V) and the cell
/// temperature (K) at which its tables are read.
///
/// SOC bound: the integrated SOC is clamped to [0, 100] %. The plant does not limit the current
/// (the BMS/HSC do); the clamp only keeps coulomb counting physical when a profile would push
/// the charge past empty or full (the voltage keeps following the tables, clamped at their ends).
/// At the clamp the voltage, heat and energy ledger keep following the held current (OCV at
/// 0 % or 100 %): a run that reaches it has left the physical range and should be flagged by
/// its BMS limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    tables: CellTables,
    n: usize,
    capacity_ah: f64,
    coulombic_efficiency: f64,
    soc_pct: f64,
    v_rc: [f64; 3],
    temp_k: f64,
    coeffs: CellCoeffs,
}

impl Cell {
    /// A cell at `soc_pct` (%), `temp_k` (K), branch voltages 0 (B7).
    /// `capacity_ah` > 0, `coulombic_efficiency` in (0, 1] (applied while charging), one or two
    /// branches.
    pub fn new(
        tables: CellTables,
        capacity_ah: f64,
        coulombic_efficiency: f64,
        soc_pct: f64,
        temp_k: f64,
    ) -> Result<Self, ParamError> {
        plant_core::params::check_positive("cell_capacity_Ah", capacity_ah)?;
        plant_core::params::check_efficiency("coulombic_efficiency", coulombic_efficiency)?;
        plant_core::params::check_range("initial_soc_pct", soc_pct, 0.0, 100.0)?;
        plant_core::params::check_positive("temperature_K", temp_k)?;
        let n = tables.branches.len();
        if !(1..=3).contains(&n) {
            return Err(ParamError::new(
                "branches",
                format!("a cell has 1 to 3 RC branches, found {n}"),
            ));
        }
        let mut cell = Cell {
            tables,
            n,
            capacity_ah,
            coulombic_efficiency,
            soc_pct,
            v_rc: [0.0; 3],
            temp_k,
            coeffs: CellCoeffs::default(),
        };
        cell.refresh();
        Ok(cell)
    }

    /// Re-reads the coefficients at the present state.
    fn refresh(&mut self) {
        let tc = self.temp_k - ZERO_CELSIUS_K;
        let soc = self.available_soc_pct();
        let t = &self.tables;
        let mut ocv = t.ocv.eval(soc)
            + t.ocv_offset_low_v
            + (t.ocv_offset_high_v - t.ocv_offset_low_v) * soc / 100.0;
        if let Some(off) = &t.ocv_temperature_offset {
            ocv += off.eval(soc, tc);
        }
        // One located cell for every table on the axes of R0 (the usual case).
        let at = t.r0.cell(soc, tc);
        let mut c = CellCoeffs {
            ocv_v: ocv,
            r0_ohm: at.eval(&t.r0),
            rate_per_c: t
                .rate_polarization_per_c
                .as_ref()
                .map_or(0.0, |k| k.eval(tc))
                + t.rate_polarization_ext_per_c,
            ..CellCoeffs::default()
        };
        for (k, b) in t.branches.iter().enumerate() {
            let r = at.eval(&b.r);
            let cap = at.eval(&b.c);
            c.r_ohm[k] = r;
            c.c_f[k] = cap;
            c.tau_s[k] = r * cap;
        }
        self.coeffs = c;
    }

    /// 1-RC or 2-RC.
    pub fn model(&self) -> ModelKind {
        if self.n - usize::from(self.tables.slow_branch) == 2 {
            ModelKind::Rc2
        } else {
            ModelKind::Rc1
        }
    }

    /// The tables (extensions applied).
    pub fn tables(&self) -> &CellTables {
        &self.tables
    }

    /// Cell capacity, Ah (extension applied).
    pub fn capacity_ah(&self) -> f64 {
        self.capacity_ah
    }

    /// Coulombic efficiency k_c (applied while charging).
    pub fn coulombic_efficiency(&self) -> f64 {
        self.coulombic_efficiency
    }

    /// State of charge, % (in [0, 100]).
    pub fn soc_pct(&self) -> f64 {
        self.soc_pct
    }

    /// The SOC the tables are read at, %: the charge available at the present cell
    /// temperature, `100 - (100 - SOC) / factor(T)` clamped to [0, 100] (the SOC itself without
    /// a `capacity_temperature_scale`).
    pub fn available_soc_pct(&self) -> f64 {
        match &self.tables.capacity_temperature_scale {
            Some(f) => {
                let tc = self.temp_k - ZERO_CELSIUS_K;
                (100.0 - (100.0 - self.soc_pct) / f.eval(tc)).clamp(0.0, 100.0)
            }
            None => self.soc_pct,
        }
    }

    /// Cell temperature used for the table lookups, K.
    pub fn temp_k(&self) -> f64 {
        self.temp_k
    }

    /// Branch polarisation voltages `[V1, V2, V_slow]`, V, positive for a discharge history
    /// (`V2 = 0` with 1-RC, where a slow branch is the second entry; 0 for a branch the cell
    /// does not have).
    pub fn polarisation_voltages(&self) -> [f64; 3] {
        self.v_rc
    }

    /// Sum of the branch voltages, V.
    pub fn polarisation_voltage(&self) -> f64 {
        self.v_rc[0] + self.v_rc[1] + self.v_rc[2]
    }

    /// Coefficients at the present state (OCV, R0, R_k, C_k, tau_k).
    pub fn coeffs(&self) -> &CellCoeffs {
        &self.coeffs
    }

    /// Open-circuit voltage at the present SOC, V.
    pub fn ocv(&self) -> f64 {
        self.coeffs.ocv_v
    }

    /// Series resistance R0 at the present (SOC, T), ohm.
    pub fn r0(&self) -> f64 {
        self.coeffs.r0_ohm
    }

    /// Terminal voltage `OCV - i R0 - sum V_k`, V, for the cell current `i` (A, + discharge)
    /// at the present state (B3/B6).
    #[inline]
    pub fn terminal_voltage(&self, i: f64) -> f64 {
        self.coeffs.ocv_v - i * self.coeffs.r0_ohm - self.polarisation_voltage()
    }

    /// B5/B6 heat of one cell `i^2 R0 + sum V_k i`, W, at the present state.
    #[inline]
    pub fn heat(&self, i: f64) -> f64 {
        i * i * self.coeffs.r0_ohm + self.polarisation_voltage() * i
    }

    /// Energy stored in the branch capacitors `sum 0.5 C_k V_k^2`, J (C at the present state).
    pub fn stored_rc_energy_j(&self) -> f64 {
        let c = &self.coeffs;
        (0..3)
            .map(|k| 0.5 * c.c_f[k] * self.v_rc[k] * self.v_rc[k])
            .sum()
    }

    /// Sets the temperature at which the tables are read, K (re-reads the coefficients).
    pub fn set_temp_k(&mut self, temp_k: f64) {
        self.temp_k = temp_k;
        self.refresh();
    }

    /// Sets SOC (%, clamped to [0, 100]) and the voltages of the model's branches `[V1, V2]`
    /// (V; `V2` ignored with 1-RC); a slow branch starts at 0.
    pub fn set_state(&mut self, soc_pct: f64, v_rc: [f64; 2]) {
        self.soc_pct = soc_pct.clamp(0.0, 100.0);
        self.v_rc = if self.model() == ModelKind::Rc2 {
            [v_rc[0], v_rc[1], 0.0]
        } else {
            [v_rc[0], 0.0, 0.0]
        };
        self.refresh();
    }

    /// Advances SOC (B1) and the branches (B2/B6) over `dt` s with the cell current `i` (A,
    /// positive = discharge) held, coefficients of the present state; the temperature is left alone (the
    /// pack's thermal model owns it). Returns the step's energies.
    ///
    /// SOC is clamped to [0, 100].
    pub fn step(&mut self, dt: f64, i: f64) -> StepEnergy {
        let t = self.temp_k;
        self.step_to_temp(dt, i, t)
    }

    /// As [`Cell::step`], and sets the cell temperature of `t_k+1` to `new_temp_k` (K) before
    /// the coefficients are re-read (one table pass per step). The step itself uses the
    /// coefficients of `t_k`.
    pub fn step_to_temp(&mut self, dt: f64, i: f64, new_temp_k: f64) -> StepEnergy {
        let c = self.coeffs;
        let k_c = if i < 0.0 {
            self.coulombic_efficiency
        } else {
            1.0
        };
        let dsoc = -100.0 * i * k_c * dt / (3600.0 * self.capacity_ah);

        let mut e = StepEnergy {
            chemical_j: c.ocv_v * i * dt,
            joule_j: i * i * c.r0_ohm * dt,
            heat_b5_j: (i * i * c.r0_ohm + self.polarisation_voltage() * i) * dt,
            ..StepEnergy::default()
        };
        let mut int_v = 0.0;
        let g = if c.rate_per_c > 0.0 {
            rate_factor(c.rate_per_c * i / self.capacity_ah)
        } else {
            1.0
        };
        for k in 0..self.n {
            // At the step's current the branch resistance is g R with tau kept (C / g).
            let (v0, r, tau, cap) = (self.v_rc[k], g * c.r_ohm[k], c.tau_s[k], c.c_f[k] / g);
            let v_inf = r * i;
            let a = v0 - v_inf;
            let om1 = -(-dt / tau).exp_m1();
            // 1 - e^2 = (1 - e)(1 + e)
            let om2 = om1 * (2.0 - om1);
            let v1 = v0 + (v_inf - v0) * om1;
            int_v += v_inf * dt + a * tau * om1;
            let int_v2 = v_inf * v_inf * dt + 2.0 * v_inf * a * tau * om1 + 0.5 * a * a * tau * om2;
            e.joule_j += int_v2 / r;
            e.rc_stored_delta_j += 0.5 * cap * (v1 * v1 - v0 * v0);
            self.v_rc[k] = v1;
        }
        e.terminal_j = (c.ocv_v - i * c.r0_ohm) * i * dt - i * int_v;
        self.soc_pct = (self.soc_pct + dsoc).clamp(0.0, 100.0);
        self.temp_k = new_temp_k;
        self.refresh();
        e
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn const_cell(branches: &[(f64, f64)]) -> Cell {
        let tables = CellTables {
            ocv: Table1D::new(vec![0.0, 100.0], vec![3.0, 4.2]).unwrap(),
            ocv_offset_low_v: 0.0,
            ocv_offset_high_v: 0.0,
            ocv_temperature_offset: None,
            capacity_temperature_scale: None,
            slow_branch: false,
            rate_polarization_per_c: None,
            rate_polarization_ext_per_c: 0.0,
            r0: Table2D::constant(0.002),
            branches: branches
                .iter()
                .map(|&(r, c)| RcBranch {
                    r: Table2D::constant(r),
                    c: Table2D::constant(c),
                })
                .collect(),
        };
        Cell::new(tables, 10.0, 1.0, 50.0, 298.15).unwrap()
    }

    #[test]
    fn exact_step_matches_exponential() {
        let (r, tau, i) = (0.001, 20.0, 50.0);
        let mut v = 0.0;
        for _ in 0..1000 {
            v = rc_exact_step(v, r, tau, i, 0.01);
        }
        let exact = r * i * (1.0 - (-10.0f64 / tau).exp());
        assert!((v - exact).abs() <= 1e-12 * exact, "{v} vs {exact}");
    }

    #[test]
    fn step_energy_identity_is_exact() {
        let mut cell = const_cell(&[(0.001, 3000.0), (0.002, 30000.0)]);
        for (i, n) in [(40.0, 300), (-25.0, 200), (0.0, 400)] {
            for _ in 0..n {
                let e = cell.step(0.5, i);
                let lhs = e.chemical_j;
                let rhs = e.terminal_j + e.joule_j + e.rc_stored_delta_j;
                assert!(
                    (lhs - rhs).abs() <= 1e-9 * (lhs.abs() + 1.0),
                    "{lhs} vs {rhs}"
                );
            }
        }
    }

    #[test]
    fn rejects_four_branches() {
        let tables = CellTables {
            ocv: Table1D::constant(3.7),
            ocv_offset_low_v: 0.0,
            ocv_offset_high_v: 0.0,
            ocv_temperature_offset: None,
            capacity_temperature_scale: None,
            slow_branch: false,
            rate_polarization_per_c: None,
            rate_polarization_ext_per_c: 0.0,
            r0: Table2D::constant(0.002),
            branches: vec![
                RcBranch {
                    r: Table2D::constant(1e-3),
                    c: Table2D::constant(1e3)
                };
                4
            ],
        };
        assert_eq!(
            Cell::new(tables, 10.0, 1.0, 50.0, 298.15).unwrap_err().path,
            "branches"
        );
    }
}
