//! Everything physical around the rigid-body model: the motors and the time integration.
//! (Disturbances, base motion and sensors arrive with the disturbed plant.)

pub mod base_motion;
pub mod integrator;
pub mod motor;
pub mod open_loop;
