//! BipedalWalker-v3 (Gymnasium 1.x `bipedal_walker.py`) on the safe Box2D wrapper, with
//! `gym.make`'s time limit built in.

use super::constants::*;
use super::terrain::{generate_clouds, generate_terrain, Course};
use super::{EnvError, Observation, ResetInfo, Step};
use crate::physics::{
    BodyDef, BodyId, BodyKind, FixtureDef, JointId, MassData, RevoluteDef, World,
};
use crate::rng::{numpy_generator, Pcg64};

const TIME_STEP: f32 = (1.0 / FPS) as f32;
const VELOCITY_ITERATIONS: i32 = 6 * 30;
const POSITION_ITERATIONS: i32 = 2 * 30;

/// The walker's dynamic parts. `legs` is Gymnasium's order: upper 0, lower 0, upper 1, lower 1.
#[derive(Debug, Clone, Copy)]
struct Robot {
    hull: BodyId,
    legs: [BodyId; 4],
    joints: [JointId; 4],
}

/// One lidar ray of the last step, for drawing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LidarRay {
    pub p1: [f64; 2],
    pub p2: [f64; 2],
    pub fraction: f32,
}

/// Pose of one dynamic body, for drawing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    pub position: [f32; 2],
    pub angle: f32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    NeedsReset,
    Running,
    Ended,
}

/// Gymnasium's `BipedalWalker` wrapped in `TimeLimit` (1600 steps, hardcore 2000).
pub struct BipedalWalker {
    world: World,
    hardcore: bool,
    max_episode_steps: u32,
    rng: Option<Pcg64>,
    course: Course,
    /// Static bodies in creation order: obstacles, then the terrain edges.
    terrain: Vec<BodyId>,
    robot: Option<Robot>,
    initial_force: f64,
    game_over: bool,
    prev_shaping: Option<f64>,
    ground_contact: [bool; 2],
    lidar: [LidarRay; 10],
    elapsed_steps: u32,
    phase: Phase,
    fresh_world_each_reset: bool,
}

fn mass(values: [f64; 4]) -> MassData {
    MassData {
        mass: values[0] as f32,
        center: [values[1] as f32, values[2] as f32],
        inertia: values[3] as f32,
    }
}

fn np_sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x
    }
}

impl BipedalWalker {
    /// `gym.make("BipedalWalker-v3")`, or `BipedalWalkerHardcore-v3` when `hardcore`.
    pub fn new(hardcore: bool) -> Result<BipedalWalker, EnvError> {
        let steps = if hardcore {
            MAX_EPISODE_STEPS_HARDCORE
        } else {
            MAX_EPISODE_STEPS
        };
        BipedalWalker::with_time_limit(hardcore, steps)
    }

    pub fn with_time_limit(
        hardcore: bool,
        max_episode_steps: u32,
    ) -> Result<BipedalWalker, EnvError> {
        if max_episode_steps == 0 {
            return Err(EnvError::InvalidTimeLimit);
        }
        Ok(BipedalWalker {
            world: World::new([0.0, -10.0], true)?,
            hardcore,
            max_episode_steps,
            rng: None,
            course: Course::default(),
            terrain: Vec::new(),
            robot: None,
            initial_force: 0.0,
            game_over: false,
            prev_shaping: None,
            ground_contact: [false; 2],
            lidar: [LidarRay::default(); 10],
            elapsed_steps: 0,
            phase: Phase::NeedsReset,
            fresh_world_each_reset: false,
        })
    }

    pub fn hardcore(&self) -> bool {
        self.hardcore
    }

    /// Gymnasium keeps one `b2World` for the env's life, so an episode's contact order (and
    /// so its trajectory) depends on the episodes before it. With this on, every reset
    /// builds a fresh world instead: an episode then depends only on the generator's state,
    /// which is what lets a training run resume from a checkpoint exactly.
    pub fn set_fresh_world_each_reset(&mut self, on: bool) {
        self.fresh_world_each_reset = on;
    }

    /// The course generator's state (numpy's PCG64), e.g. for a checkpoint.
    pub fn rng_state(&self) -> Option<crate::rng::Pcg64State> {
        self.rng.as_ref().map(Pcg64::save)
    }

    /// Continues the course generator from a saved state; the next `reset(None)` draws on.
    pub fn restore_rng_state(
        &mut self,
        state: &crate::rng::Pcg64State,
    ) -> Result<(), crate::rng::RngStateError> {
        self.rng = Some(Pcg64::restore(state)?);
        Ok(())
    }

    pub fn max_episode_steps(&self) -> u32 {
        self.max_episode_steps
    }

    /// Steps taken in the current episode (the zero-action step inside `reset` not counted).
    pub fn elapsed_steps(&self) -> u32 {
        self.elapsed_steps
    }

    /// `reset(seed=...)`: `Some(seed)` reseeds the course generator, `None` continues its
    /// stream (and is refused on an env that was never seeded).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(Observation, ResetInfo), EnvError> {
        match seed {
            Some(seed) => self.rng = Some(numpy_generator(seed)),
            None if self.rng.is_none() => return Err(EnvError::NotSeeded),
            None => {}
        }
        self.phase = Phase::NeedsReset;
        self.destroy()?;
        self.world.set_contact_recording(true);
        self.game_over = false;
        self.prev_shaping = None;
        self.ground_contact = [false; 2];
        self.elapsed_steps = 0;

        let rng = self.rng.as_mut().expect("seeded above");
        let mut course = generate_terrain(rng, self.hardcore);
        course.clouds = generate_clouds(rng);
        self.course = course;
        self.create_terrain()?;
        self.create_robot()?;

        let obs = self.physics_step(&[0.0; 4])?.obs;
        self.phase = Phase::Running;
        Ok((
            obs,
            ResetInfo {
                seed,
                initial_force: self.initial_force,
            },
        ))
    }

    /// One control step. NaN or infinite components are refused and leave the env as it was;
    /// finite values outside [-1, 1] act as in Gymnasium (sign for speed, clipped torque).
    pub fn step(&mut self, action: &[f64; ACT_DIM]) -> Result<Step, EnvError> {
        match self.phase {
            Phase::NeedsReset => return Err(EnvError::NotReset),
            Phase::Ended => return Err(EnvError::EpisodeOver),
            Phase::Running => {}
        }
        if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::InvalidAction { index, value });
        }
        let mut step = self.physics_step(action)?;
        self.elapsed_steps += 1;
        step.truncated = self.elapsed_steps >= self.max_episode_steps;
        if step.terminated || step.truncated {
            self.phase = Phase::Ended;
        }
        Ok(step)
    }

    /// `_destroy`, in Gymnasium's order: terrain in its (reversed) list order, hull, legs.
    /// The one world is kept, as Gymnasium keeps its `b2World`.
    fn destroy(&mut self) -> Result<(), EnvError> {
        if self.fresh_world_each_reset {
            self.terrain.clear();
            self.robot = None;
            self.world = World::new([0.0, -10.0], true)?;
            return Ok(());
        }
        if self.terrain.is_empty() {
            return Ok(());
        }
        self.world.set_contact_recording(false);
        for &body in self.terrain.iter().rev() {
            self.world.destroy_body(body)?;
        }
        self.terrain.clear();
        if let Some(robot) = self.robot.take() {
            self.world.destroy_body(robot.hull)?;
            for leg in robot.legs {
                self.world.destroy_body(leg)?;
            }
        }
        Ok(())
    }

    fn create_terrain(&mut self) -> Result<(), EnvError> {
        let obstacle = FixtureDef {
            friction: FRICTION as f32,
            ..FixtureDef::default()
        };
        let static_at_origin = BodyDef {
            kind: BodyKind::Static,
            position: [0.0, 0.0],
            angle: 0.0,
        };
        for poly in &self.course.obstacles {
            let body = self.world.create_body(&static_at_origin)?;
            let vertices: Vec<[f32; 2]> = poly.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
            self.world.add_polygon(body, &vertices, &obstacle)?;
            self.terrain.push(body);
        }
        let edge = FixtureDef {
            friction: FRICTION as f32,
            category_bits: GROUND_CATEGORY,
            ..FixtureDef::default()
        };
        let (xs, ys) = (&self.course.terrain_x, &self.course.terrain_y);
        for i in 0..TERRAIN_LENGTH - 1 {
            let body = self.world.create_body(&static_at_origin)?;
            let v1 = [xs[i] as f32, ys[i] as f32];
            let v2 = [xs[i + 1] as f32, ys[i + 1] as f32];
            self.world.add_edge(body, v1, v2, &edge)?;
            self.terrain.push(body);
        }
        Ok(())
    }

    fn create_robot(&mut self) -> Result<(), EnvError> {
        let set_23_mass = !crate::physics::GYM_EXACT;
        let init_x = TERRAIN_STEP * TERRAIN_STARTPAD as f64 / 2.0;
        let init_y = TERRAIN_HEIGHT + 2.0 * LEG_H;
        let hull = self.world.create_body(&BodyDef {
            kind: BodyKind::Dynamic,
            position: [init_x as f32, init_y as f32],
            angle: 0.0,
        })?;
        let hull_vertices: Vec<[f32; 2]> = HULL_POLY
            .iter()
            .map(|p| [(p[0] / SCALE) as f32, (p[1] / SCALE) as f32])
            .collect();
        let walker_part = |density: f64, friction: f32| FixtureDef {
            density: density as f32,
            friction,
            restitution: 0.0,
            category_bits: WALKER_CATEGORY,
            mask_bits: GROUND_CATEGORY,
            group_index: 0,
        };
        self.world
            .add_polygon(hull, &hull_vertices, &walker_part(5.0, 0.1))?;
        if set_23_mass {
            self.world.set_mass_data(hull, &mass(HULL_MASS_23))?;
        }
        let rng = self.rng.as_mut().expect("reset seeds before building");
        self.initial_force = rng.uniform(-INITIAL_RANDOM, INITIAL_RANDOM);
        self.world
            .apply_force_to_center(hull, [self.initial_force as f32, 0.0], true)?;

        let mut legs = Vec::with_capacity(4);
        let mut joints = Vec::with_capacity(4);
        let leg_friction = FixtureDef::default().friction;
        for side in [-1.0f64, 1.0] {
            let angle = (side * 0.05) as f32;
            let upper = self.world.create_body(&BodyDef {
                kind: BodyKind::Dynamic,
                position: [init_x as f32, (init_y - LEG_H / 2.0 - LEG_DOWN) as f32],
                angle,
            })?;
            let upper_fixture = walker_part(1.0, leg_friction);
            self.world.add_box(
                upper,
                (LEG_W / 2.0) as f32,
                (LEG_H / 2.0) as f32,
                &upper_fixture,
            )?;
            if set_23_mass {
                self.world.set_mass_data(upper, &mass(UPPER_LEG_MASS_23))?;
            }
            // pybox2d's revoluteJointDef sets referenceAngle = bodyB.angle - bodyA.angle.
            let hip = self.world.create_revolute(&RevoluteDef {
                body_a: hull,
                body_b: upper,
                local_anchor_a: [0.0, LEG_DOWN as f32],
                local_anchor_b: [0.0, (LEG_H / 2.0) as f32],
                reference_angle: angle,
                limit: Some((-0.8, 1.1)),
                motor: Some((side as f32, MOTORS_TORQUE as f32)),
                collide_connected: false,
            })?;
            legs.push(upper);
            joints.push(hip);

            let lower = self.world.create_body(&BodyDef {
                kind: BodyKind::Dynamic,
                position: [
                    init_x as f32,
                    (init_y - LEG_H * 3.0 / 2.0 - LEG_DOWN) as f32,
                ],
                angle,
            })?;
            self.world.add_box(
                lower,
                (0.8 * LEG_W / 2.0) as f32,
                (LEG_H / 2.0) as f32,
                &upper_fixture,
            )?;
            if set_23_mass {
                self.world.set_mass_data(lower, &mass(LOWER_LEG_MASS_23))?;
            }
            let knee = self.world.create_revolute(&RevoluteDef {
                body_a: upper,
                body_b: lower,
                local_anchor_a: [0.0, (-LEG_H / 2.0) as f32],
                local_anchor_b: [0.0, (LEG_H / 2.0) as f32],
                // Both legs' bodies share one angle: lower.angle - upper.angle is zero.
                reference_angle: 0.0,
                limit: Some((-1.6, -0.1)),
                motor: Some((1.0, MOTORS_TORQUE as f32)),
                collide_connected: false,
            })?;
            legs.push(lower);
            joints.push(knee);
        }
        self.robot = Some(Robot {
            hull,
            legs: [legs[0], legs[1], legs[2], legs[3]],
            joints: [joints[0], joints[1], joints[2], joints[3]],
        });
        Ok(())
    }

    /// The body of Gymnasium's `step`: motors, world step, contacts, lidar, observation,
    /// reward, termination. Without the time limit.
    fn physics_step(&mut self, action: &[f64; ACT_DIM]) -> Result<Step, EnvError> {
        let robot = self.robot.ok_or(EnvError::NotReset)?;
        let speeds = [SPEED_HIP, SPEED_KNEE, SPEED_HIP, SPEED_KNEE];
        for (i, &a) in action.iter().enumerate() {
            let speed = (speeds[i] * np_sign(a)) as f32;
            let torque = (MOTORS_TORQUE * a.abs().clamp(0.0, 1.0)) as f32;
            self.world.set_motor(robot.joints[i], speed, torque)?;
        }
        self.world
            .step(TIME_STEP, VELOCITY_ITERATIONS, POSITION_ITERATIONS)?;
        for event in self.world.contact_events() {
            if event.begin && event.involves(robot.hull) {
                self.game_over = true;
            }
            for (contact, &leg) in self
                .ground_contact
                .iter_mut()
                .zip([robot.legs[1], robot.legs[3]].iter())
            {
                if event.involves(leg) {
                    *contact = event.begin;
                }
            }
        }

        let hull = self.world.body_state(robot.hull)?;
        let pos = hull.position;
        for (i, ray) in self.lidar.iter_mut().enumerate() {
            let angle = 1.5 * i as f64 / 10.0;
            let p1 = [pos[0] as f64, pos[1] as f64];
            let p2 = [
                p1[0] + angle.sin() * LIDAR_RANGE,
                p1[1] - angle.cos() * LIDAR_RANGE,
            ];
            let hit =
                self.world
                    .ray_cast_closest(pos, [p2[0] as f32, p2[1] as f32], GROUND_CATEGORY);
            *ray = LidarRay {
                p1,
                p2: hit.map_or(p2, |h| [h.point[0] as f64, h.point[1] as f64]),
                fraction: hit.map_or(1.0, |h| h.fraction),
            };
        }

        let mut state = [0.0f64; OBS_DIM];
        let vel = hull.linear_velocity;
        state[0] = hull.angle as f64;
        state[1] = 2.0 * hull.angular_velocity as f64 / FPS;
        state[2] = 0.3 * vel[0] as f64 * (VIEWPORT_W / SCALE) / FPS;
        state[3] = 0.3 * vel[1] as f64 * (VIEWPORT_H / SCALE) / FPS;
        for leg in 0..2 {
            let hip = robot.joints[2 * leg];
            let knee = robot.joints[2 * leg + 1];
            let base = 4 + 5 * leg;
            state[base] = self.world.joint_angle(hip)? as f64;
            state[base + 1] = self.world.joint_speed(hip)? as f64 / SPEED_HIP;
            state[base + 2] = self.world.joint_angle(knee)? as f64 + 1.0;
            state[base + 3] = self.world.joint_speed(knee)? as f64 / SPEED_KNEE;
            state[base + 4] = if self.ground_contact[leg] { 1.0 } else { 0.0 };
        }
        for (i, ray) in self.lidar.iter().enumerate() {
            state[14 + i] = ray.fraction as f64;
        }

        let x = pos[0] as f64;
        let shaping = 130.0 * x / SCALE - 5.0 * state[0].abs();
        let mut reward = match self.prev_shaping {
            Some(prev) => shaping - prev,
            None => 0.0,
        };
        self.prev_shaping = Some(shaping);
        let torque_cost = 0.00035 * MOTORS_TORQUE;
        for &a in action {
            reward -= torque_cost * a.abs().clamp(0.0, 1.0);
        }

        let mut terminated = false;
        if self.game_over || x < 0.0 {
            reward = -100.0;
            terminated = true;
        }
        if x > (TERRAIN_LENGTH as f64 - TERRAIN_GRASS as f64) * TERRAIN_STEP {
            terminated = true;
        }
        Ok(Step {
            obs: state.map(|v| v as f32),
            reward,
            terminated,
            truncated: false,
        })
    }

    /// The course of the current episode (terrain, obstacles as generated, clouds).
    pub fn course(&self) -> &Course {
        &self.course
    }

    /// Horizontal force applied to the hull at reset.
    pub fn initial_force(&self) -> f64 {
        self.initial_force
    }

    /// Obstacle polygons as Box2D stores them (after its hull computation), creation order.
    pub fn obstacle_fixtures(&self) -> Result<Vec<Vec<[f32; 2]>>, EnvError> {
        self.terrain[..self.course.obstacles.len()]
            .iter()
            .map(|&body| Ok(self.world.polygon_vertices(body)?))
            .collect()
    }

    /// Hull then legs (upper 0, lower 0, upper 1, lower 1); empty before the first reset.
    pub fn body_poses(&self) -> Result<Vec<BodyPose>, EnvError> {
        let Some(robot) = self.robot else {
            return Ok(Vec::new());
        };
        std::iter::once(robot.hull)
            .chain(robot.legs)
            .map(|body| {
                let s = self.world.body_state(body)?;
                Ok(BodyPose {
                    position: s.position,
                    angle: s.angle,
                })
            })
            .collect()
    }

    pub fn lidar(&self) -> &[LidarRay; 10] {
        &self.lidar
    }

    /// Mass data of the hull and legs as the physics backend holds them.
    pub fn mass_data(&self) -> Result<Vec<MassData>, EnvError> {
        let Some(robot) = self.robot else {
            return Ok(Vec::new());
        };
        std::iter::once(robot.hull)
            .chain(robot.legs)
            .map(|body| Ok(self.world.mass_data(body)?))
            .collect()
    }

    /// Live bodies and joints in the Box2D world (for leak checks).
    pub fn world_counts(&self) -> (usize, usize) {
        (self.world.body_count(), self.world.joint_count())
    }
}
