//! soft_ecus.bms (to be written).
