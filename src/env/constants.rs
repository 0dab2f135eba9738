//! BipedalWalker-v3's constants, as in Gymnasium's `bipedal_walker.py`.

pub const FPS: f64 = 50.0;
pub const SCALE: f64 = 30.0;
pub const MOTORS_TORQUE: f64 = 80.0;
pub const SPEED_HIP: f64 = 4.0;
pub const SPEED_KNEE: f64 = 6.0;
pub const LIDAR_RANGE: f64 = 160.0 / SCALE;
pub const INITIAL_RANDOM: f64 = 5.0;
pub const HULL_POLY: [[f64; 2]; 5] = [
    [-30.0, 9.0],
    [6.0, 9.0],
    [34.0, 1.0],
    [34.0, -8.0],
    [-30.0, -8.0],
];
pub const LEG_DOWN: f64 = -8.0 / SCALE;
pub const LEG_W: f64 = 8.0 / SCALE;
pub const LEG_H: f64 = 34.0 / SCALE;
pub const VIEWPORT_W: f64 = 600.0;
pub const VIEWPORT_H: f64 = 400.0;
pub const TERRAIN_STEP: f64 = 14.0 / SCALE;
pub const TERRAIN_LENGTH: usize = 200;
pub const TERRAIN_HEIGHT: f64 = VIEWPORT_H / SCALE / 4.0;
pub const TERRAIN_GRASS: i64 = 10;
pub const TERRAIN_STARTPAD: i64 = 20;
pub const FRICTION: f64 = 2.5;

/// `gym.make("BipedalWalker-v3")`'s time limit.
pub const MAX_EPISODE_STEPS: u32 = 1600;
/// `gym.make("BipedalWalkerHardcore-v3")`'s time limit.
pub const MAX_EPISODE_STEPS_HARDCORE: u32 = 2000;

pub const OBS_DIM: usize = 24;
pub const ACT_DIM: usize = 4;

/// The category bit of ground fixtures (terrain edges and obstacles): what lidar sees and
/// what the walker's parts collide with.
pub const GROUND_CATEGORY: u16 = 0x0001;
/// The walker's own parts: they collide with the ground only, never with each other.
pub const WALKER_CATEGORY: u16 = 0x0020;

/// Box2D 2.3's mass data for the walker's bodies (pybox2d): mass, centre, inertia about the
/// origin. Box2D 2.4 computes polygon centroids from another reference point, which changes
/// the low bits; on 2.4.1 these values are set explicitly so that free flight matches 2.3.
pub const HULL_MASS_23: [f64; 4] = [
    5.42222261428833,
    -0.02003643661737442,
    -0.005646640434861183,
    2.0017447471618652,
];
pub const UPPER_LEG_MASS_23: [f64; 4] = [0.30222222208976746, 0.0, 0.0, 0.03413992002606392];
pub const LOWER_LEG_MASS_23: [f64; 4] = [0.24177777767181396, 0.0, 0.0, 0.026796143501996994];
