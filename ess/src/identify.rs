//! Identification of cell parameters from HPPC and OCV tests (to be written).
