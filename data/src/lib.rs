//! Measured-log reading (LOG_SCHEMA), column maps, units, and the embedded reference parameter sets.
