//! Map-based e-machine and inverter: torque limits, efficiency map, DC current, winding thermal model.
