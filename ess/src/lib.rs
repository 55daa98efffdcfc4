//! # plant-ess
//!
//! Battery (energy storage system) models: the Thevenin 1-RC cell and its 2-RC (dual
//! polarisation) variant scaled to a pack, coulomb counting, the lumped thermal model, the HV
//! bus junction and accessory loads, and parameter identification from HPPC/OCV tests.

pub mod identify;
