//! The wrapper's public vocabulary: definitions, handles, events and errors.

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PhysicsError {
    #[error("Box2D could not allocate memory for {0}")]
    OutOfMemory(&'static str),
    #[error("the {kind} handle {index}#{generation} is stale (destroyed, or from another world)")]
    StaleHandle {
        kind: &'static str,
        index: u32,
        generation: u32,
    },
    #[error("invalid polygon: {0}")]
    InvalidPolygon(String),
    #[error("invalid {what}: {value} (must be finite)")]
    NotFinite { what: &'static str, value: f32 },
    #[error("a revolute joint needs two distinct live bodies of the same world")]
    InvalidJointBodies,
}

pub type Result<T> = std::result::Result<T, PhysicsError>;

/// A body of one particular [`World`](super::World); stale once the body is destroyed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BodyId {
    pub(super) world: u32,
    pub(super) index: u32,
    pub(super) generation: u32,
}

/// A revolute joint of one particular [`World`](super::World); stale once it or either body is
/// destroyed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct JointId {
    pub(super) world: u32,
    pub(super) index: u32,
    pub(super) generation: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    Static,
    Dynamic,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyDef {
    pub kind: BodyKind,
    pub position: [f32; 2],
    pub angle: f32,
}

/// Fixture material and collision filter; `Default` is `b2FixtureDef`'s defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixtureDef {
    pub density: f32,
    pub friction: f32,
    pub restitution: f32,
    pub category_bits: u16,
    pub mask_bits: u16,
    pub group_index: i16,
}

impl Default for FixtureDef {
    fn default() -> Self {
        FixtureDef {
            density: 0.0,
            friction: 0.2,
            restitution: 0.0,
            category_bits: 0x0001,
            mask_bits: 0xFFFF,
            group_index: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassData {
    pub mass: f32,
    pub center: [f32; 2],
    /// Rotational inertia about the body origin.
    pub inertia: f32,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyState {
    pub position: [f32; 2],
    pub angle: f32,
    pub linear_velocity: [f32; 2],
    pub angular_velocity: f32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RevoluteDef {
    pub body_a: BodyId,
    pub body_b: BodyId,
    pub local_anchor_a: [f32; 2],
    pub local_anchor_b: [f32; 2],
    pub reference_angle: f32,
    /// `Some((lower, upper))` enables the limit.
    pub limit: Option<(f32, f32)>,
    /// `Some((speed, max_torque))` enables the motor.
    pub motor: Option<(f32, f32)>,
    pub collide_connected: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContactEvent {
    pub body_a: BodyId,
    pub body_b: BodyId,
    pub begin: bool,
}

impl ContactEvent {
    pub fn involves(&self, body: BodyId) -> bool {
        self.body_a == body || self.body_b == body
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    pub fraction: f32,
    pub point: [f32; 2],
}
