//! soft_ecus.ecm (to be written).
