//! [`World`]: an owning b2World, and every call into it.

use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, PoisonError};

use box2d_sys as sys;

use super::slots::Slots;
use super::types::{
    BodyDef, BodyId, BodyKind, BodyState, ContactEvent, FixtureDef, JointId, MassData,
    PhysicsError, RayHit, Result, RevoluteDef,
};
use super::{LINEAR_SLOP, MAX_POLYGON_VERTICES};

/// Ids of real worlds; 0 is the throwaway world of [`fill_first_use_tables`].
static NEXT_WORLD_ID: AtomicU32 = AtomicU32::new(1);

/// Whether [`fill_first_use_tables`] has run to the end.
static FIRST_USE_TABLES_FILLED: Mutex<bool> = Mutex::new(false);

/// An owning Box2D world. Dropping it frees every body, fixture and joint.
pub struct World {
    raw: NonNull<sys::w2_world>,
    /// Live bodies, each with its joints' slot indices (Box2D destroys them with the body).
    bodies: Slots<BodyId, sys::w2_body, Vec<u32>>,
    /// Live joints, each with its two bodies' slot indices.
    joints: Slots<JointId, sys::w2_joint, [u32; 2]>,
    events: Vec<ContactEvent>,
}

// SAFETY: a b2World has no thread affinity and `World` owns it exclusively, so the whole world
// may move to another thread; it is not `Sync`. Worlds on different threads still share some
// Box2D globals. Its statistics counters (`b2_gjk*` in b2_distance.cpp, `b2_toi*` in
// b2_time_of_impact.cpp) are bumped without atomics during steps, so concurrent steps can race
// on them; Box2D reads them only to update them and walker never does, so a race can spoil
// those counts but no simulation result. Also shared are constant tables that Box2D fills on
// first use behind a plain flag (`b2Contact::s_registers`; on r253 also
// `b2BlockAllocator::s_blockSizeLookup`); `World::new` fills them before it makes any world,
// once and under a lock (`fill_first_use_tables`), so worlds only ever read them.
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
        fill_first_use_tables()?;
        World::with_id(
            gravity,
            allow_sleep,
            NEXT_WORLD_ID.fetch_add(1, Ordering::Relaxed),
        )
    }

    fn with_id(gravity: [f32; 2], allow_sleep: bool, id: u32) -> Result<World> {
        // SAFETY: plain constructor; a null result is handled below.
        let raw = unsafe { sys::w2_world_new(vec2(gravity), allow_sleep as i32) };
        let raw = NonNull::new(raw).ok_or(PhysicsError::OutOfMemory("the world"))?;
        Ok(World {
            raw,
            bodies: Slots::new(id),
            joints: Slots::new(id),
            events: Vec::new(),
        })
    }

    fn body_ptr(&self, id: BodyId) -> Result<*mut sys::w2_body> {
        self.bodies.get(id).map(NonNull::as_ptr)
    }

    fn joint_ptr(&self, id: JointId) -> Result<*mut sys::w2_joint> {
        self.joints.get(id).map(NonNull::as_ptr)
    }

    pub fn is_alive(&self, id: BodyId) -> bool {
        self.body_ptr(id).is_ok()
    }

    pub fn create_body(&mut self, def: &BodyDef) -> Result<BodyId> {
        check_finite("body position", &def.position)?;
        check_finite("body angle", &[def.angle])?;
        // Box2D reports contacts by user data, so the body carries its slot index from birth.
        let index = self.bodies.next_index();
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
        let raw = NonNull::new(raw).ok_or(PhysicsError::OutOfMemory("a body"))?;
        let id = self.bodies.insert(raw, Vec::new());
        debug_assert_eq!(
            id.index, index,
            "the body landed in another slot than its user data"
        );
        Ok(id)
    }

    /// Destroys the body, its fixtures and every joint attached to it (as Box2D does).
    pub fn destroy_body(&mut self, id: BodyId) -> Result<()> {
        let (raw, joints) = self.bodies.remove(id)?;
        // SAFETY: `raw` was a live body of this live world until its slot was vacated just
        // above, so no handle reaches it after this call.
        unsafe { sys::w2_body_destroy(self.raw.as_ptr(), raw.as_ptr()) };
        for joint in joints {
            // Box2D has destroyed the joint along with the body; only its slot is left.
            if let Ok((_, bodies)) = self.joints.remove(self.joints.handle_at(joint)) {
                self.detach_joint(joint, bodies);
            }
        }
        Ok(())
    }

    /// Drops a removed joint from its bodies' joint lists (a destroyed body has none left).
    fn detach_joint(&mut self, joint: u32, bodies: [u32; 2]) {
        for body in bodies {
            if let Some(joints) = self.bodies.data_mut(body) {
                joints.retain(|&j| j != joint);
            }
        }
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
        let raw = NonNull::new(raw).ok_or(PhysicsError::OutOfMemory("a joint"))?;
        let bodies = [def.body_a.index, def.body_b.index];
        let id = self.joints.insert(raw, bodies);
        for body in bodies {
            self.bodies
                .data_mut(body)
                .expect("both bodies were checked live above")
                .push(id.index);
        }
        Ok(id)
    }

    pub fn destroy_joint(&mut self, id: JointId) -> Result<()> {
        let (raw, bodies) = self.joints.remove(id)?;
        // SAFETY: `raw` was a live joint of this live world until its slot was vacated just
        // above, so no handle reaches it after this call.
        unsafe { sys::w2_joint_destroy(self.raw.as_ptr(), raw.as_ptr()) };
        self.detach_joint(id.index, bodies);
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
                body_a: self.bodies.handle_at(e.user_a as u32),
                body_b: self.bodies.handle_at(e.user_b as u32),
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

/// Makes Box2D fill the tables it fills on first use, once per process and under a lock, so
/// that no two threads ever fill them at once: a world makes them (r253's block allocator) and
/// a contact between two overlapping boxes makes b2Contact's. Constant tables, so nothing any
/// world computes depends on who filled them.
fn fill_first_use_tables() -> Result<()> {
    let mut filled = FIRST_USE_TABLES_FILLED
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    if *filled {
        return Ok(());
    }
    let mut world = World::with_id([0.0, 0.0], false, 0)?;
    let fixture = FixtureDef {
        density: 1.0,
        ..FixtureDef::default()
    };
    for _ in 0..2 {
        let body = world.create_body(&BodyDef {
            kind: BodyKind::Dynamic,
            position: [0.0, 0.0],
            angle: 0.0,
        })?;
        world.add_box(body, 0.5, 0.5, &fixture)?;
    }
    world.step(1.0 / 60.0, 1, 1)?;
    debug_assert_eq!(world.contact_count(), 1, "the two boxes made no contact");
    *filled = true;
    Ok(())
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
