//! # plant-soft-ecus
//!
//! Soft ECUs of the P2 vehicle, each a registered component:
//! `soft_ecus.ecm` (engine control), `soft_ecus.mcu` (motor controller), `soft_ecus.tcm`
//! (shift schedule and lock-up), `soft_ecus.bms` (contactors, limits, protections) and
//! `soft_ecus.hsc` (the reference supervisory strategy).

pub mod bms;
pub mod ecm;
pub mod hsc;
pub mod mcu;
pub mod tcm;
pub mod vcu;
