//! The shipped bench definitions, one module each.

use crate::bench::BenchDef;

pub mod drivetrain;
pub mod emachine;
pub mod engine;
pub mod ess;
pub mod vehicle;

/// Every shipped bench.
pub static ALL: &[BenchDef] = &[
    ess::DEF,
    emachine::DEF,
    engine::DEF,
    emachine::EDRIVE,
    drivetrain::DEF,
    vehicle::DEF,
    vehicle::MIXED,
    vehicle::PEDALS,
];
