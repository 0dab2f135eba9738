//! Loading the Gymnasium fixtures written by scripts/gym_fixtures.py; `cli` for the binary's tests.
#![allow(dead_code)]

use serde::Deserialize;

pub mod cli;
pub mod torch;

#[derive(Deserialize)]
pub struct Courses {
    pub courses: Vec<Course>,
}

#[derive(Deserialize)]
pub struct Course {
    pub seed: u64,
    pub hardcore: bool,
    pub terrain_x: Vec<f64>,
    pub terrain_y: Vec<f64>,
    pub obstacles: Vec<Vec<[f64; 2]>>,
    pub clouds: Vec<Vec<[f64; 2]>>,
    pub initial_force: f64,
    pub obs: Vec<f32>,
    pub mass: Vec<[f64; 4]>,
}

#[derive(Deserialize)]
pub struct HeuristicReturns {
    pub normal: Vec<EpisodeReturn>,
    pub hardcore: Vec<EpisodeReturn>,
}

#[derive(Deserialize)]
pub struct EpisodeReturn {
    pub seed: u64,
    #[serde(rename = "return")]
    pub ret: f64,
    pub steps: usize,
    /// Ended by the -100 of a hull contact or of leaving the course.
    pub fell: bool,
}

#[derive(Deserialize)]
pub struct Episodes {
    pub sets: Vec<EpisodeSet>,
}

#[derive(Deserialize)]
pub struct EpisodeSet {
    pub name: String,
    pub policy: String,
    pub hardcore: bool,
    pub seed: u64,
    pub episodes: Vec<Episode>,
}

#[derive(Deserialize)]
pub struct Episode {
    pub seed: Option<u64>,
    pub reset_obs: Vec<f32>,
    pub actions: Vec<[f64; 4]>,
    pub obs: Vec<Vec<f32>>,
    pub rewards: Vec<f64>,
    pub terminated: bool,
    pub truncated: bool,
    #[serde(rename = "return")]
    pub ret: f64,
    pub steps: usize,
}

fn load<T: for<'de> Deserialize<'de>>(name: &str) -> T {
    let path = format!("{}/tests/data/gym/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{path}: {e} (run scripts/gym_fixtures.py)"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

pub fn courses() -> Courses {
    load("courses.json")
}

pub fn heuristic_returns() -> HeuristicReturns {
    load("heuristic.json")
}

pub fn episodes() -> Episodes {
    load("episodes.json")
}

pub fn mean_std(values: &[f64]) -> (f64, f64) {
    walker::stats::mean_std(values)
}

/// One episode of Gymnasium's heuristic in a fresh env: (return, steps).
pub fn heuristic_return(seed: u64, hardcore: bool) -> (f64, usize) {
    let e = heuristic_episode(seed, hardcore, 1.0);
    (e.ret, e.steps)
}

/// One episode of Gymnasium's heuristic in a fresh env, its action magnitudes scaled by
/// `strength` (the motors' torque is 80 |a|: 0.8 is a walker with motors 20% weaker).
pub fn heuristic_episode(seed: u64, hardcore: bool, strength: f64) -> EpisodeReturn {
    let mut env = walker::env::BipedalWalker::new(hardcore).unwrap();
    let (mut obs, _) = env.reset(Some(seed)).unwrap();
    let mut policy = walker::env::Heuristic::new();
    let (mut total, mut steps) = (0.0, 0);
    loop {
        let a = policy.act(&obs).map(|a| a * strength);
        let s = env.step(&a).unwrap();
        total += s.reward;
        steps += 1;
        obs = s.obs;
        if s.done() {
            return EpisodeReturn {
                seed,
                ret: total,
                steps,
                fell: s.terminated && s.reward == -100.0,
            };
        }
    }
}
