//! # plant-diagnosis
//!
//! For: diagnosis and calibration of a bench against measured logs. Depends on: the bench
//! library (`plant-testbenches`), the assembly, the data reader; never on clap or a terminal.
//!
//! Diagnosis: what does the simulation get wrong, and why? (`docs/DIAGNOSIS.md` has the
//! method, the rules and every output field.)
//!
//! 1. The baseline bench run on every log; residuals per compared signal; the primary
//!    residual regressed on named physical regressors of the bench.
//! 2. Screening ([`screen`]): one sensitivity run per parameter of every catalogue extension
//!    that applies; a linearised fit predicts each candidate's gain, and the sensitivities'
//!    correlations say which candidates the logs cannot tell apart (isolability).
//! 3. The kept candidates are calibrated ([`fit`], Levenberg-Marquardt on the residual
//!    vector) on the first part of each log (the training rows) and scored on the rest (the
//!    held-out rows), or on whole held-out logs. The simulation always covers each whole log,
//!    so the held-out rows start from the state the model itself reaches; only the error on
//!    training rows enters the fit.
//! 4. Ranking by the held-out error, normalised per signal by the baseline's; an extension is
//!    significant when it lowers that error by at least [`SIGNIFICANT_GAIN`] and the primary
//!    signal's by [`PRIMARY_MIN_GAIN_PCT`] (or the combined error by twice as much; noise
//!    alone cannot be predicted on held-out data, so it earns no gain). An extension of several
//!    parameters is also fitted with each parameter alone; the simplest variant that explains
//!    the data as well is kept. A second cause is looked for with the first applied and then
//!    refitted jointly with it (forward selection).
//! 5. The report: verdict in words, ranked causes with fitted parameters, 95 % intervals and
//!    held-out errors before and after (per log too), and the extended topologies.

pub mod calibrate;
pub mod candidate;
pub mod diagnose;
pub mod fit;
pub mod problem;
pub mod regress;
pub mod screen;

use plant_testbenches::bench::BenchError;

pub use calibrate::{calibrate, calibrate_logs, CalibrateSpec, Calibration};
pub use candidate::{apply, candidates, Candidate, PathTarget, SearchParam, Target};
pub use diagnose::{
    diagnose, diagnose_logs, robust_start, Cause, DiagnoseOptions, Diagnosis, LogSplit,
    DIAGNOSIS_SCHEMA_VERSION, START_WINDOW_S,
};
pub use fit::{fit, fit_from, Fitted};
pub use problem::{LogInput, PerLog, Problem, Scored, MIN_ROWS, TRAIN_FRACTION_RANGE};
pub use regress::{regress, regressors, Regressor, Term, T_SIGNIFICANT};

/// Relative reduction of the held-out error (normalised, averaged over the compared
/// signals) that makes a cause significant.
pub const SIGNIFICANT_GAIN: f64 = 0.10;
/// Reduction that, once reached, counts as explaining the discrepancy (else "partly").
pub const EXPLAINED_RATIO: f64 = 0.6;
/// A cause may not make the primary signal's held-out RMSE worse by more than this, %.
pub const PRIMARY_TOLERANCE_PCT: f64 = 2.0;
/// A cause whose combined gain is below twice [`SIGNIFICANT_GAIN`] must also lower the primary
/// signal's held-out RMSE by at least this, %: on a closed-loop bench the other signals carry
/// discrete events (an engine start a step apart) whose spikes a wrong cause can shift around
/// on a noise-only log (a combined gain without any on the primary). A cause of a
/// signal independent of the primary (the cell temperature of the battery bench) still counts
/// when its combined gain is large.
pub const PRIMARY_MIN_GAIN_PCT: f64 = 5.0;
/// Reduction of the primary signal's held-out mean-square error (relative to the first cause
/// alone) that makes a second cause significant, when the combined error does not drop by
/// [`SIGNIFICANT_GAIN`] (and does not rise by more than that).
pub const SECOND_PRIMARY_GAIN: f64 = 0.2;
/// How many of the next-ranked candidates the forward selection refits with the first.
pub const SECOND_CAUSE_CANDIDATES: usize = 4;

/// Why a diagnosis or a calibration cannot run.
#[derive(Debug, thiserror::Error)]
pub enum DiagnosisError {
    /// The bench itself cannot run (log, topology, parameters, limits).
    #[error(transparent)]
    Bench(#[from] BenchError),
    /// An extension's parameters cannot be set in the topology.
    #[error("{target}: {message}")]
    Params {
        /// The component (or `id.path`) whose parameters are wrong.
        target: String,
        /// What is wrong.
        message: String,
    },
    /// The optimiser failed.
    #[error("calibrating {id}: {message}")]
    Calibration {
        /// Extension id.
        id: String,
        /// The optimiser's error.
        message: String,
    },
    /// An asked-for extension is in the catalogue but not for this bench.
    #[error("extension {id} does not apply to the {bench} bench; applicable: {applicable}")]
    NotApplicable {
        /// Extension id.
        id: String,
        /// Bench name.
        bench: String,
        /// The extensions that apply.
        applicable: String,
    },
    /// An asked-for extension is not in the catalogue.
    #[error("unknown extension {id}; extensions: {known}")]
    UnknownExtension {
        /// The id given.
        id: String,
        /// The catalogue's ids.
        known: String,
    },
    /// A calibration without parameters.
    #[error("calibrate: give at least one --param ID.PARAM")]
    NoParameter,
    /// A `--param ID.PARAM` that names nothing calibratable.
    #[error("--param {param}: {message}")]
    Param {
        /// `id.path` as given.
        param: String,
        /// Why it cannot be calibrated.
        message: String,
    },
}
