//! Torque converter, 8-speed transmission, differential, wheels, brakes and chassis.
