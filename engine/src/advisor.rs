//! ADVISOR maps (todo).
