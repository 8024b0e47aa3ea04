//! The rig: the tank's motion modes (fixed, prescribed, coupled), the roll equation and its integrator,
//! the structure model's identification from an empty-tank record, the 2D side-wall model and the
//! linear potential-flow sloshing reference.
pub mod identify;
pub mod linear_sloshing;
pub mod motion;
pub mod roll;
pub mod side_walls;
