//! The motion data model: skeletons, clips, rotations, forward kinematics and resampling.
//!
//! Nothing here knows about files or neural networks. Conventions: metres, Y up, right-handed;
//! local rotations are relative to the parent joint's frame.

pub mod clip;
pub mod fk;
pub mod ik;
pub mod leg;
pub mod mirror;
pub mod repose;
pub mod resample;
pub mod rotation;
pub mod skeleton;
pub mod skeleton_file;

pub use clip::Clip;
pub use fk::Transform;
pub use rotation::EulerOrder;
pub use skeleton::{Joint, JointId, Roles, Skeleton};
