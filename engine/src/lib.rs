//! Mean-value engine: intake-manifold filling, speed-density air flow, torque, fuel and emission maps.
