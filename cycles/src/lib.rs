//! Standard drive cycles and cycles from measured logs.
