//! The pack: `Ns` x `Np` identical [`Cell`]s and the lumped thermal model (B5); the
//! `ess.thevenin` component wraps it in [`component`].
//!
//! Sign convention: pack current `I` in A, positive = discharge; cell current `i = I / Np`;
//! pack voltage `V = Ns v_cell`. Temperatures in K at the API (degC in the parameter file).
//!
//! One step ([`Pack::step`]) reads every coefficient once at the state of `t_k` and then
//! advances: RC branches exactly for the held current, SOC exactly (B1, clamped to [0, 100] %),
//! cell temperature by forward Euler of `m cp dT/dt = Q - hA (T - T_amb)` with B5's Q at `t_k`.

use plant_core::ParamError;

pub mod component;
pub use component::ports;

use crate::cell::{Cell, CellCoeffs, CellTables, RcBranch, StepEnergy};
use crate::params::{EssParams, ModelKind};
use plant_core::units::ZERO_CELSIUS_K;

/// Default initial cell temperature when neither `initial_temp_degC` nor an ambient is known
/// yet: the `ambient_temp` port start value, 298.15 K (25 degC).
pub const DEFAULT_AMBIENT_K: f64 = 298.15;

/// Running energy bookkeeping of a pack, J (pack totals, all `Ns Np` cells), since the last
/// reset. With the held current and the coefficients of `t_k` of every step:
///
/// - `chemical_j = terminal_j + joule_j + rc_stored_delta_j` (exact, every step);
/// - `heat_b5_j` is what the thermal model received (B5's Q at `t_k` times dt); it differs from
///   `joule_j + rc_stored_delta_j` only by the rectangle rule on `V_k i` (O(dt / tau)).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyLedger {
    /// Chemical energy released, `sum Ns Np OCV(t_k) i dt`, J (negative when charging).
    pub chemical_j: f64,
    /// Energy delivered at the terminals, `integral of V I dt` (exact within each step), J.
    pub terminal_j: f64,
    /// Resistive dissipation, `integral of Ns Np (i^2 R0 + sum V_k^2 / R_k) dt`, J.
    pub joule_j: f64,
    /// Change of the energy held in the RC capacitors, `sum Ns Np 0.5 C_k (V_k+^2 - V_k^2)`
    /// with C of each step, J.
    pub rc_stored_delta_j: f64,
    /// Heat handed to the thermal model, `sum Q(t_k) dt` (B5/B6), J.
    pub heat_b5_j: f64,
    /// Heat lost to ambient, `sum hA (T_k - T_amb) dt`, J.
    pub heat_to_ambient_j: f64,
    /// Integrated time, s.
    pub time_s: f64,
}

impl EnergyLedger {
    fn add(&mut self, e: &StepEnergy, cells: f64, to_ambient_j: f64, dt: f64) {
        self.chemical_j += cells * e.chemical_j;
        self.terminal_j += cells * e.terminal_j;
        self.joule_j += cells * e.joule_j;
        self.rc_stored_delta_j += cells * e.rc_stored_delta_j;
        self.heat_b5_j += cells * e.heat_b5_j;
        self.heat_to_ambient_j += to_ambient_j;
        self.time_s += dt;
    }
}

/// A battery pack of `Ns x Np` Thevenin cells with a lumped thermal model; also the
/// `ess.thevenin` component.
///
/// Embedded without the assembly, from the reference parameters: the voltage drops at once by
/// `I R0` under a discharge current, then a little more as the polarisation builds up, and
/// the SOC falls by the charge drawn.
///
/// ```
/// # use plant_ess::Pack;
/// let json = include_str!("../../data/reference/wsu_p2/ess.json");
/// let mut pack = Pack::from_json_str(json).unwrap();
/// let (i, dt, ambient_k) = (100.0, 1.0, 298.15); // A (discharge), s, K
/// let v_rest = pack.terminal_voltage(0.0);
/// let ohmic = i * pack.pack_r0();
/// assert!((v_rest - pack.terminal_voltage(i) - ohmic).abs() < 1e-9);
///
/// let soc0 = pack.soc_pct();
/// pack.step(dt, i, ambient_k);
/// let drop = v_rest - pack.terminal_voltage(i);
/// assert!(drop > ohmic && drop < 1.2 * ohmic, "drop {drop} V, I R0 {ohmic} V");
/// let ah = pack.params().cell_capacity_ah * pack.cells_parallel();
/// let dsoc = 100.0 * i * dt / (3600.0 * ah);
/// assert!((soc0 - pack.soc_pct() - dsoc).abs() < 1e-9);
/// ```
///
/// Initial state (B7): SOC `initial_soc_pct`, branch voltages 0, cell temperature
/// `initial_temp_degC` when given, else the ambient: the ambient of the first [`Pack::step`]
/// (or of [`Pack::reset_with_ambient`]) is adopted as the initial temperature. Until then the
/// temperature is [`DEFAULT_AMBIENT_K`] (so the state-only `cell_temp` output of step 0 reads
/// 298.15 K when the ambient differs: give `initial_temp_degC` to avoid that).
#[derive(Debug, Clone)]
pub struct Pack {
    params: EssParams,
    cell: Cell,
    ns: f64,
    np: f64,
    heat_capacity_j_per_k: f64,
    ha_w_per_k: f64,
    temp_pending: bool,
    ledger: EnergyLedger,
}

fn table_err(path: &str) -> impl Fn(plant_core::TableError) -> ParamError + '_ {
    move |e| ParamError::new(path, e.to_string())
}

impl Pack {
    /// The registered component kind of the pack.
    pub const KIND: &'static str = "ess.thevenin";

    /// A pack from validated parameters (validation is repeated here).
    pub fn new(params: EssParams) -> Result<Self, ParamError> {
        params.validate()?;
        let x = &params.ext;
        let r0 = params.r0.map(|v| v * x.r0_scale).map_err(table_err("r0"))?;
        let c_factor = x.tau_scale / x.r1_scale;
        let branch = |path: &str,
                      r: &plant_core::Table2D,
                      c: &plant_core::Table2D|
         -> Result<RcBranch, ParamError> {
            Ok(RcBranch {
                r: r.map(|v| v * x.r1_scale).map_err(table_err(path))?,
                c: c.map(|v| v * c_factor).map_err(table_err(path))?,
            })
        };
        let mut branches = match params.model {
            ModelKind::Rc1 => vec![branch("r1", &params.r1, &params.c1)?],
            ModelKind::Rc2 => {
                let dp = params.dual_polarization.as_ref().ok_or_else(|| {
                    ParamError::new("dual_polarization", "required by model \"rc2\"")
                })?;
                vec![
                    branch("dual_polarization.r1", &dp.r1, &dp.c1)?,
                    branch("dual_polarization.r2", &dp.r2, &dp.c2)?,
                ]
            }
        };
        if let Some(sp) = &params.slow_polarization {
            branches.push(branch("slow_polarization.r", &sp.r, &sp.c)?);
        }
        let tables = CellTables {
            ocv: params.ocv.clone(),
            ocv_offset_low_v: x.ocv_offset_low_v,
            ocv_offset_high_v: x.ocv_offset_high_v,
            ocv_temperature_offset: params.ocv_temperature_offset.clone(),
            capacity_temperature_scale: params.capacity_temperature_scale.clone(),
            slow_branch: params.slow_polarization.is_some(),
            rate_polarization_per_c: params.rate_polarization_per_c.clone(),
            rate_polarization_ext_per_c: x.rate_polarization_per_c,
            r0,
            branches,
        };
        let temp_k = params
            .initial_temp_degc
            .map_or(DEFAULT_AMBIENT_K, |t| t + ZERO_CELSIUS_K);
        let cell = Cell::new(
            tables,
            params.cell_capacity_ah * x.capacity_scale,
            params.coulombic_efficiency,
            params.initial_soc_pct,
            temp_k,
        )?;
        Ok(Pack {
            ns: f64::from(params.cells_series),
            np: f64::from(params.cells_parallel),
            heat_capacity_j_per_k: params.thermal.mass_kg
                * params.thermal.specific_heat_j_per_kg_k
                * x.heat_capacity_scale,
            ha_w_per_k: params.thermal.heat_transfer_to_ambient_w_per_k * x.heat_transfer_scale,
            temp_pending: params.initial_temp_degc.is_none(),
            cell,
            params,
            ledger: EnergyLedger::default(),
        })
    }

    /// A pack from a parameter struct (cloned).
    pub fn from_params(params: &EssParams) -> Result<Self, ParamError> {
        Self::new(params.clone())
    }

    /// A pack from the JSON of `ess.json` (+ `model`, `initial_temp_degC`, `ext`).
    pub fn from_json(value: &serde_json::Value) -> Result<Self, ParamError> {
        Self::new(plant_core::params::from_value(value)?)
    }

    /// A pack from JSON text.
    pub fn from_json_str(text: &str) -> Result<Self, ParamError> {
        Self::new(EssParams::from_json_str(text)?)
    }

    /// Back to the initial state (B7); the temperature again waits for the first ambient
    /// unless `initial_temp_degC` is set. Clears the ledger.
    pub fn reset(&mut self) {
        self.cell.set_state(self.params.initial_soc_pct, [0.0; 2]);
        self.temp_pending = self.params.initial_temp_degc.is_none();
        self.cell.set_temp_k(
            self.params
                .initial_temp_degc
                .map_or(DEFAULT_AMBIENT_K, |t| t + ZERO_CELSIUS_K),
        );
        self.ledger = EnergyLedger::default();
    }

    /// Back to the initial state with the cell temperature set to `ambient_k` (K) unless
    /// `initial_temp_degC` is set (B7).
    pub fn reset_with_ambient(&mut self, ambient_k: f64) {
        self.reset();
        if self.temp_pending {
            self.cell.set_temp_k(ambient_k);
            self.temp_pending = false;
        }
    }

    /// The parameters the pack was built from.
    pub fn params(&self) -> &EssParams {
        &self.params
    }

    /// The underlying cell (state and coefficients).
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// 1-RC or 2-RC.
    pub fn model(&self) -> ModelKind {
        self.cell.model()
    }

    /// Cells in series Ns.
    pub fn cells_series(&self) -> f64 {
        self.ns
    }

    /// Cells in parallel Np.
    pub fn cells_parallel(&self) -> f64 {
        self.np
    }

    /// Cell current for the pack current `current_a`: `I / Np`, A (+ discharge).
    #[inline]
    pub fn cell_current(&self, current_a: f64) -> f64 {
        current_a / self.np
    }

    /// Pack terminal voltage `Ns (OCV - R0 I / Np - V1 - V2)`, V, for the pack current
    /// `current_a` (A, + discharge) at the present state (B3-B4, B6).
    #[inline]
    pub fn terminal_voltage(&self, current_a: f64) -> f64 {
        self.ns * self.cell.terminal_voltage(current_a / self.np)
    }

    /// Pack heat Q (B5/B6) `Ns Np (i^2 R0 + (V1 + V2) i)`, W, for the pack current `current_a`
    /// (A, + discharge) at the present state.
    #[inline]
    pub fn heat(&self, current_a: f64) -> f64 {
        self.ns * self.np * self.cell.heat(current_a / self.np)
    }

    /// State of charge, % (coulomb counted, kept in [0, 100]).
    pub fn soc_pct(&self) -> f64 {
        self.cell.soc_pct()
    }

    /// Cell (pack) temperature, K.
    pub fn cell_temp_k(&self) -> f64 {
        self.cell.temp_k()
    }

    /// Cell (pack) temperature, degC.
    pub fn cell_temp_degc(&self) -> f64 {
        self.cell.temp_k() - ZERO_CELSIUS_K
    }

    /// Pack open-circuit voltage `Ns OCV(SOC)`, V.
    pub fn ocv(&self) -> f64 {
        self.ns * self.cell.ocv()
    }

    /// Cell open-circuit voltage `OCV(SOC)`, V.
    pub fn cell_ocv(&self) -> f64 {
        self.cell.ocv()
    }

    /// Pack zero-current voltage `Ns (OCV - sum V_k)`, V (the `ocv_voltage` output, read by the
    /// BMS).
    pub fn ocv_voltage(&self) -> f64 {
        self.ns * (self.cell.ocv() - self.cell.polarisation_voltage())
    }

    /// Cell branch voltages `[V1, V2, V_slow]`, V (+ after discharge; see
    /// [`Cell::polarisation_voltages`]).
    pub fn polarisation_voltages(&self) -> [f64; 3] {
        self.cell.polarisation_voltages()
    }

    /// Cell series resistance R0 at the present (SOC, T), ohm.
    pub fn r0(&self) -> f64 {
        self.cell.r0()
    }

    /// Pack series resistance `Ns R0 / Np`, ohm.
    pub fn pack_r0(&self) -> f64 {
        self.ns * self.cell.r0() / self.np
    }

    /// Cell coefficients at the present state (OCV, R0, R_k, C_k, tau_k).
    pub fn coeffs(&self) -> &CellCoeffs {
        self.cell.coeffs()
    }

    /// Lumped heat capacity `m cp` (extension applied), J/K.
    pub fn heat_capacity_j_per_k(&self) -> f64 {
        self.heat_capacity_j_per_k
    }

    /// Heat transfer to ambient `hA` (extension applied), W/K.
    pub fn heat_transfer_w_per_k(&self) -> f64 {
        self.ha_w_per_k
    }

    /// HV isolation resistance, ohm.
    pub fn insulation_resistance_ohm(&self) -> f64 {
        self.params.insulation_resistance_ohm
    }

    /// Energy held in the RC capacitors of all cells, `Ns Np sum 0.5 C_k V_k^2`, J.
    pub fn stored_rc_energy_j(&self) -> f64 {
        self.ns * self.np * self.cell.stored_rc_energy_j()
    }

    /// Energy bookkeeping since construction / the last reset.
    pub fn ledger(&self) -> &EnergyLedger {
        &self.ledger
    }

    /// Overrides SOC (%, clamped to [0, 100]) and the cell branch voltages (V) (benches).
    pub fn set_state(&mut self, soc_pct: f64, v_rc: [f64; 2]) {
        self.cell.set_state(soc_pct, v_rc);
    }

    /// Overrides the cell temperature, K (benches); the ambient rule no longer applies.
    pub fn set_cell_temp_k(&mut self, temp_k: f64) {
        self.cell.set_temp_k(temp_k);
        self.temp_pending = false;
    }

    /// Advances the pack over `dt` s with the pack current `current_a` (A, + discharge) held
    /// and the ambient `ambient_k` (K): B1 (SOC, clamped to [0, 100] %), B2/B6 (exact RC
    /// update), B5 (forward Euler). Every coefficient is read at the state of `t_k`.
    pub fn step(&mut self, dt: f64, current_a: f64, ambient_k: f64) {
        if self.temp_pending {
            // B7: the cell starts at the ambient.
            self.cell.set_temp_k(ambient_k);
            self.temp_pending = false;
        }
        let t0 = self.cell.temp_k();
        let q = self.heat(current_a);
        let loss = self.ha_w_per_k * (t0 - ambient_k);
        // Forward Euler with Q and T of t_k; the cell re-reads its coefficients once, at the
        // new (SOC, T).
        let t1 = t0 + dt * (q - loss) / self.heat_capacity_j_per_k;
        let e = self.cell.step_to_temp(dt, current_a / self.np, t1);
        self.ledger.add(&e, self.ns * self.np, loss * dt, dt);
    }

    /// Solves (B8) for the pack current with the contactors closed: `P_dc = V_pack(I) (I - I_acc)`
    /// with `V_pack(I) = Ns (OCV - V1 - V2) - (Ns R0 / Np) I` at the present state, taking the
    /// root of smaller |I|. `p_dc_w` is the inverter DC power, W (+ drawn from the bus),
    /// `accessory_a` the accessory current, A. Without a real root the demand exceeds what the
    /// pack can deliver: the vertex current (maximum power) is returned with `limited = true`.
    pub fn current_for_power(&self, p_dc_w: f64, accessory_a: f64) -> PowerSolution {
        let e = self.ocv_voltage();
        let r = self.pack_r0();
        let b = e + r * accessory_a;
        let disc = b * b - 4.0 * r * (e * accessory_a + p_dc_w);
        if disc < 0.0 {
            let current_a = b / (2.0 * r);
            return PowerSolution {
                current_a,
                voltage_v: e - r * current_a,
                limited: true,
            };
        }
        // Smaller root, in the cancellation-free form 2c / (b + sqrt(D)).
        let current_a = 2.0 * (e * accessory_a + p_dc_w) / (b + disc.sqrt());
        PowerSolution {
            current_a,
            voltage_v: e - r * current_a,
            limited: false,
        }
    }
}

/// Result of [`Pack::current_for_power`] (B8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerSolution {
    /// Pack current, A (+ discharge), including the accessory current.
    pub current_a: f64,
    /// Pack (= bus) voltage at that current, V.
    pub voltage_v: f64,
    /// The demanded power exceeded the pack's maximum: `current_a` is the vertex current.
    pub limited: bool,
}
