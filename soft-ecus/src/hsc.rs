//! soft_ecus.hsc (to be written).
