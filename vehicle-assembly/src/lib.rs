//! Topology JSON, wiring checks, scheduling, algebraic loops, the run loop and the recorder.
