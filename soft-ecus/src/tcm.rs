//! soft_ecus.tcm (to be written).
