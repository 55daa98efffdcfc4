//! soft_ecus.mcu (to be written).
