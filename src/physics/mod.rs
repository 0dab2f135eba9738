//! The one safe wrapper over `box2d-sys`: an owning [`World`] with checked, typed handles.
//!
//! Box2D hands out raw pointers that die with their body (a destroyed body also takes its
//! joints with it). Here every body and joint is named by a generation-checked handle, so a
//! handle to something destroyed, or from another world, is refused with
//! [`PhysicsError::StaleHandle`] instead of touching freed memory. Contacts are recorded by the
//! C++ shim during a step and copied out afterwards; no Rust code runs inside Box2D.

#![allow(unsafe_code)]

use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, Ordering};

use box2d_sys as sys;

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

static NEXT_WORLD_ID: AtomicU32 = AtomicU32::new(1);

/// A body of one particular [`World`]; stale once the body is destroyed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BodyId {
    world: u32,
    index: u32,
    generation: u32,
}

/// A revolute joint of one particular [`World`]; stale once it or either body is destroyed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct JointId {
    world: u32,
    index: u32,
    generation: u32,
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

struct BodySlot {
    raw: *mut sys::w2_body,
    generation: u32,
    joints: Vec<u32>,
}

struct JointSlot {
    raw: *mut sys::w2_joint,
    generation: u32,
    bodies: [u32; 2],
}

/// An owning Box2D world. Dropping it frees every body, fixture and joint.
pub struct World {
    raw: NonNull<sys::w2_world>,
    id: u32,
    bodies: Vec<BodySlot>,
    free_bodies: Vec<u32>,
    joints: Vec<JointSlot>,
    free_joints: Vec<u32>,
    events: Vec<ContactEvent>,
}

// SAFETY: a b2World has no thread affinity and shares nothing with other worlds; `World` owns
// it exclusively, so moving the whole world to another thread is sound. It is not `Sync`.
unsafe impl Send for World {}

fn vec2(v: [f32; 2]) -> sys::w2_vec2 {
    sys::w2_vec2 { x: v[0], y: v[1] }
}

fn check_finite(what: &'static str, values: &[f32]) -> Result<()> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(PhysicsError::NotFinite { what, value }),
        None => Ok(()),
    }
}

impl World {
    pub fn new(gravity: [f32; 2], allow_sleep: bool) -> Result<World> {
        check_finite("gravity", &gravity)?;
        // SAFETY: plain constructor; a null result is handled below.
        let raw = unsafe { sys::w2_world_new(vec2(gravity), allow_sleep as i32) };
        let raw = NonNull::new(raw).ok_or(PhysicsError::OutOfMemory("the world"))?;
        Ok(World {
            raw,
            id: NEXT_WORLD_ID.fetch_add(1, Ordering::Relaxed),
            bodies: Vec::new(),
            free_bodies: Vec::new(),
            joints: Vec::new(),
            free_joints: Vec::new(),
            events: Vec::new(),
        })
    }

    fn body_ptr(&self, id: BodyId) -> Result<*mut sys::w2_body> {
        match self.bodies.get(id.index as usize) {
            Some(slot)
                if id.world == self.id
                    && slot.generation == id.generation
                    && !slot.raw.is_null() =>
            {
                Ok(slot.raw)
            }
            _ => Err(PhysicsError::StaleHandle {
                kind: "body",
                index: id.index,
                generation: id.generation,
            }),
        }
    }

    fn joint_ptr(&self, id: JointId) -> Result<*mut sys::w2_joint> {
        match self.joints.get(id.index as usize) {
            Some(slot)
                if id.world == self.id
                    && slot.generation == id.generation
                    && !slot.raw.is_null() =>
            {
                Ok(slot.raw)
            }
            _ => Err(PhysicsError::StaleHandle {
                kind: "joint",
                index: id.index,
                generation: id.generation,
            }),
        }
    }

    fn body_id(&self, index: u32) -> BodyId {
        let generation = self
            .bodies
            .get(index as usize)
            .map_or(u32::MAX, |s| s.generation);
        BodyId {
            world: self.id,
            index,
            generation,
        }
    }

    pub fn is_alive(&self, id: BodyId) -> bool {
        self.body_ptr(id).is_ok()
    }

    pub fn create_body(&mut self, def: &BodyDef) -> Result<BodyId> {
        check_finite("body position", &def.position)?;
        check_finite("body angle", &[def.angle])?;
        let index = match self.free_bodies.pop() {
            Some(index) => index,
            None => {
                self.bodies.push(BodySlot {
                    raw: std::ptr::null_mut(),
                    generation: 0,
                    joints: Vec::new(),
                });
                (self.bodies.len() - 1) as u32
            }
        };
        let raw_def = sys::w2_body_def {
            body_type: match def.kind {
                BodyKind::Static => sys::W2_STATIC_BODY as i32,
                BodyKind::Dynamic => sys::W2_DYNAMIC_BODY as i32,
            },
            position: vec2(def.position),
            angle: def.angle,
            user_data: index as u64,
        };
        // SAFETY: `self.raw` is a live world and `raw_def` outlives the call.
        let raw = unsafe { sys::w2_body_create(self.raw.as_ptr(), &raw_def) };
        if raw.is_null() {
            self.free_bodies.push(index);
            return Err(PhysicsError::OutOfMemory("a body"));
        }
        let slot = &mut self.bodies[index as usize];
        slot.raw = raw;
        Ok(BodyId {
            world: self.id,
            index,
            generation: slot.generation,
        })
    }

    /// Destroys the body, its fixtures and every joint attached to it (as Box2D does).
    pub fn destroy_body(&mut self, id: BodyId) -> Result<()> {
        let raw = self.body_ptr(id)?;
        // SAFETY: `raw` is a live body of this live world (checked above); after this call the
        // slot is retired so the pointer is never used again.
        unsafe { sys::w2_body_destroy(self.raw.as_ptr(), raw) };
        let joints = std::mem::take(&mut self.bodies[id.index as usize].joints);
        for &joint in &joints {
            self.retire_joint(joint);
        }
        let slot = &mut self.bodies[id.index as usize];
        slot.joints = joints;
        slot.joints.clear();
        slot.raw = std::ptr::null_mut();
        slot.generation = slot.generation.wrapping_add(1);
        self.free_bodies.push(id.index);
        Ok(())
    }

    fn retire_joint(&mut self, index: u32) {
        let slot = &mut self.joints[index as usize];
        if slot.raw.is_null() {
            return;
        }
        slot.raw = std::ptr::null_mut();
        slot.generation = slot.generation.wrapping_add(1);
        let bodies = slot.bodies;
        for body in bodies {
            self.bodies[body as usize].joints.retain(|&j| j != index);
        }
        self.free_joints.push(index);
    }

    fn add_fixture(
        &mut self,
        body: BodyId,
        fixture: &FixtureDef,
        add: impl FnOnce(*mut sys::w2_body, &sys::w2_fixture_props) -> i32,
    ) -> Result<()> {
        check_finite(
            "fixture material",
            &[fixture.density, fixture.friction, fixture.restitution],
        )?;
        let raw = self.body_ptr(body)?;
        let props = sys::w2_fixture_props {
            density: fixture.density,
            friction: fixture.friction,
            restitution: fixture.restitution,
            category_bits: fixture.category_bits,
            mask_bits: fixture.mask_bits,
            group_index: fixture.group_index,
        };
        if add(raw, &props) == 0 {
            return Err(PhysicsError::OutOfMemory("a fixture"));
        }
        Ok(())
    }

    /// Adds a convex polygon (body coordinates, 3 to 8 vertices, some area).
    pub fn add_polygon(
        &mut self,
        body: BodyId,
        vertices: &[[f32; 2]],
        fixture: &FixtureDef,
    ) -> Result<()> {
        validate_polygon(vertices)?;
        let points: Vec<sys::w2_vec2> = vertices.iter().map(|&v| vec2(v)).collect();
        self.add_fixture(body, fixture, |raw, props| {
            // SAFETY: `raw` is a live body; `points` holds `len` (3..=8) vertices and outlives
            // the call; the polygon was validated so Box2D's hull computation cannot assert.
            unsafe { sys::w2_body_add_polygon(raw, points.as_ptr(), points.len() as i32, props) }
        })
    }

    pub fn add_box(
        &mut self,
        body: BodyId,
        half_width: f32,
        half_height: f32,
        fixture: &FixtureDef,
    ) -> Result<()> {
        check_finite("box size", &[half_width, half_height])?;
        if half_width <= LINEAR_SLOP || half_height <= LINEAR_SLOP {
            return Err(PhysicsError::InvalidPolygon(format!(
                "box half sizes {half_width} x {half_height} are too small"
            )));
        }
        self.add_fixture(body, fixture, |raw, props| {
            // SAFETY: `raw` is a live body and `props` outlives the call.
            unsafe { sys::w2_body_add_box(raw, half_width, half_height, props) }
        })
    }

    /// Adds a two-sided edge segment.
    pub fn add_edge(
        &mut self,
        body: BodyId,
        v1: [f32; 2],
        v2: [f32; 2],
        fixture: &FixtureDef,
    ) -> Result<()> {
        check_finite("edge vertex", &[v1[0], v1[1], v2[0], v2[1]])?;
        self.add_fixture(body, fixture, |raw, props| {
            // SAFETY: `raw` is a live body and `props` outlives the call.
            unsafe { sys::w2_body_add_edge(raw, vec2(v1), vec2(v2), props) }
        })
    }

    pub fn set_mass_data(&mut self, body: BodyId, data: &MassData) -> Result<()> {
        check_finite(
            "mass data",
            &[data.mass, data.center[0], data.center[1], data.inertia],
        )?;
        let raw = self.body_ptr(body)?;
        let raw_data = sys::w2_mass_data {
            mass: data.mass,
            center: vec2(data.center),
            inertia: data.inertia,
        };
        // SAFETY: `raw` is a live body and `raw_data` outlives the call.
        unsafe { sys::w2_body_set_mass_data(raw, &raw_data) };
        Ok(())
    }

    pub fn mass_data(&self, body: BodyId) -> Result<MassData> {
        let raw = self.body_ptr(body)?;
        // SAFETY: `raw` is a live body.
        let data = unsafe { sys::w2_body_get_mass_data(raw) };
        Ok(MassData {
            mass: data.mass,
            center: [data.center.x, data.center.y],
            inertia: data.inertia,
        })
    }

    pub fn apply_force_to_center(
        &mut self,
        body: BodyId,
        force: [f32; 2],
        wake: bool,
    ) -> Result<()> {
        check_finite("force", &force)?;
        let raw = self.body_ptr(body)?;
        // SAFETY: `raw` is a live body.
        unsafe { sys::w2_body_apply_force_to_center(raw, vec2(force), wake as i32) };
        Ok(())
    }

    pub fn body_state(&self, body: BodyId) -> Result<BodyState> {
        let raw = self.body_ptr(body)?;
        // SAFETY: `raw` is a live body.
        let s = unsafe { sys::w2_body_get_state(raw) };
        Ok(BodyState {
            position: [s.position.x, s.position.y],
            angle: s.angle,
            linear_velocity: [s.linear_velocity.x, s.linear_velocity.y],
            angular_velocity: s.angular_velocity,
        })
    }

    pub fn fixture_count(&self, body: BodyId) -> Result<usize> {
        let raw = self.body_ptr(body)?;
        // SAFETY: `raw` is a live body.
        Ok(unsafe { sys::w2_body_fixture_count(raw) } as usize)
    }

    /// Vertices of the body's newest polygon fixture as Box2D stores them (after its hull
    /// computation), in body coordinates; empty when the body has none.
    pub fn polygon_vertices(&self, body: BodyId) -> Result<Vec<[f32; 2]>> {
        let raw = self.body_ptr(body)?;
        let mut out = [sys::w2_vec2 { x: 0.0, y: 0.0 }; 16];
        // SAFETY: `raw` is a live body and `out` has room for the capacity passed.
        let n = unsafe { sys::w2_body_polygon_vertices(raw, out.as_mut_ptr(), out.len() as i32) };
        Ok(out[..n.max(0) as usize]
            .iter()
            .map(|v| [v.x, v.y])
            .collect())
    }

    pub fn create_revolute(&mut self, def: &RevoluteDef) -> Result<JointId> {
        let a = self
            .body_ptr(def.body_a)
            .map_err(|_| PhysicsError::InvalidJointBodies)?;
        let b = self
            .body_ptr(def.body_b)
            .map_err(|_| PhysicsError::InvalidJointBodies)?;
        if a == b {
            return Err(PhysicsError::InvalidJointBodies);
        }
        let (lower, upper) = def.limit.unwrap_or((0.0, 0.0));
        let (speed, torque) = def.motor.unwrap_or((0.0, 0.0));
        check_finite(
            "joint parameter",
            &[
                def.local_anchor_a[0],
                def.local_anchor_a[1],
                def.local_anchor_b[0],
                def.local_anchor_b[1],
                def.reference_angle,
                lower,
                upper,
                speed,
                torque,
            ],
        )?;
        let raw_def = sys::w2_revolute_def {
            body_a: a,
            body_b: b,
            local_anchor_a: vec2(def.local_anchor_a),
            local_anchor_b: vec2(def.local_anchor_b),
            reference_angle: def.reference_angle,
            enable_limit: def.limit.is_some() as i32,
            lower_angle: lower,
            upper_angle: upper,
            enable_motor: def.motor.is_some() as i32,
            motor_speed: speed,
            max_motor_torque: torque,
            collide_connected: def.collide_connected as i32,
        };
        // SAFETY: both bodies are live, distinct bodies of this live world (checked above).
        let raw = unsafe { sys::w2_revolute_create(self.raw.as_ptr(), &raw_def) };
        if raw.is_null() {
            return Err(PhysicsError::OutOfMemory("a joint"));
        }
        let bodies = [def.body_a.index, def.body_b.index];
        let index = match self.free_joints.pop() {
            Some(index) => {
                let slot = &mut self.joints[index as usize];
                slot.raw = raw;
                slot.bodies = bodies;
                index
            }
            None => {
                self.joints.push(JointSlot {
                    raw,
                    generation: 0,
                    bodies,
                });
                (self.joints.len() - 1) as u32
            }
        };
        for body in bodies {
            self.bodies[body as usize].joints.push(index);
        }
        Ok(JointId {
            world: self.id,
            index,
            generation: self.joints[index as usize].generation,
        })
    }

    pub fn destroy_joint(&mut self, id: JointId) -> Result<()> {
        let raw = self.joint_ptr(id)?;
        // SAFETY: `raw` is a live joint of this world; its slot is retired right after.
        unsafe { sys::w2_joint_destroy(self.raw.as_ptr(), raw) };
        self.retire_joint(id.index);
        Ok(())
    }

    pub fn joint_angle(&self, joint: JointId) -> Result<f32> {
        let raw = self.joint_ptr(joint)?;
        // SAFETY: `raw` is a live revolute joint (the only kind this wrapper creates).
        Ok(unsafe { sys::w2_revolute_angle(raw) })
    }

    pub fn joint_speed(&self, joint: JointId) -> Result<f32> {
        let raw = self.joint_ptr(joint)?;
        // SAFETY: `raw` is a live revolute joint.
        Ok(unsafe { sys::w2_revolute_speed(raw) })
    }

    pub fn set_motor(&mut self, joint: JointId, speed: f32, max_torque: f32) -> Result<()> {
        check_finite("motor command", &[speed, max_torque])?;
        let raw = self.joint_ptr(joint)?;
        // SAFETY: `raw` is a live revolute joint.
        unsafe {
            sys::w2_revolute_set_motor_speed(raw, speed);
            sys::w2_revolute_set_max_motor_torque(raw, max_torque);
        }
        Ok(())
    }

    /// Advances the world; afterwards [`World::contact_events`] holds this step's events.
    pub fn step(
        &mut self,
        dt: f32,
        velocity_iterations: i32,
        position_iterations: i32,
    ) -> Result<()> {
        check_finite("time step", &[dt])?;
        self.events.clear();
        // SAFETY: `self.raw` is a live world; the shim only records events during the step.
        let ok = unsafe {
            sys::w2_world_step(
                self.raw.as_ptr(),
                dt,
                velocity_iterations,
                position_iterations,
            )
        };
        self.collect_events();
        if ok == 0 {
            return Err(PhysicsError::OutOfMemory("contact events"));
        }
        Ok(())
    }

    fn collect_events(&mut self) {
        // SAFETY: the shim's event buffer stays valid and unchanged until the next call into
        // the world; `count` is its length.
        let raw_events = unsafe {
            let count = sys::w2_world_contact_event_count(self.raw.as_ptr());
            let ptr = sys::w2_world_contact_events(self.raw.as_ptr());
            if count == 0 || ptr.is_null() {
                &[][..]
            } else {
                std::slice::from_raw_parts(ptr, count)
            }
        };
        for e in raw_events {
            let event = ContactEvent {
                body_a: self.body_id(e.user_a as u32),
                body_b: self.body_id(e.user_b as u32),
                begin: e.begin != 0,
            };
            self.events.push(event);
        }
        // SAFETY: `self.raw` is a live world; the slice above is no longer used.
        unsafe { sys::w2_world_clear_contact_events(self.raw.as_ptr()) };
    }

    /// Contact begin/end events of the last step, in the order Box2D reported them.
    pub fn contact_events(&self) -> &[ContactEvent] {
        &self.events
    }

    /// While off, contacts record no events (pybox2d's `world.contactListener = None`).
    pub fn set_contact_recording(&mut self, on: bool) {
        // SAFETY: `self.raw` is a live world.
        unsafe { sys::w2_world_set_contact_recording(self.raw.as_ptr(), on as i32) };
    }

    /// Closest fixture hit whose category bits intersect `category_mask`.
    pub fn ray_cast_closest(
        &mut self,
        p1: [f32; 2],
        p2: [f32; 2],
        category_mask: u16,
    ) -> Option<RayHit> {
        if p1.iter().chain(p2.iter()).any(|v| !v.is_finite()) {
            return None;
        }
        // SAFETY: `self.raw` is a live world; the callback lives in C++.
        let hit = unsafe {
            sys::w2_world_ray_cast_closest(self.raw.as_ptr(), vec2(p1), vec2(p2), category_mask)
        };
        (hit.hit != 0).then_some(RayHit {
            fraction: hit.fraction,
            point: [hit.point.x, hit.point.y],
        })
    }

    pub fn body_count(&self) -> usize {
        // SAFETY: `self.raw` is a live world.
        unsafe { sys::w2_world_body_count(self.raw.as_ptr()) as usize }
    }

    pub fn joint_count(&self) -> usize {
        // SAFETY: `self.raw` is a live world.
        unsafe { sys::w2_world_joint_count(self.raw.as_ptr()) as usize }
    }

    pub fn contact_count(&self) -> usize {
        // SAFETY: `self.raw` is a live world.
        unsafe { sys::w2_world_contact_count(self.raw.as_ptr()) as usize }
    }
}

impl Drop for World {
    fn drop(&mut self) {
        // SAFETY: the world is live and owned; b2World's destructor frees bodies and joints,
        // and no handle can reach them afterwards because every access goes through `self`.
        unsafe { sys::w2_world_free(self.raw.as_ptr()) };
    }
}

fn validate_polygon(vertices: &[[f32; 2]]) -> Result<()> {
    let n = vertices.len();
    if !(3..=MAX_POLYGON_VERTICES).contains(&n) {
        return Err(PhysicsError::InvalidPolygon(format!(
            "{n} vertices (need 3 to {MAX_POLYGON_VERTICES})"
        )));
    }
    for v in vertices {
        check_finite("polygon vertex", v)?;
    }
    for i in 0..n {
        for j in i + 1..n {
            let dx = vertices[i][0] - vertices[j][0];
            let dy = vertices[i][1] - vertices[j][1];
            if dx * dx + dy * dy <= (0.5 * LINEAR_SLOP) * (0.5 * LINEAR_SLOP) {
                return Err(PhysicsError::InvalidPolygon(format!(
                    "vertices {i} and {j} coincide"
                )));
            }
        }
    }
    let mut twice_area = 0.0f64;
    for i in 0..n {
        let a = vertices[i];
        let b = vertices[(i + 1) % n];
        twice_area += a[0] as f64 * b[1] as f64 - b[0] as f64 * a[1] as f64;
    }
    if twice_area.abs() < 1e-9 {
        return Err(PhysicsError::InvalidPolygon(
            "the vertices enclose no area".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ground(world: &mut World) -> BodyId {
        let body = world
            .create_body(&BodyDef {
                kind: BodyKind::Static,
                position: [0.0, 0.0],
                angle: 0.0,
            })
            .unwrap();
        world
            .add_edge(body, [-10.0, 0.0], [10.0, 0.0], &FixtureDef::default())
            .unwrap();
        body
    }

    fn falling_box(world: &mut World, y: f32) -> BodyId {
        let body = world
            .create_body(&BodyDef {
                kind: BodyKind::Dynamic,
                position: [0.0, y],
                angle: 0.0,
            })
            .unwrap();
        let fixture = FixtureDef {
            density: 1.0,
            ..FixtureDef::default()
        };
        world.add_box(body, 0.5, 0.5, &fixture).unwrap();
        body
    }

    #[test]
    fn a_box_falls_lands_and_reports_contact() {
        let mut world = World::new([0.0, -10.0], true).unwrap();
        let ground = ground(&mut world);
        let body = falling_box(&mut world, 2.0);
        let mut began = false;
        for _ in 0..100 {
            world.step(1.0 / 50.0, 8, 3).unwrap();
            began |= world
                .contact_events()
                .iter()
                .any(|e| e.begin && e.involves(body) && e.involves(ground));
        }
        assert!(began, "the box never touched the ground");
        let state = world.body_state(body).unwrap();
        assert!(
            (state.position[1] - 0.5).abs() < 0.05,
            "resting height {}",
            state.position[1]
        );
        assert_eq!(world.body_count(), 2);
        assert!(world.contact_count() >= 1, "the resting box has no contact");
    }

    #[test]
    fn destroyed_bodies_and_their_joints_become_stale() {
        let mut world = World::new([0.0, -10.0], true).unwrap();
        let a = falling_box(&mut world, 2.0);
        let b = falling_box(&mut world, 4.0);
        let joint = world
            .create_revolute(&RevoluteDef {
                body_a: a,
                body_b: b,
                local_anchor_a: [0.0, 1.0],
                local_anchor_b: [0.0, -1.0],
                reference_angle: 0.0,
                limit: Some((-0.5, 0.5)),
                motor: Some((1.0, 10.0)),
                collide_connected: false,
            })
            .unwrap();
        assert_eq!(world.joint_count(), 1);
        world.destroy_body(a).unwrap();
        assert_eq!(world.joint_count(), 0);
        assert!(matches!(
            world.body_state(a),
            Err(PhysicsError::StaleHandle { .. })
        ));
        assert!(matches!(
            world.joint_angle(joint),
            Err(PhysicsError::StaleHandle { .. })
        ));
        assert!(matches!(
            world.destroy_body(a),
            Err(PhysicsError::StaleHandle { .. })
        ));
        // The slot is reused, but the old handle stays stale.
        let c = falling_box(&mut world, 6.0);
        assert_eq!(c.index, a.index);
        assert!(!world.is_alive(a));
        assert!(world.is_alive(c));
        assert!(world.is_alive(b));
    }

    #[test]
    fn a_destroyed_joint_is_stale_and_its_bodies_live_on() {
        let mut world = World::new([0.0, -10.0], true).unwrap();
        let a = falling_box(&mut world, 2.0);
        let b = falling_box(&mut world, 4.0);
        let def = RevoluteDef {
            body_a: a,
            body_b: b,
            local_anchor_a: [0.0, 1.0],
            local_anchor_b: [0.0, -1.0],
            reference_angle: 0.0,
            limit: None,
            motor: None,
            collide_connected: false,
        };
        let joint = world.create_revolute(&def).unwrap();
        world.destroy_joint(joint).unwrap();
        assert_eq!(world.joint_count(), 0);
        assert!(matches!(
            world.joint_angle(joint),
            Err(PhysicsError::StaleHandle { kind: "joint", .. })
        ));
        assert!(world.destroy_joint(joint).is_err());
        assert!(world.is_alive(a) && world.is_alive(b));
        // The slot is reused; the old handle stays stale, the new one works, and destroying
        // a body later retires only the joint that is still attached.
        let again = world.create_revolute(&def).unwrap();
        assert_eq!(again.index, joint.index);
        assert!(world.joint_angle(joint).is_err());
        assert!(world.joint_angle(again).is_ok());
        world.destroy_body(b).unwrap();
        assert!(world.joint_angle(again).is_err());
        assert_eq!(world.joint_count(), 0);
    }

    #[test]
    fn handles_from_another_world_are_refused() {
        let mut one = World::new([0.0, -10.0], true).unwrap();
        let mut two = World::new([0.0, -10.0], true).unwrap();
        let body = falling_box(&mut one, 1.0);
        let _ = falling_box(&mut two, 1.0);
        assert!(two.body_state(body).is_err());
        assert!(one.body_state(body).is_ok());
    }

    #[test]
    fn ray_cast_filters_by_category_and_finds_the_closest() {
        let mut world = World::new([0.0, -10.0], true).unwrap();
        ground(&mut world);
        let hidden = world
            .create_body(&BodyDef {
                kind: BodyKind::Static,
                position: [0.0, 0.0],
                angle: 0.0,
            })
            .unwrap();
        let invisible = FixtureDef {
            category_bits: 0x0020,
            ..FixtureDef::default()
        };
        world
            .add_edge(hidden, [-10.0, 1.0], [10.0, 1.0], &invisible)
            .unwrap();
        let hit = world
            .ray_cast_closest([0.0, 2.0], [0.0, -2.0], 0x0001)
            .unwrap();
        assert!(
            (hit.fraction - 0.5).abs() < 1e-6,
            "fraction {}",
            hit.fraction
        );
        let hit = world
            .ray_cast_closest([0.0, 2.0], [0.0, -2.0], 0x0020)
            .unwrap();
        assert!(
            (hit.fraction - 0.25).abs() < 1e-6,
            "fraction {}",
            hit.fraction
        );
        assert!(world
            .ray_cast_closest([0.0, 2.0], [0.0, 1.5], 0x0001)
            .is_none());
    }

    #[test]
    fn bad_polygons_and_values_are_refused() {
        let mut world = World::new([0.0, -10.0], true).unwrap();
        let body = falling_box(&mut world, 1.0);
        let f = FixtureDef::default();
        assert!(world
            .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0]], &f)
            .is_err());
        assert!(world
            .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], &f)
            .is_err());
        assert!(world
            .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0], [f32::NAN, 1.0]], &f)
            .is_err());
        assert!(world
            .add_polygon(body, &[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], &f)
            .is_ok());
        assert!(world
            .apply_force_to_center(body, [f32::INFINITY, 0.0], true)
            .is_err());
        assert_eq!(world.fixture_count(body).unwrap(), 2);
        // Box2D lists fixtures newest first.
        assert_eq!(world.polygon_vertices(body).unwrap().len(), 3);
    }

    #[test]
    fn mass_data_round_trips() {
        let mut world = World::new([0.0, -10.0], true).unwrap();
        let body = falling_box(&mut world, 1.0);
        let data = MassData {
            mass: 2.0,
            center: [0.0, 0.0],
            inertia: 0.5,
        };
        world.set_mass_data(body, &data).unwrap();
        assert_eq!(world.mass_data(body).unwrap(), data);
    }
}
