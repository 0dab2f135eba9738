//! The course: terrain profile, obstacles and clouds, drawn from the env's numpy generator in
//! exactly Gymnasium's order and arithmetic (float64 throughout, as Python computes it).

use super::constants::*;
use crate::rng::Pcg64;

/// One decorative cloud (drawn only, but its draws advance the stream).
#[derive(Debug, Clone, PartialEq)]
pub struct Cloud {
    pub poly: Vec<[f64; 2]>,
    pub x1: f64,
    pub x2: f64,
}

/// Everything `_generate_terrain` and `_generate_clouds` produce.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Course {
    pub terrain_x: Vec<f64>,
    pub terrain_y: Vec<f64>,
    /// Static obstacle polygons (pits, stumps, stairs) in creation order, as generated.
    pub obstacles: Vec<Vec<[f64; 2]>>,
    pub clouds: Vec<Cloud>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ground {
    Grass,
    Stump,
    Stairs,
    Pit,
}

impl Ground {
    fn from_index(i: i64) -> Ground {
        match i {
            1 => Ground::Stump,
            2 => Ground::Stairs,
            3 => Ground::Pit,
            _ => Ground::Grass,
        }
    }
}

/// numpy's `np.sign` on a float: -1, 0 or 1 (keeping the zero's sign).
fn np_sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x
    }
}

/// `_generate_terrain(hardcore)`.
pub fn generate_terrain(rng: &mut Pcg64, hardcore: bool) -> Course {
    let ts = TERRAIN_STEP;
    let mut course = Course {
        terrain_x: Vec::with_capacity(TERRAIN_LENGTH),
        terrain_y: Vec::with_capacity(TERRAIN_LENGTH),
        ..Course::default()
    };
    let mut state = Ground::Grass;
    let mut velocity = 0.0f64;
    let mut y = TERRAIN_HEIGHT;
    let mut counter: i64 = TERRAIN_STARTPAD;
    let mut oneshot = false;
    let (mut stair_steps, mut stair_width, mut stair_height) = (0i64, 0i64, 0i64);
    let mut original_y = 0.0f64;

    for i in 0..TERRAIN_LENGTH {
        let x = i as f64 * ts;
        course.terrain_x.push(x);

        match (state, oneshot) {
            (Ground::Grass, false) => {
                velocity = 0.8 * velocity + 0.01 * np_sign(TERRAIN_HEIGHT - y);
                if i as i64 > TERRAIN_STARTPAD {
                    velocity += rng.uniform(-1.0, 1.0) / SCALE;
                }
                y += velocity;
            }
            (Ground::Pit, true) => {
                counter = rng.integers(3, 5);
                let poly = vec![
                    [x, y],
                    [x + ts, y],
                    [x + ts, y - 4.0 * ts],
                    [x, y - 4.0 * ts],
                ];
                let shifted = poly
                    .iter()
                    .map(|p| [p[0] + ts * counter as f64, p[1]])
                    .collect();
                course.obstacles.push(poly);
                course.obstacles.push(shifted);
                counter += 2;
                original_y = y;
            }
            (Ground::Pit, false) => {
                y = original_y;
                if counter > 1 {
                    y -= 4.0 * ts;
                }
            }
            (Ground::Stump, true) => {
                counter = rng.integers(1, 3);
                let c = counter as f64;
                course.obstacles.push(vec![
                    [x, y],
                    [x + c * ts, y],
                    [x + c * ts, y + c * ts],
                    [x, y + c * ts],
                ]);
            }
            (Ground::Stairs, true) => {
                stair_height = if rng.random() > 0.5 { 1 } else { -1 };
                stair_width = rng.integers(4, 5);
                stair_steps = rng.integers(3, 5);
                original_y = y;
                for s in 0..stair_steps {
                    let left = x + ((s * stair_width) as f64) * ts;
                    let right = x + (((1 + s) * stair_width) as f64) * ts;
                    let top = y + ((s * stair_height) as f64) * ts;
                    let bottom = y + ((-1 + s * stair_height) as f64) * ts;
                    course.obstacles.push(vec![
                        [left, top],
                        [right, top],
                        [right, bottom],
                        [left, bottom],
                    ]);
                }
                counter = stair_steps * stair_width;
            }
            (Ground::Stairs, false) => {
                let s = stair_steps * stair_width - counter - stair_height;
                let n = s as f64 / stair_width as f64;
                y = original_y + (n * stair_height as f64) * ts;
            }
            _ => {}
        }

        oneshot = false;
        course.terrain_y.push(y);
        counter -= 1;
        if counter == 0 {
            counter = rng.integers(TERRAIN_GRASS / 2, TERRAIN_GRASS);
            if state == Ground::Grass && hardcore {
                // `GRASS, STUMP, STAIRS, PIT, _STATES_ = range(5)` makes _STATES_ 4.
                state = Ground::from_index(rng.integers(1, 4));
            } else {
                state = Ground::Grass;
            }
            oneshot = true;
        }
    }
    course
}

/// `_generate_clouds()`: ten clouds of five points, eleven uniform draws each.
// Gymnasium writes 3.14, not pi; the clouds' shape (and nothing else) depends on it.
#[allow(clippy::approx_constant)]
pub fn generate_clouds(rng: &mut Pcg64) -> Vec<Cloud> {
    let ts = TERRAIN_STEP;
    (0..TERRAIN_LENGTH / 20)
        .map(|_| {
            let x = rng.uniform(0.0, TERRAIN_LENGTH as f64) * ts;
            let y = VIEWPORT_H / SCALE * 3.0 / 4.0;
            let poly: Vec<[f64; 2]> = (0..5)
                .map(|a| {
                    let angle = 3.14 * 2.0 * a as f64 / 5.0;
                    let px = x + 15.0 * ts * angle.sin() + rng.uniform(0.0, 5.0 * ts);
                    let py = y + 5.0 * ts * angle.cos() + rng.uniform(0.0, 5.0 * ts);
                    [px, py]
                })
                .collect();
            let x1 = poly.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
            let x2 = poly.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
            Cloud { poly, x1, x2 }
        })
        .collect()
}

/// The filled ground polygons Gymnasium draws under each terrain segment.
pub fn ground_polygons(course: &Course) -> impl Iterator<Item = [[f64; 2]; 4]> + '_ {
    (0..course.terrain_x.len().saturating_sub(1)).map(|i| {
        let (x0, y0) = (course.terrain_x[i], course.terrain_y[i]);
        let (x1, y1) = (course.terrain_x[i + 1], course.terrain_y[i + 1]);
        [[x0, y0], [x1, y1], [x1, 0.0], [x0, 0.0]]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::numpy_generator;

    #[test]
    fn normal_course_has_no_obstacles_and_a_flat_start() {
        let mut rng = numpy_generator(0);
        let course = generate_terrain(&mut rng, false);
        assert!(course.obstacles.is_empty());
        assert_eq!(course.terrain_x.len(), TERRAIN_LENGTH);
        assert_eq!(course.terrain_y.len(), TERRAIN_LENGTH);
        // The start pad only relaxes towards TERRAIN_HEIGHT (no random draws there).
        for y in &course.terrain_y[..5] {
            assert!((y - TERRAIN_HEIGHT).abs() < 0.1);
        }
    }

    #[test]
    fn hardcore_courses_have_obstacles() {
        let with_obstacles = (0..20)
            .filter(|&seed| {
                let mut rng = numpy_generator(seed);
                !generate_terrain(&mut rng, true).obstacles.is_empty()
            })
            .count();
        assert!(
            with_obstacles >= 18,
            "{with_obstacles} of 20 hardcore courses had obstacles"
        );
    }

    #[test]
    fn clouds_have_five_points_inside_their_extent() {
        let mut rng = numpy_generator(5);
        let clouds = generate_clouds(&mut rng);
        assert_eq!(clouds.len(), 10);
        for c in clouds {
            assert_eq!(c.poly.len(), 5);
            assert!(c.poly.iter().all(|p| p[0] >= c.x1 && p[0] <= c.x2));
        }
    }
}
