//! The shipped bench definitions, one module each.

use crate::bench::BenchDef;

pub mod emachine;
pub mod engine;
pub mod ess;

/// Every shipped bench.
pub static ALL: &[BenchDef] = &[ess::DEF, emachine::DEF, engine::DEF, emachine::EDRIVE];
