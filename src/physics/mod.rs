//! The one safe wrapper over `box2d-sys`: an owning [`World`] with checked, typed handles.
//!
//! Box2D hands out raw pointers that die with their body (a destroyed body also takes its
//! joints with it). Here every body and joint is named by a generation-checked handle, so a
//! handle to something destroyed, or from another world, is refused with
//! [`PhysicsError::StaleHandle`] instead of touching freed memory. Contacts are recorded by the
//! C++ shim during a step and copied out afterwards; no Rust code runs inside Box2D.
//!
//! * `slots`: the generation-checked handle table, one for bodies and one for joints.
//! * `types`: definitions, handles, events and errors.
//! * `world`: [`World`] and every call into Box2D.

#![allow(unsafe_code)]

use box2d_sys as sys;

mod slots;
mod types;
mod world;

#[cfg(test)]
mod tests;

pub use types::{
    BodyDef, BodyId, BodyKind, BodyState, ContactEvent, FixtureDef, JointId, MassData,
    PhysicsError, RayHit, Result, RevoluteDef,
};
pub use world::World;

/// Most vertices a polygon fixture may have (Box2D 2.4.1's `b2_maxPolygonVertices`).
pub const MAX_POLYGON_VERTICES: usize = 8;
/// Box2D's `b2_linearSlop`: vertices closer than this are welded (2.4) or rejected (2.3).
const LINEAR_SLOP: f32 = 0.005;

/// True when Box2D r253 (pybox2d's sources, feature `gym-exact`) is compiled in.
pub const GYM_EXACT: bool = sys::GYM_EXACT;

/// Name of the compiled physics backend, e.g. `box2d 2.4.1 (Debian)`.
pub fn backend_name() -> &'static str {
    // SAFETY: the shim returns a pointer to a static, NUL-terminated string literal.
    let name = unsafe { std::ffi::CStr::from_ptr(sys::w2_backend_name()) };
    name.to_str().unwrap_or("box2d (unknown)")
}
