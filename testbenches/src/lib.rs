//! Bench definitions, metrics, validation, diagnosis, calibration and the p2sim command-line tool.
