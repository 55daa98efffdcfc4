//! Battery equivalent circuits (Thevenin 1-RC and 2-RC), pack scaling, thermal model, HV bus loads, parameter identification.
