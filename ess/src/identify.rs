//! Identification of Thevenin cell parameters from HPPC and OCV (C/20) tests.
//!
//! [`identify`] turns one or more HPPC logs (one per temperature) and an optional slow
//! discharge/charge log into a complete cell-level parameter set in the `ess.json` format of
//! the reference (SPEC 3.9: `cells_series = cells_parallel = 1`, OCV, R0/R1/C1 tables over
//! (SOC %, cell temperature degC), the `dual_polarization` 2-RC tables, thermal block), and an
//! [`IdentifyReport`] with the per-pulse and per-SOC results.
//!
//! # Conventions
//!
//! - Current in amperes, **positive = discharge** (the sign of SPEC B1-B3). Loggers that count
//!   discharge negative (the Panasonic 18650PF data, for one) must be negated by the caller.
//! - Voltage V, time s (non-decreasing; repeated stamps are allowed and carry no charge),
//!   temperature degC, charge Ah, resistance ohm, capacitance F, time constant s.
//! - SOC in % of the identified capacity, 100 % at the start of the HPPC log (the usual HPPC
//!   protocol starts right after a full CC-CV charge; override with
//!   [`IdentifyOptions::hppc_start_soc_pct`]).
//!
//! # Method
//!
//! 1. **Charge counting.** The discharged charge `q(t)` (Ah) of each log comes from its own
//!    amp-hour counter when it has one ([`CellTest::ah`]; the counter's sign is detected from
//!    its correlation with the current, its scale is checked), else from the trapezoidal
//!    integral of the current. Logs from which protocol steps were cut (the Panasonic HPPC
//!    files hold only the pulses and rests; the 0.3C discharges between the SOC steps are
//!    missing) show a time gap: the amp-hour counter keeps counting across it (it jumps by
//!    the missing 0.145 Ah / 0.29 Ah steps), so `q` stays right. Without a counter the charge
//!    of a gap is unknown: the SOC after a gap is then re-anchored on the OCV curve from the
//!    rest voltage that follows the gap (a warning is reported), or held if there is no OCV.
//! 2. **Capacity.** [`IdentifyOptions::capacity_ah`] if given, else the charge discharged
//!    from the start to the deepest point of the OCV test (the C/20 discharge), else the
//!    largest discharged charge of the HPPC logs (an underestimate: the HPPC stops at the
//!    voltage limit under the 6C pulses).
//! 3. **OCV(SOC)** on [`IdentifyOptions::ocv_soc_grid`], see [`OcvMethod`]. The default,
//!    [`OcvMethod::HppcAnchored`], takes the C/20 branch average for the shape and corrects
//!    its level to the relaxed HPPC rest voltages (see the enum for why).
//! 4. **Pulses** are runs of `|i| > threshold` lasting `min_pulse_s..=max_pulse_s`. R0 is the
//!    mean of `-dV/dI` over the first sample at the leading edge and at the trailing edge.
//! 5. **RC branches.** Each pulse and the relaxation after it (until the next pulse, a time
//!    gap, or `relaxation_window_s`) is fitted by Levenberg-Marquardt with the exact
//!    exponential discretisation of (B2)/(B6), the OCV moving with the charge of the pulse
//!    (slope of the OCV curve), the OCV at the pulse start and R1, tau1 (and R2, tau2) free;
//!    residual weights per [`FitWeighting`] (default: time share). The 2-RC keeps R0 at the
//!    edge value (its fast branch, tau below a second, takes the sub-second part). The 1-RC
//!    also fits R0 ([`Rc1Method::FitR0`], default): with R0 at the 0.1 s edge its single
//!    branch settles on a time constant of a few seconds and leaves out the 10-100 s
//!    polarisation; with R0 free the branch carries the slow part and R0 the fast one, which
//!    replays a whole HPPC log through the tables with the smallest error 1-100 s after the
//!    current edges (the other [`Rc1Method`]s and [`FitWeighting::LogTime`] do worse there;
//!    `examples/identify_eval.rs` measures it). Both fits are always made.
//!    With [`IdentifyOptions::slow_polarization`] a third fit, a 3-RC over the pulse and its
//!    whole rest (up to `slow_window_s`), gives the 2-RC tables and the slow branch
//!    (`slow_polarization`) instead. A 10 s pulse charges a branch of minutes by about
//!    `Q / C`: its resistance and time constant are determined only within a factor of two.
//! 6. **Files.** The `rc1` file (`order = Rc1`) carries the 1-RC's own R0 and no
//!    `dual_polarization` (whose tables belong with the edge R0). The `rc2` file carries the
//!    edge R0, the 2-RC tables and, as its required `r1`/`c1`, the moment-matched reduction of
//!    the 2-RC (DC resistance `R1 + R2`, first moment `R1 tau1 + R2 tau2`).
//! 7. **Aggregation.** Pulses are grouped into SOC points (a new point starts when the SOC has
//!    moved more than 3 % from the first pulse of the point); a point's value is the median
//!    over its pulses (of R0, R, tau; C = tau / R). The points are interpolated linearly onto
//!    [`IdentifyOptions::soc_grid`] and held constant beyond the first and last point.
//!    Each HPPC log gives one `cell_temp` axis point: its mean measured cell temperature
//!    during the pulses (logs within 1 degC are merged). With a single log the axis has one
//!    point, which the plant-core tables evaluate as constant in temperature.
//! 8. **OCV over temperature.** With HPPC logs at several temperatures, the relaxed rest
//!    voltages of each log other than the anchor (the one nearest 25 degC) less the OCV curve
//!    give `ocv_temperature_offset` over (SOC, cell temperature): 0 at the anchor's
//!    temperature, held beyond the logs' temperatures (so a cell warmer than the anchor keeps
//!    the anchor's curve), interpolated over the SOC range each log's rests cover.
//! 9. **Capacity over temperature** (with [`IdentifyOptions::capacity_over_temperature`],
//!    off by default). Each log's discharged charge down to the cut-off over the anchor's
//!    becomes `capacity_temperature_scale` at its temperature, and the SOC of its pulses and
//!    rests is counted against that available charge. A log that does not reach the anchor's
//!    lowest voltage (within 0.1 V) keeps the whole capacity.
//! 10. **Rate polarisation** ([`IdentifyOptions::rate_polarization`], on by default). In each
//!     log the SOC points whose pulses span currents of 1:3 or more give
//!     `ln R_j = ln R_point + ln(asinh(x_j) / x_j)`, `x_j = k I_j / Q`, with `R_j` the
//!     polarisation resistance of pulse `j` (`R1`, or `R1 + R2` with 2-RC); `k` minimises the
//!     squared log residuals. It is kept when it explains at least 20 % of their spread and
//!     changes the largest pulse's resistance by 2 % or more; each pulse's branch resistances
//!     are then divided by `asinh(x_j) / x_j` before the medians of step 7, so the tables hold
//!     the small-current values, and `rate_polarization_per_C` carries `k` over the logs'
//!     temperatures.
//! 11. **Thermal.** `mass_kg` and `specific_heat_J_per_kg_K` from [`ThermalDefaults`] (a
//!     0.0475 kg 18650, 900 J/kgK); `hA` fitted to the measured cell temperature of the HPPC
//!     logs by the lumped model (B5) with the heat `i (OCV - v)`, if the logs heat the cell by
//!     at least 0.3 K, else the default 0.05 W/K (h ~ 12 W/m2K on the 0.0042 m2 of an 18650).
//!     With [`ThermalDefaults::fit_mcp`] (`--fit-heat-capacity`) the heat capacity `m cp` is
//!     fitted with `hA` (alternating golden-section searches, `m cp` within 0.2-10 times the
//!     default) and written as the specific heat at `mass_kg`.

mod fit;
mod ocv;

use plant_core::{Table1D, Table2D};
use serde::{Deserialize, Serialize};

use crate::params::{
    DualPolarizationParams, EssExt, EssParams, ModelKind, SlowPolarizationParams, ThermalParams,
};

use fit::{fit_rc, Window};
use ocv::{branch_average, interp, interp_extend, make_increasing, sort_merge};

/// One measured test log, in the canonical sign and units.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CellTest {
    /// Time, s, non-decreasing.
    pub time_s: Vec<f64>,
    /// Cell current, A, **positive = discharge**.
    pub current_a: Vec<f64>,
    /// Terminal voltage, V.
    pub voltage_v: Vec<f64>,
    /// Cell (case) temperature, degC.
    pub temp_c: Vec<f64>,
    /// Ambient (chamber) temperature, degC, if logged.
    pub ambient_c: Option<Vec<f64>>,
    /// The logger's amp-hour counter, if it has one, **in the log's own sign** (the sign is
    /// detected from the current); Ah.
    pub ah: Option<Vec<f64>>,
    /// What error messages call the test (its file); empty: `HPPC log N` / `OCV test`.
    pub name: String,
}

/// How the OCV curve is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OcvMethod {
    /// The C/20 branch average (shape, dense in SOC) shifted, SOC by SOC, to the relaxed HPPC
    /// rest voltages (level): `OCV(s) = avg(s) + d(s)`, `d` interpolated linearly between the
    /// per-SOC-point means of `rest - avg` and held beyond them. The model has no hysteresis
    /// state, so it must use the branch the HPPC pulses and their rests live on: on a cell
    /// with OCV hysteresis (the Panasonic 18650PF) the relaxed rests after discharge lie tens
    /// of mV below the C/20 branch average, close to the C/20 discharge branch, a hysteresis
    /// an R/RC model cannot represent. The rests used are those of the HPPC log closest to
    /// 25 degC. Falls back to [`OcvMethod::BranchAverage`] without rest points and to
    /// [`OcvMethod::HppcRest`] without an OCV test.
    #[default]
    HppcAnchored,
    /// The mean of the C/20 discharge and charge branches (falls back to the HPPC rests
    /// without an OCV test).
    BranchAverage,
    /// The relaxed HPPC rest voltages only, interpolated linearly, extended linearly to
    /// 0 and 100 % (coarse; the only choice without a slow test).
    HppcRest,
}

/// How the samples of a pulse window are weighted in the RC fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitWeighting {
    /// Each sample weighs its share of `ln(t - t_edge + t_ref)`, `t_edge` the last current
    /// edge (pulse start for the pulse samples, pulse end for the relaxation), `t_ref` the
    /// sample interval at the edge: every decade of time after an edge (0.1-1 s, 1-10 s,
    /// 10-100 s, 100-1000 s) weighs the same, whatever the sampling. A step response sampled
    /// evenly in log time weighs the impedance evenly per decade of frequency, so the fit
    /// balances the fast (charge transfer, ~1 s) and slow (diffusion, ~100 s) polarisation
    /// that a drive cycle both excites. On the Panasonic 18650PF HPPC the sub-second decade
    /// then pulls the single branch of the 1-RC to tau ~1 s, and the whole-log replay error at
    /// 1-100 s after the edges is larger than with [`FitWeighting::Time`]: not the default.
    LogTime,
    /// Each sample weighs its share of the window's duration (the time integral of the
    /// squared error). The long rests weigh most; with R0 fitted ([`Rc1Method::FitR0`]) the
    /// 1-RC then carries the slow (10-100 s) polarisation and R0 the sub-second part.
    #[default]
    Time,
}

/// How the 1-RC model (its R0, R1, C1) is identified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rc1Method {
    /// R0 from the current edges (the first sample, ~0.1 s), R1 and tau1 fitted.
    EdgeR0,
    /// R0, R1 and tau1 fitted together (R0 starting at the edge value).
    #[default]
    FitR0,
    /// Low-frequency reduction of the 2-RC fit: the fast branch (tau ~0.2-1 s) is lumped into
    /// the series resistance, `R0 = R0_edge + R1_fast`, and the slow branch is the RC:
    /// `R1 = R2`, `tau1 = tau2`.
    Reduced2Rc,
}

/// Thermal block of the output (SPEC B5). Cell-level values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThermalDefaults {
    /// Cell mass, kg (an 18650: 0.0475).
    pub mass_kg: f64,
    /// Specific heat, J/(kg K) (Li-ion 18650: ~900).
    pub specific_heat_j_per_kg_k: f64,
    /// hA used when it cannot be fitted from the temperature data, W/K.
    pub default_ha_w_per_k: f64,
    /// Fit hA from the HPPC temperature data (else always use the default).
    pub fit_ha: bool,
    /// Fit the heat capacity `m cp` with hA (written as `specific_heat_J_per_kg_K` at
    /// `mass_kg`); else `mass_kg specific_heat_j_per_kg_k` is kept. Off by default: on the
    /// Panasonic 18650PF the heat capacity fitted to the HPPC temperatures predicts the
    /// drive cycles' cell temperature no better than the default (docs/STATUS.md).
    #[serde(default)]
    pub fit_mcp: bool,
}

impl Default for ThermalDefaults {
    fn default() -> Self {
        ThermalDefaults {
            mass_kg: 0.0475,
            specific_heat_j_per_kg_k: 900.0,
            default_ha_w_per_k: 0.05,
            fit_ha: true,
            fit_mcp: false,
        }
    }
}

/// Options of [`identify`]. `IdentifyOptions::default()` suits a standard HPPC at 0.1 s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentifyOptions {
    /// Model written as `"model"`: selects the R0 and the tables written (see the module
    /// documentation, step 6).
    pub order: ModelKind,
    /// Cell capacity, Ah; overrides the measured one when given.
    pub capacity_ah: Option<f64>,
    /// SOC at the first sample of every HPPC log, % (default 100: after a full charge).
    pub hppc_start_soc_pct: f64,
    /// SOC at the first sample of the OCV test, % (default 100).
    pub ocv_start_soc_pct: f64,
    /// OCV construction.
    pub ocv_method: OcvMethod,
    /// |current| above which a sample belongs to a pulse, A. `None`: 5 % of the largest
    /// |current| of the log, at least 0.05 A.
    pub pulse_threshold_a: Option<f64>,
    /// Shortest pulse, s.
    pub min_pulse_s: f64,
    /// Longest pulse, s (longer runs are discharges between SOC steps, not pulses).
    pub max_pulse_s: f64,
    /// Largest sample interval at a pulse edge for the R0 step, s.
    pub max_edge_dt_s: f64,
    /// Relaxation fitted after each pulse, at most, s.
    pub relaxation_window_s: f64,
    /// Residual weights of the RC fits.
    pub weighting: FitWeighting,
    /// How the 1-RC parameters are identified.
    pub rc1_method: Rc1Method,
    /// Shortest relaxation for an RC fit, s (shorter: R0 only).
    pub min_relaxation_s: f64,
    /// A sample interval longer than this is a gap (protocol steps cut from the log), s.
    pub gap_s: f64,
    /// Rest (time since the last pulse) before a sample for it to count as relaxed, s.
    pub min_rest_s: f64,
    /// Least number of pulses with an RC fit in a log.
    pub min_pulses: usize,
    /// SOC axis of the R/C tables, %, increasing.
    pub soc_grid: Vec<f64>,
    /// SOC axis of the OCV table, %, increasing.
    pub ocv_soc_grid: Vec<f64>,
    /// With HPPC logs at several temperatures, write `capacity_temperature_scale`: the charge
    /// each log gives down to the cut-off over the anchor's (step 9 of the module
    /// documentation). Off by default: on the Panasonic 18650PF the relaxed rests of the cold
    /// logs follow the reference curve over the charge counted at the full capacity, and the
    /// scale makes every cold drive cycle worse (docs/STATUS.md).
    #[serde(default)]
    pub capacity_over_temperature: bool,
    /// Fit the rate polarisation (`rate_polarization_per_C`, step 10 of the module
    /// documentation) where the pulses of different currents support it.
    #[serde(default = "yes")]
    pub rate_polarization: bool,
    /// Fit a slow third branch with the 2-RC (`slow_polarization`, step 6 of the module
    /// documentation): a 3-RC fit over each pulse's whole rest, up to `slow_window_s`.
    #[serde(default)]
    pub slow_polarization: bool,
    /// Longest rest the slow-branch fit reads, s.
    #[serde(default = "slow_window_default")]
    pub slow_window_s: f64,
    /// Thermal block.
    pub thermal: ThermalDefaults,
    /// `description` of the output; `None`: generated.
    pub description: Option<String>,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            order: ModelKind::Rc1,
            capacity_ah: None,
            hppc_start_soc_pct: 100.0,
            ocv_start_soc_pct: 100.0,
            ocv_method: OcvMethod::HppcAnchored,
            pulse_threshold_a: None,
            min_pulse_s: 2.0,
            max_pulse_s: 60.0,
            max_edge_dt_s: 1.0,
            relaxation_window_s: 600.0,
            weighting: FitWeighting::Time,
            rc1_method: Rc1Method::FitR0,
            min_relaxation_s: 30.0,
            gap_s: 30.0,
            min_rest_s: 600.0,
            min_pulses: 3,
            soc_grid: (0..=20).map(|k| 5.0 * k as f64).collect(),
            ocv_soc_grid: vec![
                0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.5, 15.0, 17.5, 20.0, 25.0, 30.0,
                35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 92.5, 95.0,
                97.5, 100.0,
            ],
            capacity_over_temperature: false,
            rate_polarization: true,
            slow_polarization: false,
            slow_window_s: slow_window_default(),
            thermal: ThermalDefaults::default(),
            description: None,
        }
    }
}

fn yes() -> bool {
    true
}

fn slow_window_default() -> f64 {
    3600.0
}

/// Errors of [`identify`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IdentifyError {
    /// No HPPC log given.
    #[error("no HPPC log given")]
    NoHppc,
    /// Columns of a log differ in length.
    #[error("{log}: column {column} has {len} samples, time has {expected}")]
    Length {
        /// The log as messages name it (`HPPC log <file>`, `OCV test`).
        log: String,
        /// The column's field name in [`CellTest`].
        column: &'static str,
        /// Samples in that column.
        len: usize,
        /// Length of `time_s`.
        expected: usize,
    },
    /// Too few samples.
    #[error("{log}: only {len} samples")]
    TooShort {
        /// The log as messages name it (`HPPC log <file>`, `OCV test`).
        log: String,
        /// Samples in the log.
        len: usize,
    },
    /// NaN or infinite value.
    #[error("{log}: column {column} is not finite at sample {index}")]
    NonFinite {
        /// The log as messages name it (`HPPC log <file>`, `OCV test`).
        log: String,
        /// The column's field name in [`CellTest`].
        column: &'static str,
        /// 0-based index of the offending sample.
        index: usize,
    },
    /// Time goes backwards.
    #[error("{log}: time is not increasing at sample {index} ({previous} s -> {value} s)")]
    NonIncreasingTime {
        /// The log as messages name it (`HPPC log <file>`, `OCV test`).
        log: String,
        /// 0-based index of the offending sample.
        index: usize,
        /// Previous time, s.
        previous: f64,
        /// Time at `index`, s.
        value: f64,
    },
    /// Not enough usable pulses.
    #[error("{log}: {found} usable pulses (pulse with a rest before it, sharp edges and >= {min_relaxation_s} s of relaxation after it), at least {needed} needed; check the current sign (+ = discharge) and the pulse threshold")]
    NotEnoughPulses {
        /// The log as messages name it (`HPPC log <file>`, `OCV test`).
        log: String,
        /// Usable pulses found.
        found: usize,
        /// Fitted pulses needed ([`IdentifyOptions::min_pulses`]).
        needed: usize,
        /// Relaxation needed, s.
        min_relaxation_s: f64,
    },
    /// No rest in the log.
    #[error("{log}: no rest (|current| below {threshold_a} A) before any pulse")]
    NoRest {
        /// The log as messages name it (`HPPC log <file>`, `OCV test`).
        log: String,
        /// |current| above which a sample belongs to a pulse, A.
        threshold_a: f64,
    },
    /// The capacity cannot be determined or is not positive.
    #[error("cell capacity unknown or not positive ({0} Ah): give IdentifyOptions::capacity_ah")]
    Capacity(f64),
    /// The OCV test has no discharge.
    #[error("OCV test: no discharge (positive current) found")]
    OcvNoDischarge,
    /// The OCV test discharges less than the HPPC test: it stops before the empty cell (a
    /// truncated file), so its capacity and the low-SOC OCV would be wrong.
    #[error("{log}: it discharges {ocv_ah:.4} Ah, less than the {hppc_ah:.4} Ah the HPPC test discharges (a slow discharge goes deeper than pulses under load): it does not reach the empty cell; give the whole test, or the cell's capacity (`identify --capacity-ah`, IdentifyOptions::capacity_ah)")]
    OcvTruncated {
        /// Which log (`OCV test <file>`).
        log: String,
        /// Deepest discharged charge of the OCV test, Ah.
        ocv_ah: f64,
        /// Deepest discharged charge of the HPPC tests, Ah.
        hppc_ah: f64,
    },
    /// An option is invalid.
    #[error("invalid option: {0}")]
    Option(String),
    /// Building a table failed.
    #[error("table: {0}")]
    Table(String),
}

fn not_measured() -> f64 {
    f64::NAN
}

fn is_not_measured(v: &f64) -> bool {
    v.is_nan()
}

/// Result of one pulse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PulseResult {
    /// Time of the leading edge, s.
    pub t_start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Mean current, A (+ = discharge).
    pub current_a: f64,
    /// SOC at the middle of the pulse, %.
    pub soc_pct: f64,
    /// Mean cell temperature over the pulse, degC.
    pub temp_c: f64,
    /// R0 from the leading edge, ohm.
    pub r0_start_ohm: f64,
    /// R0 from the trailing edge, ohm; NaN (absent in JSON) when the pulse has no clean
    /// trailing edge (the last pulse of a set runs into the next discharge).
    #[serde(default = "not_measured", skip_serializing_if = "is_not_measured")]
    pub r0_end_ohm: f64,
    /// R0 used (mean of the edges), ohm.
    pub r0_ohm: f64,
    /// 1-RC fit: R1, ohm; tau1, s; RMSE, mV. `None` without enough relaxation.
    pub rc1: Option<(f64, f64, f64)>,
    /// 2-RC fit: R1, tau1, R2, tau2, RMSE mV (fast branch first).
    pub rc2: Option<(f64, f64, f64, f64, f64)>,
    /// With [`IdentifyOptions::slow_polarization`]: the 3-RC fit over the whole rest,
    /// (R ohm, tau s) per branch, increasing tau.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slow: Option<Vec<(f64, f64)>>,
    /// R0 of the 1-RC fit, ohm (= `r0_ohm` unless [`Rc1Method::FitR0`]).
    pub rc1_r0_ohm: f64,
    /// Weighted RMSE of the 1-RC fit (its objective, see [`FitWeighting`]), mV.
    pub rc1_wrmse_mv: f64,
}

/// Aggregated values at one SOC point of one temperature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SocPoint {
    /// Mean SOC of the pulses, %.
    pub soc_pct: f64,
    /// Mean cell temperature, degC.
    pub temp_c: f64,
    /// Pulses of the point (with an R0).
    pub n_pulses: usize,
    /// Pulses with an RC fit.
    pub n_fitted: usize,
    /// R0 from the edges (the 2-RC's series resistance), ohm.
    pub r0_ohm: f64,
    /// 1-RC: series resistance, ohm (see [`Rc1Method`]).
    pub rc1_r0_ohm: f64,
    /// 1-RC: R1, ohm.
    pub r1_ohm: f64,
    /// 1-RC: tau1, s.
    pub tau1_s: f64,
    /// 1-RC: C1 = tau1 / R1, F.
    pub c1_f: f64,
    /// 1-RC fit RMSE (median over the pulses), mV.
    pub rmse_rc1_mv: f64,
    /// 2-RC: fast R1, ohm.
    pub dp_r1_ohm: f64,
    /// 2-RC: fast tau1, s.
    pub dp_tau1_s: f64,
    /// 2-RC: slow R2, ohm.
    pub dp_r2_ohm: f64,
    /// 2-RC: slow tau2, s.
    pub dp_tau2_s: f64,
    /// 2-RC fit RMSE (median over the pulses), mV.
    pub rmse_rc2_mv: f64,
    /// With a slow branch: its R, ohm (the `dp_*` values then come from the same 3-RC fit);
    /// NaN (absent in JSON) without.
    #[serde(default = "not_measured", skip_serializing_if = "is_not_measured")]
    pub slow_r_ohm: f64,
    /// With a slow branch: its tau, s.
    #[serde(default = "not_measured", skip_serializing_if = "is_not_measured")]
    pub slow_tau_s: f64,
}

/// Results of one HPPC log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TemperatureReport {
    /// Index of the log in the `hppc` slice.
    pub log_index: usize,
    /// Cell temperature of the table axis point, degC.
    pub temp_c: f64,
    /// How the SOC was reconstructed.
    pub soc_source: String,
    /// SOC at the end of the log, % (of the charge available at its temperature).
    pub final_soc_pct: f64,
    /// The charge this log gives down to the cut-off over the anchor log's: the
    /// `capacity_temperature_scale` point of its temperature (1 without one).
    pub available_capacity_factor: f64,
    /// Rate-polarisation `k` of this log, h (per C-rate; 0: the pulses do not support one).
    #[serde(rename = "rate_polarization_per_C")]
    pub rate_polarization_per_c: f64,
    /// SOC implied by the first voltage through the OCV curve, % (a check of the start SOC).
    pub start_soc_from_ocv_pct: f64,
    /// Per-SOC points, increasing SOC.
    pub points: Vec<SocPoint>,
    /// Every pulse with an R0, in time order.
    pub pulses: Vec<PulseResult>,
}

/// What [`identify`] found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentifyReport {
    /// Capacity, Ah.
    pub capacity_ah: f64,
    /// Where the capacity came from.
    pub capacity_source: String,
    /// OCV method actually used.
    pub ocv_method: String,
    /// Relaxed rest points used for the OCV, (SOC %, V).
    pub rest_points: Vec<(f64, f64)>,
    /// hA, W/K.
    pub ha_w_per_k: f64,
    /// Heat capacity m cp, J/K.
    pub heat_capacity_j_per_k: f64,
    /// Where hA and m cp came from.
    pub ha_source: String,
    /// One entry per HPPC log.
    pub temperatures: Vec<TemperatureReport>,
    /// Findings to check before using the parameters, one line each.
    pub warnings: Vec<String>,
}

/// Output of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// The cell-level parameter set in the `ess.json` format (plus `"model"`): [`Self::ess`]
    /// serialised, keys sorted (what `p2sim identify --out` writes).
    pub params: serde_json::Value,
    /// The same parameter set as the pack's parameter struct, ready for [`crate::Pack::new`].
    pub ess: EssParams,
    /// The per-temperature and per-SOC results.
    pub report: IdentifyReport,
}

// ---------------------------------------------------------------------------------------------
// Log preparation

/// A validated log with its discharged-charge series.
struct Prepared<'a> {
    name: String,
    log: &'a CellTest,
    /// Discharged charge since the first sample, Ah (gaps included when known).
    q: Vec<f64>,
    /// Indices `k` with `t[k] - t[k-1] > gap_s`.
    gaps: Vec<usize>,
    /// True when `q` came from the amp-hour counter.
    from_counter: bool,
    threshold: f64,
    /// Gap threshold of this log, s.
    gap_s: f64,
}

impl Prepared<'_> {
    /// The deepest discharged charge of the log, Ah.
    fn deepest_ah(&self) -> f64 {
        self.q.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }

    /// The lowest voltage of the log, V.
    fn lowest_v(&self) -> f64 {
        self.log
            .voltage_v
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

fn validate(name: &str, log: &CellTest) -> Result<(), IdentifyError> {
    let n = log.time_s.len();
    let cols: [(&'static str, Option<&Vec<f64>>); 6] = [
        ("time_s", Some(&log.time_s)),
        ("current_a", Some(&log.current_a)),
        ("voltage_v", Some(&log.voltage_v)),
        ("temp_c", Some(&log.temp_c)),
        ("ambient_c", log.ambient_c.as_ref()),
        ("ah", log.ah.as_ref()),
    ];
    if n < 10 {
        return Err(IdentifyError::TooShort {
            log: name.into(),
            len: n,
        });
    }
    for (column, c) in cols {
        let Some(c) = c else { continue };
        if c.len() != n {
            return Err(IdentifyError::Length {
                log: name.into(),
                column,
                len: c.len(),
                expected: n,
            });
        }
        if let Some(index) = c.iter().position(|v| !v.is_finite()) {
            return Err(IdentifyError::NonFinite {
                log: name.into(),
                column,
                index,
            });
        }
    }
    for k in 1..n {
        if log.time_s[k] < log.time_s[k - 1] {
            return Err(IdentifyError::NonIncreasingTime {
                log: name.into(),
                index: k,
                previous: log.time_s[k - 1],
                value: log.time_s[k],
            });
        }
    }
    Ok(())
}

fn prepare<'a>(
    name: String,
    log: &'a CellTest,
    opts: &IdentifyOptions,
) -> Result<Prepared<'a>, IdentifyError> {
    validate(&name, log)?;
    let n = log.time_s.len();
    let t = &log.time_s;
    let i = &log.current_a;
    let imax = i.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    let threshold = opts.pulse_threshold_a.unwrap_or((0.05 * imax).max(0.05));
    // A gap: an interval longer than gap_s and than 10 times the median interval (a C/20
    // log sampled every 60 s has no gaps).
    let mut dts: Vec<f64> = (1..n).map(|k| t[k] - t[k - 1]).collect();
    let gap_s = opts.gap_s.max(10.0 * median(&mut dts));
    let gaps: Vec<usize> = (1..n).filter(|&k| t[k] - t[k - 1] > gap_s).collect();
    // Integrated current (trapezoid), no charge over gaps.
    let mut qi = vec![0.0; n];
    for k in 1..n {
        let dt = t[k] - t[k - 1];
        let dq = if dt > gap_s {
            0.0
        } else {
            0.5 * (i[k] + i[k - 1]) * dt / 3600.0
        };
        qi[k] = qi[k - 1] + dq;
    }
    let mut from_counter = false;
    let mut q = qi.clone();
    if let Some(ah) = &log.ah {
        // Sign and scale of the counter from the steps that are not gaps.
        let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
        for k in 1..n {
            // Skip gaps and pulse edges (where the trapezoid misplaces the current step).
            if t[k] - t[k - 1] > gap_s || (i[k] - i[k - 1]).abs() > threshold {
                continue;
            }
            let x = qi[k] - qi[k - 1];
            let y = ah[k] - ah[k - 1];
            sxy += x * y;
            sxx += x * x;
            syy += y * y;
        }
        if sxx > 0.0 && syy > 0.0 {
            let slope = sxy / sxx;
            let corr = sxy / (sxx * syy).sqrt();
            if (0.8..=1.25).contains(&slope.abs()) && corr.abs() > 0.9 {
                let s = slope.signum();
                q = ah.iter().map(|a| (a - ah[0]) * s).collect();
                from_counter = true;
            }
        }
    }
    Ok(Prepared {
        name,
        log,
        q,
        gaps,
        gap_s,
        from_counter,
        threshold,
    })
}

// ---------------------------------------------------------------------------------------------
// Pulses

struct RawPulse {
    s: usize,
    e: usize,
}

fn find_pulses(p: &Prepared, opts: &IdentifyOptions) -> Vec<RawPulse> {
    let t = &p.log.time_s;
    let i = &p.log.current_a;
    let n = t.len();
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        if i[k].abs() <= p.threshold {
            k += 1;
            continue;
        }
        let s = k;
        let sign = i[k].signum();
        while k + 1 < n
            && i[k + 1].abs() > p.threshold
            && i[k + 1].signum() == sign
            && t[k + 1] - t[k] <= p.gap_s
        {
            k += 1;
        }
        let e = k;
        k += 1;
        let dur = t[e] - t[s];
        if s == 0 || e + 1 >= n || dur < opts.min_pulse_s || dur > opts.max_pulse_s {
            continue;
        }
        out.push(RawPulse { s, e });
    }
    out
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Time since the last pulse sample before `k` (counting gaps), s; infinite before the first.
fn rest_before(p: &Prepared, k: usize) -> f64 {
    let i = &p.log.current_a;
    let t = &p.log.time_s;
    let mut j = k;
    while j > 0 {
        j -= 1;
        if i[j].abs() > p.threshold {
            return t[k] - t[j];
        }
    }
    f64::INFINITY
}

/// Relaxed rest points (SOC %, V): the last sample before each pulse whose rest lasted at
/// least `min_rest_s`, and the first sample if the log starts at rest.
fn rest_points(
    p: &Prepared,
    soc: &[f64],
    pulses: &[RawPulse],
    opts: &IdentifyOptions,
) -> Vec<(f64, f64)> {
    let v = &p.log.voltage_v;
    let mut pts = Vec::new();
    for pu in pulses {
        let k = pu.s - 1;
        if p.log.current_a[k].abs() <= p.threshold && rest_before(p, k) >= opts.min_rest_s {
            pts.push((soc[k], v[k]));
        }
    }
    pts
}

// ---------------------------------------------------------------------------------------------
// Main entry

/// Identifies a cell parameter set from HPPC logs (one per temperature) and an optional slow
/// OCV test (C/20 discharge, then charge). See the module documentation for the method.
///
/// # Errors
/// [`IdentifyError`] for malformed logs (lengths, NaN, time going backwards), logs without
/// rest or with too few usable pulses, an unknown capacity, and invalid options.
pub fn identify(
    hppc: &[CellTest],
    ocv_test: Option<&CellTest>,
    opts: &IdentifyOptions,
) -> Result<Identified, IdentifyError> {
    if hppc.is_empty() {
        return Err(IdentifyError::NoHppc);
    }
    for (name, g) in [
        ("soc_grid", &opts.soc_grid),
        ("ocv_soc_grid", &opts.ocv_soc_grid),
    ] {
        if g.is_empty() || g.windows(2).any(|w| w[1] <= w[0]) || g.iter().any(|x| !x.is_finite()) {
            return Err(IdentifyError::Option(format!(
                "{name} must be non-empty, finite and strictly increasing"
            )));
        }
    }
    if opts.slow_polarization && opts.order != ModelKind::Rc2 {
        return Err(IdentifyError::Option(
            "slow_polarization adds a branch to the 2-RC: it needs order rc2".into(),
        ));
    }
    if opts.slow_polarization
        && opts.slow_window_s.partial_cmp(&opts.relaxation_window_s)
            != Some(std::cmp::Ordering::Greater)
    {
        return Err(IdentifyError::Option(
            "slow_window_s must exceed relaxation_window_s".into(),
        ));
    }
    if !(opts.relaxation_window_s > 0.0
        && opts.min_pulse_s >= 0.0
        && opts.max_pulse_s > opts.min_pulse_s)
    {
        return Err(IdentifyError::Option(
            "relaxation_window_s > 0 and max_pulse_s > min_pulse_s >= 0 needed".into(),
        ));
    }
    let mut warnings = Vec::new();
    let preps: Vec<Prepared> = hppc
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let name = if l.name.is_empty() {
                format!("HPPC log {}", k + 1)
            } else {
                format!("HPPC log {}", l.name)
            };
            prepare(name, l, opts)
        })
        .collect::<Result<_, _>>()?;
    let ocv_prep = match ocv_test {
        Some(l) => Some(prepare(
            if l.name.is_empty() {
                "OCV test".into()
            } else {
                format!("OCV test {}", l.name)
            },
            l,
            opts,
        )?),
        None => None,
    };

    // Capacity.
    let (capacity, capacity_source) = if let Some(c) = opts.capacity_ah {
        (
            c,
            "given (identify --capacity-ah, IdentifyOptions::capacity_ah)".to_string(),
        )
    } else if let Some(op) = &ocv_prep {
        let qmax = op.deepest_ah();
        // Both tests start full (their start SOCs): the slow discharge reaches at least the
        // charge the pulses under load did. Less is a test cut short.
        let q_hppc = preps
            .iter()
            .map(|p| p.deepest_ah() * (opts.ocv_start_soc_pct / opts.hppc_start_soc_pct.max(1e-9)))
            .fold(0.0f64, f64::max);
        if qmax < 0.95 * q_hppc {
            return Err(IdentifyError::OcvTruncated {
                log: op.name.clone(),
                ocv_ah: qmax,
                hppc_ah: q_hppc,
            });
        }
        let (v_ocv, v_hppc) = (
            op.lowest_v(),
            preps
                .iter()
                .map(Prepared::lowest_v)
                .fold(f64::INFINITY, f64::min),
        );
        if v_ocv > v_hppc + 0.2 {
            warnings.push(format!(
                "{}: its lowest voltage {v_ocv:.3} V lies {:.3} V above the HPPC test's lowest {v_hppc:.3} V: check that it reaches the discharge cut-off",
                op.name,
                v_ocv - v_hppc
            ));
        }
        let c = qmax / (opts.ocv_start_soc_pct / 100.0).max(1e-9);
        (
            c,
            format!(
                "OCV test: {qmax:.4} Ah discharged from {} % to its deepest point",
                opts.ocv_start_soc_pct
            ),
        )
    } else {
        let qmax = preps
            .iter()
            .map(Prepared::deepest_ah)
            .fold(f64::NEG_INFINITY, f64::max);
        warnings.push("capacity from the HPPC discharged charge: an underestimate (the HPPC stops at the voltage limit under load)".into());
        (qmax, "HPPC: largest discharged charge".to_string())
    };
    if !(capacity.is_finite() && capacity > 0.0) {
        return Err(IdentifyError::Capacity(capacity));
    }

    // OCV shape from the slow test.
    let shape: Option<Vec<f64>> = match &ocv_prep {
        Some(op) => Some(ocv_shape(op, capacity, opts)?),
        None => None,
    };
    let grid = &opts.ocv_soc_grid;

    // The anchor: the log nearest 25 degC; the OCV curve and the capacity belong to it.
    let anchor_log = preps
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let ta = mean(&a.1.log.temp_c);
            let tb = mean(&b.1.log.temp_c);
            (ta - 25.0).abs().total_cmp(&(tb - 25.0).abs())
        })
        .map(|x| x.0)
        .unwrap_or(0);
    let factors = available_capacity_factors(&preps, anchor_log, opts, &mut warnings);

    // SOC of the HPPC logs (counter or integral; re-anchored after gaps without a counter),
    // of the charge available at each log's temperature.
    let mut socs = Vec::new();
    let mut soc_sources = Vec::new();
    for (p, f) in preps.iter().zip(&factors) {
        let mut soc: Vec<f64> =
            p.q.iter()
                .map(|q| opts.hppc_start_soc_pct - 100.0 * q / (capacity * f))
                .collect();
        let src = if p.from_counter {
            "amp-hour counter (continuous across the gaps of the log)".to_string()
        } else if p.gaps.is_empty() {
            "integrated current (no gaps in the log)".to_string()
        } else if let Some(sh) = &shape {
            // Re-anchor after each gap on the OCV curve from the voltage after the gap.
            let n = soc.len();
            for (gi, &g) in p.gaps.iter().enumerate() {
                let end = p.gaps.get(gi + 1).copied().unwrap_or(n);
                if p.log.current_a[g].abs() > p.threshold {
                    continue;
                }
                let s_new = soc_from_ocv(grid, sh, p.log.voltage_v[g]);
                let d = s_new - soc[g];
                for s in soc.iter_mut().take(end).skip(g) {
                    *s += d;
                }
            }
            warnings.push(format!(
                "{}: no amp-hour counter and {} time gaps: SOC re-anchored after each gap on the OCV of the rest voltage",
                p.name,
                p.gaps.len()
            ));
            "integrated current, re-anchored on the OCV curve after each gap".to_string()
        } else {
            warnings.push(format!(
                "{}: no amp-hour counter, {} time gaps of unknown charge and no OCV test: SOC held across the gaps (likely wrong)",
                p.name,
                p.gaps.len()
            ));
            "integrated current, held across gaps".to_string()
        };
        socs.push(soc);
        soc_sources.push(src);
    }

    // Pulses and rest points.
    let raw: Vec<Vec<RawPulse>> = preps.iter().map(|p| find_pulses(p, opts)).collect();
    for (p, r) in preps.iter().zip(&raw) {
        if r.is_empty() {
            let any_rest = p.log.current_a.iter().any(|c| c.abs() <= p.threshold);
            if !any_rest {
                return Err(IdentifyError::NoRest {
                    log: p.name.clone(),
                    threshold_a: p.threshold,
                });
            }
        }
    }
    let rests = rest_points(
        &preps[anchor_log],
        &socs[anchor_log],
        &raw[anchor_log],
        opts,
    );

    // OCV table values.
    let (mut ocv_v, ocv_used) = build_ocv(
        shape.as_deref(),
        &rests,
        grid,
        opts.ocv_method,
        &mut warnings,
    );
    make_increasing(&mut ocv_v, 1e-4);

    // Per-pulse fits.
    let mut temps = Vec::new();
    for (li, (p, rp)) in preps.iter().zip(&raw).enumerate() {
        let soc = &socs[li];
        let mut pulses = Vec::new();
        for pu in rp {
            if let Some(r) = analyse_pulse(p, soc, pu, grid, &ocv_v, capacity, opts) {
                pulses.push(r);
            }
        }
        let fitted = pulses.iter().filter(|r| r.rc1.is_some()).count();
        if fitted < opts.min_pulses {
            if !p.log.current_a.iter().any(|c| c.abs() <= p.threshold) {
                return Err(IdentifyError::NoRest {
                    log: p.name.clone(),
                    threshold_a: p.threshold,
                });
            }
            return Err(IdentifyError::NotEnoughPulses {
                log: p.name.clone(),
                found: fitted,
                needed: opts.min_pulses,
                min_relaxation_s: opts.min_relaxation_s,
            });
        }
        let k_rate = if opts.rate_polarization {
            rate_polarization_k(&pulses, opts.order, capacity)
        } else {
            0.0
        };
        let points = aggregate(&pulses, opts.rc1_method, k_rate / capacity);
        let temp_c = mean(&pulses.iter().map(|r| r.temp_c).collect::<Vec<_>>());
        let start_soc_from_ocv_pct = soc_from_ocv(grid, &ocv_v, p.log.voltage_v[0]);
        if (start_soc_from_ocv_pct - opts.hppc_start_soc_pct).abs() > 5.0 {
            warnings.push(format!(
                "{}: the first voltage {:.4} V means {:.1} % SOC on the OCV curve, the log is assumed to start at {} %",
                p.name, p.log.voltage_v[0], start_soc_from_ocv_pct, opts.hppc_start_soc_pct
            ));
        }
        temps.push(TemperatureReport {
            log_index: li,
            temp_c,
            soc_source: soc_sources[li].clone(),
            final_soc_pct: soc[soc.len() - 1],
            available_capacity_factor: factors[li],
            rate_polarization_per_c: k_rate,
            start_soc_from_ocv_pct,
            points,
            pulses,
        });
    }

    // Thermal.
    let (mcp, ha, ha_source) = fit_thermal(&preps, &socs, grid, &ocv_v, opts, &mut warnings);

    // The OCV at the other temperatures, from their relaxed rests.
    let at_temps: Vec<(f64, Vec<(f64, f64)>)> = (0..preps.len())
        .filter(|&li| li != anchor_log)
        .map(|li| {
            (
                temps[li].temp_c,
                rest_points(&preps[li], &socs[li], &raw[li], opts),
            )
        })
        .collect();
    let ocv_temperature_offset = ocv_temperature_offset(
        temps[anchor_log].temp_c,
        &at_temps,
        grid,
        &ocv_v,
        &mut warnings,
    )?;

    let mut ess = build_params(&temps, grid, &ocv_v, capacity, ha, opts, &ocv_used)?;
    ess.ocv_temperature_offset = ocv_temperature_offset;
    ess.capacity_temperature_scale =
        over_temperature(&temps, "-", |t| t.available_capacity_factor, 1.0)?;
    ess.rate_polarization_per_c =
        over_temperature(&temps, "h", |t| t.rate_polarization_per_c, 0.0)?;
    if ess.thermal.mass_kg > 0.0 && mcp.is_finite() && mcp > 0.0 {
        ess.thermal.specific_heat_j_per_kg_k = round_sig(mcp / ess.thermal.mass_kg, 4);
    }
    let params = serde_json::to_value(&ess).map_err(|e| IdentifyError::Table(e.to_string()))?;
    let report = IdentifyReport {
        capacity_ah: capacity,
        capacity_source,
        ocv_method: ocv_used,
        rest_points: rests,
        ha_w_per_k: ha,
        heat_capacity_j_per_k: mcp,
        ha_source,
        temperatures: temps,
        warnings,
    };
    Ok(Identified {
        params,
        ess,
        report,
    })
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// SOC (%) at which the OCV table reaches `v` (clamped to the grid).
fn soc_from_ocv(grid: &[f64], ocv_v: &[f64], v: f64) -> f64 {
    let mut ys = ocv_v.to_vec();
    make_increasing(&mut ys, 1e-9);
    interp(&ys, grid, v)
}

/// The C/20 branch average on the OCV grid.
fn ocv_shape(
    op: &Prepared,
    capacity: f64,
    opts: &IdentifyOptions,
) -> Result<Vec<f64>, IdentifyError> {
    let log = op.log;
    let n = log.time_s.len();
    // Branches split at the deepest point.
    let kmax = (0..n)
        .max_by(|&a, &b| op.q[a].total_cmp(&op.q[b]))
        .unwrap_or(0);
    let imin = 0.2 * log.current_a.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    let soc = |k: usize| opts.ocv_start_soc_pct - 100.0 * op.q[k] / capacity;
    let dis: Vec<(f64, f64)> = (0..=kmax)
        .filter(|&k| log.current_a[k] > imin)
        .map(|k| (soc(k), log.voltage_v[k]))
        .collect();
    let chg: Vec<(f64, f64)> = (kmax..n)
        .filter(|&k| log.current_a[k] < -imin)
        .map(|k| (soc(k), log.voltage_v[k]))
        .collect();
    if dis.len() < 2 {
        return Err(IdentifyError::OcvNoDischarge);
    }
    Ok(branch_average(&dis, &chg, &opts.ocv_soc_grid))
}

fn build_ocv(
    shape: Option<&[f64]>,
    rests: &[(f64, f64)],
    grid: &[f64],
    method: OcvMethod,
    warnings: &mut Vec<String>,
) -> (Vec<f64>, String) {
    let rest_curve = || {
        let (x, y) = sort_merge(rests.to_vec(), 1.0);
        grid.iter()
            .map(|&s| interp_extend(&x, &y, s))
            .collect::<Vec<f64>>()
    };
    match (method, shape) {
        (OcvMethod::HppcRest, _)
        | (OcvMethod::HppcAnchored, None)
        | (OcvMethod::BranchAverage, None) => {
            if shape.is_none() && method != OcvMethod::HppcRest {
                warnings.push("no OCV test: OCV from the relaxed HPPC rest voltages only".into());
            }
            (rest_curve(), "hppc_rest".into())
        }
        (OcvMethod::BranchAverage, Some(sh)) => (sh.to_vec(), "branch_average".into()),
        (OcvMethod::HppcAnchored, Some(sh)) => {
            if rests.len() < 2 {
                warnings.push("fewer than 2 relaxed HPPC rests: OCV = C/20 branch average".into());
                return (sh.to_vec(), "branch_average".into());
            }
            // Offsets rest - shape, merged per SOC point (3 % wide).
            let d: Vec<(f64, f64)> = rests
                .iter()
                .map(|&(s, v)| (s, v - interp(grid, sh, s)))
                .collect();
            let (dx, dy) = sort_merge(d, 3.0);
            (
                grid.iter()
                    .zip(sh)
                    .map(|(&s, &v)| v + interp(&dx, &dy, s))
                    .collect(),
                "hppc_anchored".into(),
            )
        }
    }
}

/// The OCV's offset over (SOC on the OCV grid, temperature): 0 at the reference temperature
/// `t_ref` (the log the OCV curve is anchored to); at each other log's temperature (`logs`:
/// its temperature and relaxed rest points), its rest
/// voltages less the reference OCV, merged per SOC point (3 % wide) and interpolated over the
/// SOC range its rests cover (held beyond it). Logs within 1 degC of the reference or of each
/// other, or with fewer than two rests, add no temperature. `None` when no other temperature
/// is left.
fn ocv_temperature_offset(
    t_ref: f64,
    logs: &[(f64, Vec<(f64, f64)>)],
    grid: &[f64],
    ocv_v: &[f64],
    warnings: &mut Vec<String>,
) -> Result<Option<Table2D>, IdentifyError> {
    let mut cols: Vec<(f64, Vec<f64>)> = vec![(t_ref, vec![0.0; grid.len()])];
    for (t, rests) in logs {
        if rests.len() < 2 || cols.iter().any(|(c, _)| (c - t).abs() < 1.0) {
            continue;
        }
        let d: Vec<(f64, f64)> = rests
            .iter()
            .map(|&(s, v)| (s, v - interp(grid, ocv_v, s)))
            .collect();
        let (x, y) = sort_merge(d, 3.0);
        if x.len() < 2 {
            continue;
        }
        cols.push((
            *t,
            grid.iter()
                .map(|&s| round_sig(interp(&x, &y, s), 5))
                .collect(),
        ));
    }
    if cols.len() < 2 {
        return Ok(None);
    }
    cols.sort_by(|a, b| a.0.total_cmp(&b.0));
    let largest = cols
        .iter()
        .flat_map(|(_, v)| v.iter())
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    warnings.push(format!(
        "OCV over temperature from the relaxed rests at {} degC (offsets to the {:.1} degC curve up to {:.1} mV)",
        cols.iter()
            .map(|(t, _)| format!("{t:.1}"))
            .collect::<Vec<_>>()
            .join(", "),
        t_ref,
        1000.0 * largest
    ));
    let t_axis: Vec<f64> = cols.iter().map(|(t, _)| round_sig(*t, 4)).collect();
    let rows: Vec<Vec<f64>> = (0..grid.len())
        .map(|i| cols.iter().map(|(_, v)| v[i]).collect())
        .collect();
    table2("V", grid, &t_axis, rows).map(Some)
}

/// The charge each HPPC log gives from full down to the discharge cut-off, over the anchor
/// log's (1 for the anchor). A log whose lowest voltage lies more than 0.1 V above the anchor's
/// did not reach the same cut-off and keeps 1, as do all logs when the option is off.
fn available_capacity_factors(
    preps: &[Prepared],
    anchor: usize,
    opts: &IdentifyOptions,
    warnings: &mut Vec<String>,
) -> Vec<f64> {
    if !opts.capacity_over_temperature || preps.len() < 2 {
        return vec![1.0; preps.len()];
    }
    let q_ref = preps[anchor].deepest_ah();
    let v_ref = preps[anchor].lowest_v();
    preps
        .iter()
        .enumerate()
        .map(|(li, p)| {
            if li == anchor {
                return 1.0;
            }
            if p.lowest_v() > v_ref + 0.1 || q_ref.is_nan() || q_ref <= 0.0 {
                warnings.push(format!(
                    "{}: its lowest voltage {:.3} V lies above the cut-off {:.3} V the anchor log reaches: its temperature keeps the whole capacity",
                    p.name,
                    p.lowest_v(),
                    v_ref
                ));
                return 1.0;
            }
            round_sig(p.deepest_ah() / q_ref, 4)
        })
        .collect()
}

/// A table over the logs' temperatures of one value per log (`value`; logs within 1 degC of an
/// earlier one add nothing); `None` with one temperature or when every value is `neutral`.
fn over_temperature(
    temps: &[TemperatureReport],
    unit: &str,
    value: impl Fn(&TemperatureReport) -> f64,
    neutral: f64,
) -> Result<Option<Table1D>, IdentifyError> {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for t in temps {
        if !pts.iter().any(|(c, _)| (c - t.temp_c).abs() < 1.0) {
            pts.push((round_sig(t.temp_c, 4), value(t)));
        }
    }
    if pts.iter().all(|(_, f)| *f == neutral) {
        return Ok(None);
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    Table1D::with_names(
        "cell_temp",
        "degC",
        unit,
        pts.iter().map(|p| p.0).collect(),
        pts.iter().map(|p| p.1).collect(),
    )
    .map(Some)
    .map_err(|e| IdentifyError::Table(e.to_string()))
}

/// Pulses grouped into SOC points: a new point starts when the SOC has moved more than 3 %
/// from the first pulse of the point.
fn soc_groups(pulses: &[PulseResult]) -> Vec<Vec<&PulseResult>> {
    let mut groups: Vec<Vec<&PulseResult>> = Vec::new();
    for pr in pulses {
        match groups.last_mut() {
            Some(g) if (g[0].soc_pct - pr.soc_pct).abs() <= 3.0 => g.push(pr),
            _ => groups.push(vec![pr]),
        }
    }
    groups
}

/// The polarisation resistance of a pulse's fit of `order`, ohm (`R1`, or `R1 + R2`).
fn polarisation_ohm(p: &PulseResult, order: ModelKind) -> Option<f64> {
    let r = match order {
        ModelKind::Rc1 => p.rc1.map(|f| f.0),
        ModelKind::Rc2 => p.rc2.map(|f| f.0 + f.2),
    }?;
    (r.is_finite() && r > 0.0).then_some(r)
}

/// The rate-polarisation `k` (h, per C-rate) of one log: the SOC points whose pulses span
/// currents of at least 1:3 give `ln R_j = ln R_point + ln(asinh(x_j) / x_j)`,
/// `x_j = k I_j / Q`; `k` minimises the squared log residuals over them (a log grid on
/// 0.001-5 h, then a golden section). 0 when no point spans the currents, when `k`
/// explains less than 20 % of the spread the constant resistances leave, or when it changes
/// the resistance at the largest pulse by less than 2 % (fit noise, not a rate term).
fn rate_polarization_k(pulses: &[PulseResult], order: ModelKind, capacity_ah: f64) -> f64 {
    let sets: Vec<Vec<(f64, f64)>> = soc_groups(pulses)
        .iter()
        .map(|g| {
            g.iter()
                .filter_map(|p| {
                    Some((
                        p.current_a.abs() / capacity_ah,
                        polarisation_ohm(p, order)?.ln(),
                    ))
                })
                .filter(|(c, _)| *c > 1e-4)
                .collect::<Vec<_>>()
        })
        .filter(|v| {
            let lo = v.iter().map(|x| x.0).fold(f64::INFINITY, f64::min);
            let hi = v.iter().map(|x| x.0).fold(0.0, f64::max);
            v.len() >= 3 && hi >= 3.0 * lo
        })
        .collect();
    if sets.is_empty() {
        return 0.0;
    }
    let cost = |k: f64| {
        sets.iter()
            .map(|v| {
                let y: Vec<f64> = v
                    .iter()
                    .map(|(i, lr)| lr - crate::cell::rate_factor(k * i).ln())
                    .collect();
                let m = mean(&y);
                y.iter().map(|x| (x - m) * (x - m)).sum::<f64>()
            })
            .sum::<f64>()
    };
    let grid: Vec<f64> = (0..=80)
        .map(|j| 1e-3 * 5000.0_f64.powf(j as f64 / 80.0))
        .collect();
    let best = grid
        .iter()
        .copied()
        .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
        .unwrap_or(0.0);
    let step = 5000.0_f64.powf(1.0 / 80.0);
    let k = golden(cost, best / step, best * step);
    let c_max = sets
        .iter()
        .flat_map(|v| v.iter().map(|x| x.0))
        .fold(0.0, f64::max);
    if cost(k) > 0.8 * cost(0.0) || crate::cell::rate_factor(k * c_max) > 0.98 {
        return 0.0;
    }
    round_sig(k, 4)
}

fn analyse_pulse(
    p: &Prepared,
    soc: &[f64],
    pu: &RawPulse,
    grid: &[f64],
    ocv_v: &[f64],
    capacity: f64,
    opts: &IdentifyOptions,
) -> Option<PulseResult> {
    let t = &p.log.time_s;
    let i = &p.log.current_a;
    let v = &p.log.voltage_v;
    let (s, e) = (pu.s, pu.e);
    // Leading edge: rest sample s-1, first pulse sample s.
    if i[s - 1].abs() > p.threshold || i[e + 1].abs() > p.threshold {
        return None;
    }
    let r0_start = if t[s] - t[s - 1] <= opts.max_edge_dt_s {
        (v[s - 1] - v[s]) / (i[s] - i[s - 1])
    } else {
        f64::NAN
    };
    let r0_end = if t[e + 1] - t[e] <= opts.max_edge_dt_s {
        (v[e + 1] - v[e]) / (i[e] - i[e + 1])
    } else {
        f64::NAN
    };
    let r0 = match (
        r0_start.is_finite() && r0_start > 0.0,
        r0_end.is_finite() && r0_end > 0.0,
    ) {
        (true, true) => 0.5 * (r0_start + r0_end),
        (true, false) => r0_start,
        (false, true) => r0_end,
        _ => return None,
    };
    let i_mean = mean(&i[s..=e]);
    let t_pulse = t[e] - t[s];
    let soc_mid = 0.5 * (soc[s] + soc[e]);
    let temp = mean(&p.log.temp_c[s..=e]);
    // Relaxation end: next pulse sample, a gap, or the window.
    let relaxation_end = |window_s: f64| {
        let n = t.len();
        let mut r = e + 1;
        while r + 1 < n
            && i[r + 1].abs() <= p.threshold
            && t[r + 1] - t[r] <= p.gap_s
            && t[r + 1] - t[e + 1] <= window_s
        {
            r += 1;
        }
        r
    };
    let r = relaxation_end(opts.relaxation_window_s);
    let mut res = PulseResult {
        t_start_s: t[s],
        duration_s: t_pulse,
        current_a: i_mean,
        soc_pct: soc_mid,
        temp_c: temp,
        r0_start_ohm: r0_start,
        r0_end_ohm: r0_end,
        r0_ohm: r0,
        rc1: None,
        rc2: None,
        slow: None,
        rc1_r0_ohm: r0,
        rc1_wrmse_mv: f64::NAN,
    };
    if t[r] - t[e + 1] < opts.min_relaxation_s {
        return Some(res);
    }
    let win = fit_window(p, s, e, r, opts.weighting);
    // OCV slope at the pulse, V per Ah discharged.
    let ds = 1.0;
    let slope =
        (interp(grid, ocv_v, soc_mid + ds) - interp(grid, ocv_v, soc_mid - ds)) / (2.0 * ds);
    let k_ocv = slope * 100.0 / capacity;
    // Both fits cover the pulse and its relaxation: a relaxation-only 1-RC fit gives a longer
    // tau1 but a worse fit of the pulse and no better replay.
    let free_r0 = opts.rc1_method == Rc1Method::FitR0;
    if let Some(f) = fit_rc(&win, r0, k_ocv, 1, i_mean, t_pulse, free_r0) {
        res.rc1 = Some((f.r[0], f.tau[0], 1e3 * f.rmse_v));
        res.rc1_r0_ohm = f.r0;
        res.rc1_wrmse_mv = 1e3 * f.wrmse_v;
    }
    if let Some(f) = fit_rc(&win, r0, k_ocv, 2, i_mean, t_pulse, false) {
        res.rc2 = Some((f.r[0], f.tau[0], f.r[1], f.tau[1], 1e3 * f.rmse_v));
    }
    if opts.slow_polarization {
        // The whole rest (up to slow_window_s) and one branch more than the 2-RC.
        let long = fit_window(p, s, e, relaxation_end(opts.slow_window_s), opts.weighting);
        if let Some(f) = fit_rc(&long, r0, k_ocv, 3, i_mean, t_pulse, false) {
            res.slow = Some(f.r.iter().copied().zip(f.tau.iter().copied()).collect());
        }
    }
    Some(res)
}

/// The fit window of the pulse `s..=e` with its relaxation up to sample `r`, with residual
/// weights per [`FitWeighting`] normalised to a mean square of 1.
fn fit_window(p: &Prepared, s: usize, e: usize, r: usize, weighting: FitWeighting) -> Window {
    let t = &p.log.time_s;
    let i = &p.log.current_a;
    let v = &p.log.voltage_v;
    let idx = s - 1..=r;
    let t0 = t[s - 1];
    let q0 = p.q[s - 1];
    let wt: Vec<f64> = idx.clone().map(|k| t[k] - t0).collect();
    let m = wt.len();
    let mut w = vec![0.0; m];
    match weighting {
        FitWeighting::Time => {
            for k in 0..m {
                let a = if k > 0 { wt[k] - wt[k - 1] } else { 0.0 };
                let b = if k + 1 < m { wt[k + 1] - wt[k] } else { 0.0 };
                w[k] = (0.5 * (a + b)).max(1e-3);
            }
        }
        FitWeighting::LogTime => {
            // d(ln tau) ~ (time share of the sample) / tau, tau the time since the segment's
            // edge (pulse samples: since the last rest sample; relaxation samples: since the
            // last pulse sample). The rest sample before the pulse weighs as the first pulse
            // sample.
            let k_off = e + 1 - (s - 1);
            for k in 1..m {
                let (edge, first, last) = if k >= k_off {
                    (wt[k_off - 1], k_off, m - 1)
                } else {
                    (wt[0], 1, k_off - 1)
                };
                let a = if k > first {
                    wt[k] - wt[k - 1]
                } else {
                    wt[k] - edge
                };
                let b = if k < last { wt[k + 1] - wt[k] } else { 0.0 };
                let share = if k > first {
                    0.5 * (a + b)
                } else {
                    a + 0.5 * b
                };
                w[k] = share / (wt[k] - edge).max(1e-3);
            }
            w[0] = w[1];
        }
    }
    let tot: f64 = w.iter().sum();
    let w: Vec<f64> = w.iter().map(|x| (x * m as f64 / tot).sqrt()).collect();
    Window {
        t: wt,
        i: i[idx.clone()].to_vec(),
        v: v[idx.clone()].to_vec(),
        q: idx.clone().map(|k| p.q[k] - q0).collect(),
        w,
    }
}

/// `k_per_a`: the rate-polarisation `k` over the capacity, 1/A.
fn aggregate(pulses: &[PulseResult], method: Rc1Method, k_per_a: f64) -> Vec<SocPoint> {
    let groups = soc_groups(pulses);
    // The branch resistances at a small current: each pulse's over asinh(k I) / (k I).
    let small = |p: &PulseResult, r: f64| r / crate::cell::rate_factor(k_per_a * p.current_a);
    let mut pts: Vec<SocPoint> = groups
        .iter()
        .filter_map(|g| {
            let fitted: Vec<&&PulseResult> = g
                .iter()
                .filter(|p| p.rc1.is_some() && p.rc2.is_some())
                .collect();
            if fitted.is_empty() {
                return None;
            }
            let med = |f: &dyn Fn(&PulseResult) -> f64, all: bool| {
                let mut v: Vec<f64> = if all {
                    g.iter().map(|p| f(p)).collect()
                } else {
                    fitted.iter().map(|p| f(p)).collect()
                };
                median(&mut v)
            };
            let rc1 = |p: &PulseResult| p.rc1.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
            let rc2 = |p: &PulseResult| {
                p.rc2
                    .unwrap_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN))
            };
            let (rc1_r0, r1, tau1) = match method {
                Rc1Method::EdgeR0 | Rc1Method::FitR0 => (
                    med(&|p| p.rc1_r0_ohm, false),
                    med(&|p| small(p, rc1(p).0), false),
                    med(&|p| rc1(p).1, false),
                ),
                Rc1Method::Reduced2Rc => (
                    med(&|p| p.r0_ohm + rc2(p).0, false),
                    med(&|p| rc2(p).2, false),
                    med(&|p| rc2(p).3, false),
                ),
            };
            // With slow-branch fits the branches come from the 3-RC fits: (R, tau) of branch j.
            let with_slow: Vec<&&PulseResult> = fitted
                .iter()
                .copied()
                .filter(|p| p.slow.is_some())
                .collect();
            let slow_med = |j: usize, tau: bool| {
                let mut v: Vec<f64> = with_slow
                    .iter()
                    .map(|p| {
                        let b = p.slow.as_ref().map_or((f64::NAN, f64::NAN), |s| s[j]);
                        if tau {
                            b.1
                        } else {
                            small(p, b.0)
                        }
                    })
                    .collect();
                median(&mut v)
            };
            let has_slow = !with_slow.is_empty();
            let pick = |slow_j: usize, tau: bool, plain: f64| {
                if has_slow {
                    slow_med(slow_j, tau)
                } else {
                    plain
                }
            };
            Some(SocPoint {
                soc_pct: mean(&g.iter().map(|p| p.soc_pct).collect::<Vec<_>>()),
                temp_c: mean(&g.iter().map(|p| p.temp_c).collect::<Vec<_>>()),
                n_pulses: g.len(),
                n_fitted: fitted.len(),
                r0_ohm: med(&|p| p.r0_ohm, true),
                rc1_r0_ohm: rc1_r0,
                r1_ohm: r1,
                tau1_s: tau1,
                c1_f: tau1 / r1,
                rmse_rc1_mv: med(&|p| rc1(p).2, false),
                dp_r1_ohm: pick(0, false, med(&|p| small(p, rc2(p).0), false)),
                dp_tau1_s: pick(0, true, med(&|p| rc2(p).1, false)),
                dp_r2_ohm: pick(1, false, med(&|p| small(p, rc2(p).2), false)),
                dp_tau2_s: pick(1, true, med(&|p| rc2(p).3, false)),
                rmse_rc2_mv: med(&|p| rc2(p).4, false),
                slow_r_ohm: pick(2, false, f64::NAN),
                slow_tau_s: pick(2, true, f64::NAN),
            })
        })
        .collect();
    pts.sort_by(|a, b| a.soc_pct.total_cmp(&b.soc_pct));
    pts
}

/// The minimum of `f` on `[lo, hi]` by golden-section search (40 steps).
fn golden(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let g = 0.5 * (5.0_f64.sqrt() - 1.0);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let mut f1 = f(x1);
    let mut f2 = f(x2);
    for _ in 0..40 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
    }
    0.5 * (lo + hi)
}

/// Range of the fitted heat capacity `m cp`, as factors of the default's.
const MCP_RANGE: (f64, f64) = (0.2, 10.0);

/// Rounds of the alternating search over hA and `m cp`.
const THERMAL_ROUNDS: usize = 4;

/// Fits the lumped model `m cp dT/dt = i (OCV - v) - hA (T - T_amb)` to the cell temperature
/// of the HPPC logs (the model starting from the measured temperature again after each
/// gap): hA and the heat capacity `m cp`, by alternating golden-section searches on their
/// logarithms (hA alone with `fit_mcp` false). A value that lands at a bound of its range is not trusted:
/// the default is kept, with a warning. Returns (`m cp` J/K, hA W/K, where they came from).
fn fit_thermal(
    preps: &[Prepared],
    socs: &[Vec<f64>],
    grid: &[f64],
    ocv_v: &[f64],
    opts: &IdentifyOptions,
    warnings: &mut Vec<String>,
) -> (f64, f64, String) {
    let th = &opts.thermal;
    let mcp0 = th.mass_kg * th.specific_heat_j_per_kg_k;
    let default = (
        mcp0,
        th.default_ha_w_per_k,
        "default (ThermalDefaults::default_ha_w_per_k, m cp = mass_kg specific_heat)".to_string(),
    );
    if !th.fit_ha || mcp0.is_nan() || mcp0 <= 0.0 {
        return default;
    }
    // Ambient: logged (offset so that the first, resting sample is in equilibrium) or the
    // first cell temperature.
    let amb: Vec<Vec<f64>> = preps
        .iter()
        .map(|p| {
            let t0 = p.log.temp_c[0];
            match &p.log.ambient_c {
                Some(a) => a.iter().map(|x| x + (t0 - a[0])).collect(),
                None => vec![t0; p.log.temp_c.len()],
            }
        })
        .collect();
    let rise = preps
        .iter()
        .zip(&amb)
        .map(|(p, a)| {
            p.log
                .temp_c
                .iter()
                .zip(a)
                .fold(0.0_f64, |m, (t, a)| m.max(t - a))
        })
        .fold(0.0_f64, f64::max);
    if rise < 0.3 {
        warnings.push(format!(
            "cell temperature rises only {rise:.2} K: hA not fitted, default used"
        ));
        return default;
    }
    // The heat of each sample, i (OCV - v), once.
    let heat: Vec<Vec<f64>> = preps
        .iter()
        .zip(socs)
        .map(|(p, soc)| {
            let l = p.log;
            (0..l.time_s.len())
                .map(|k| l.current_a[k] * (interp(grid, ocv_v, soc[k]) - l.voltage_v[k]))
                .collect()
        })
        .collect();
    let cost = |mcp: f64, ha: f64| -> f64 {
        let mut s = 0.0;
        for ((p, q), a) in preps.iter().zip(&heat).zip(&amb) {
            let l = p.log;
            let mut tc = l.temp_c[0];
            for k in 1..l.time_s.len() {
                let dt = l.time_s[k] - l.time_s[k - 1];
                if dt > p.gap_s {
                    tc = l.temp_c[k];
                    continue;
                }
                // Exact step for constant heat and ambient.
                let tinf = a[k] + q[k] / ha;
                tc = tinf + (tc - tinf) * (-dt * ha / mcp).exp();
                s += (tc - l.temp_c[k]).powi(2) * dt;
            }
        }
        s
    };
    let (ha_lo, ha_hi) = ((1e-3_f64).ln(), (2.0_f64).ln());
    let (mcp_lo, mcp_hi) = ((mcp0 * MCP_RANGE.0).ln(), (mcp0 * MCP_RANGE.1).ln());
    let mut mcp = mcp0;
    let mut ha = golden(|x| cost(mcp, x.exp()), ha_lo, ha_hi).exp();
    if th.fit_mcp {
        for _ in 0..THERMAL_ROUNDS {
            mcp = golden(|x| cost(x.exp(), ha), mcp_lo, mcp_hi).exp();
            ha = golden(|x| cost(mcp, x.exp()), ha_lo, ha_hi).exp();
        }
    }
    let near = |x: f64, lo: f64, hi: f64| x.ln() < lo + 0.01 || x.ln() > hi - 0.01;
    if near(ha, ha_lo, ha_hi) {
        warnings.push(format!("hA fit at its bound ({ha:.4} W/K): default used"));
        return default;
    }
    if th.fit_mcp && near(mcp, mcp_lo, mcp_hi) {
        warnings.push(format!(
            "m cp fit at its bound ({mcp:.1} J/K): the default {mcp0:.1} J/K kept, hA refitted"
        ));
        let ha = golden(|x| cost(mcp0, x.exp()), ha_lo, ha_hi).exp();
        return (
            mcp0,
            ha,
            format!("hA fitted to the HPPC cell temperature (m cp = {mcp0:.2} J/K, the default)"),
        );
    }
    let what = if th.fit_mcp {
        format!("hA and m cp ({mcp:.2} J/K) fitted to the HPPC cell temperature (heat i (OCV - v))")
    } else {
        format!("fitted to the HPPC cell temperature (m cp = {mcp:.2} J/K, heat i (OCV - v))")
    };
    (mcp, ha, what)
}

fn table2(
    name_unit: &str,
    soc: &[f64],
    temps: &[f64],
    rows: Vec<Vec<f64>>,
) -> Result<Table2D, IdentifyError> {
    Table2D::with_names(
        ["soc", "cell_temp"],
        ["%", "degC"],
        name_unit,
        soc.to_vec(),
        temps.to_vec(),
        rows,
    )
    .map_err(|e| IdentifyError::Table(e.to_string()))
}

fn build_params(
    temps: &[TemperatureReport],
    ocv_grid: &[f64],
    ocv_v: &[f64],
    capacity: f64,
    ha: f64,
    opts: &IdentifyOptions,
    ocv_used: &str,
) -> Result<EssParams, IdentifyError> {
    // Temperature axis: logs sorted by temperature, those within 1 degC merged.
    let mut order: Vec<usize> = (0..temps.len()).collect();
    order.sort_by(|&a, &b| temps[a].temp_c.total_cmp(&temps[b].temp_c));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for k in order {
        match groups.last_mut() {
            Some(g) if (temps[k].temp_c - temps[g[0]].temp_c).abs() < 1.0 => g.push(k),
            _ => groups.push(vec![k]),
        }
    }
    let t_axis: Vec<f64> = groups
        .iter()
        .map(|g| {
            (mean(&g.iter().map(|&k| temps[k].temp_c).collect::<Vec<_>>()) * 10.0).round() / 10.0
        })
        .collect();
    let soc = &opts.soc_grid;
    // value(soc, group) for one quantity.
    let column = |f: &dyn Fn(&SocPoint) -> f64, g: &[usize]| -> Vec<f64> {
        soc.iter()
            .map(|&s| {
                let vals: Vec<f64> = g
                    .iter()
                    .map(|&k| {
                        let pts = &temps[k].points;
                        let xs: Vec<f64> = pts.iter().map(|p| p.soc_pct).collect();
                        let ys: Vec<f64> = pts.iter().map(f).collect();
                        interp(&xs, &ys, s)
                    })
                    .collect();
                mean(&vals)
            })
            .collect()
    };
    let table = |f: &dyn Fn(&SocPoint) -> f64| -> Vec<Vec<f64>> {
        let cols: Vec<Vec<f64>> = groups.iter().map(|g| column(f, g)).collect();
        (0..soc.len())
            .map(|i| cols.iter().map(|c| round_sig(c[i], 6)).collect())
            .collect()
    };
    // The series resistance and 1-RC tables of the written model: the rc1 file carries the
    // 1-RC's own R0 (see Rc1Method); the rc2 file the edge R0 of the 2-RC, with as its 1-RC
    // companion the moment-matched reduction of the 2-RC (same DC resistance R1 + R2 and
    // first moment R1 tau1 + R2 tau2), consistent with that R0.
    let (r0, r1, c1) = match opts.order {
        ModelKind::Rc1 => (
            table(&|p| p.rc1_r0_ohm),
            table(&|p| p.r1_ohm),
            table(&|p| p.tau1_s / p.r1_ohm),
        ),
        ModelKind::Rc2 => {
            let rdc = |p: &SocPoint| p.dp_r1_ohm + p.dp_r2_ohm;
            let elmore =
                |p: &SocPoint| (p.dp_r1_ohm * p.dp_tau1_s + p.dp_r2_ohm * p.dp_tau2_s) / rdc(p);
            (
                table(&|p| p.r0_ohm),
                table(&rdc),
                table(&|p| elmore(p) / rdc(p)),
            )
        }
    };
    // The 2-RC tables belong with the edge R0: written unless the rc1 file carries another R0.
    let write_dual = opts.order == ModelKind::Rc2 || opts.rc1_method == Rc1Method::EdgeR0;
    let dr1 = table(&|p| p.dp_r1_ohm);
    let dc1 = table(&|p| p.dp_tau1_s / p.dp_r1_ohm);
    let dr2 = table(&|p| p.dp_r2_ohm);
    let dc2 = table(&|p| p.dp_tau2_s / p.dp_r2_ohm);
    let slow_written = opts.slow_polarization
        && temps
            .iter()
            .all(|t| !t.points.is_empty() && t.points.iter().all(|p| p.slow_r_ohm.is_finite()));
    let slow = if slow_written {
        Some(SlowPolarizationParams {
            description: Some(
                "slow branch of the 3-RC fit over each pulse's whole rest (with dual_polarization from the same fit)"
                    .into(),
            ),
            r: table2("ohm", soc, &t_axis, table(&|p| p.slow_r_ohm))?,
            c: table2(
                "F",
                soc,
                &t_axis,
                table(&|p| p.slow_tau_s / p.slow_r_ohm),
            )?,
        })
    } else {
        None
    };
    let ocv_t = Table1D::with_names(
        "soc",
        "%",
        "V",
        ocv_grid.to_vec(),
        ocv_v.iter().map(|v| round_sig(*v, 7)).collect(),
    )
    .map_err(|e| IdentifyError::Table(e.to_string()))?;
    // Nominal voltage: mean OCV over SOC (trapezoid).
    let mut e = 0.0;
    for k in 1..ocv_grid.len() {
        e += 0.5 * (ocv_v[k] + ocv_v[k - 1]) * (ocv_grid[k] - ocv_grid[k - 1]);
    }
    let span = ocv_grid[ocv_grid.len() - 1] - ocv_grid[0];
    let nominal = if span > 0.0 { e / span } else { ocv_v[0] };
    let description = opts.description.clone().unwrap_or_else(|| {
        format!(
            "Cell identified from HPPC at {:?} degC (p2sim identify, OCV {ocv_used}); Thevenin {} per cell, 1s1p.",
            t_axis,
            opts.order.key()
        )
    });
    let th = &opts.thermal;
    let (r0, r1, c1) = (
        table2("ohm", soc, &t_axis, r0)?,
        table2("ohm", soc, &t_axis, r1)?,
        table2("F", soc, &t_axis, c1)?,
    );
    // Every table is built (and may fail) whether or not the file carries it.
    let dual = DualPolarizationParams {
        description: Some(
            "2-RC model identified from the same HPPC pulses: fast branch r1/c1, slow branch r2/c2; r0 as above"
                .into(),
        ),
        r1: table2("ohm", soc, &t_axis, dr1)?,
        c1: table2("F", soc, &t_axis, dc1)?,
        r2: table2("ohm", soc, &t_axis, dr2)?,
        c2: table2("F", soc, &t_axis, dc2)?,
    };
    Ok(EssParams {
        description: Some(description),
        cells_series: 1,
        cells_parallel: 1,
        cell_capacity_ah: round_sig(capacity, 6),
        coulombic_efficiency: 1.0,
        ocv: ocv_t,
        ocv_temperature_offset: None,
        capacity_temperature_scale: None,
        rate_polarization_per_c: None,
        slow_polarization: slow,
        r0,
        r1,
        c1,
        dual_polarization: write_dual.then_some(dual),
        thermal: ThermalParams {
            mass_kg: th.mass_kg,
            specific_heat_j_per_kg_k: th.specific_heat_j_per_kg_k,
            heat_transfer_to_ambient_w_per_k: round_sig(ha, 4),
        },
        soc_min_pct: 10.0,
        soc_max_pct: 95.0,
        initial_soc_pct: 90.0,
        initial_temp_equals_ambient: true,
        insulation_resistance_ohm: 5.0e6,
        nominal_cell_voltage_v: round_sig(nominal, 4),
        model: opts.order,
        initial_temp_degc: None,
        ext: EssExt::default(),
    })
}

fn round_sig(x: f64, sig: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let d = sig - 1 - x.abs().log10().floor() as i32;
    let f = 10f64.powi(d);
    (x * f).round() / f
}
