//! The simulated world: parry2d geometry, differential-drive kinematics, simulated devices.
