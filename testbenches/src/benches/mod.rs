//! The shipped bench definitions, one module each.

use crate::bench::BenchDef;

pub mod ess;

/// Every shipped bench.
pub static ALL: &[BenchDef] = &[ess::DEF];
