//! Episodes drawn like Gymnasium's BipedalWalker window (sky, clouds, terrain, obstacles,
//! lidar, hull and legs, flag) with a software rasteriser, so no display and no GPU are
//! needed; written as a GIF, one PNG, or numbered PNGs.

use std::path::Path;

use super::error::ReportError;

type Result<T> = std::result::Result<T, ReportError>;
use resvg::tiny_skia::{self, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::agent::TrainedActor;
use crate::env::constants::*;
use crate::env::terrain::ground_polygons;
use crate::env::BipedalWalker;
use crate::policy::Policy;

/// Every colour a frame uses (Gymnasium's), so GIF frames index one fixed palette.
const PALETTE: [[u8; 3]; 16] = [
    [215, 215, 255], // sky
    [255, 255, 255], // clouds, obstacle fill
    [102, 153, 76],  // ground
    [76, 255, 76],   // terrain edge, even
    [76, 204, 76],   // terrain edge, odd
    [153, 153, 153], // obstacle outline
    [255, 0, 0],     // lidar
    [127, 51, 229],  // hull fill
    [76, 76, 127],   // hull outline
    [178, 101, 152], // leg fill, side -1
    [127, 76, 101],  // leg outline, side -1
    [128, 51, 102],  // leg fill, side +1
    [77, 26, 51],    // leg outline, side +1
    [0, 0, 0],       // flag pole
    [230, 51, 0],    // flag
    [40, 40, 40],    // spare
];

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Draw every `every`-th step.
    pub every: u32,
    /// Stop after this many env steps.
    pub max_steps: u32,
    /// 1.0 is Gymnasium's 600 x 400 window.
    pub scale: f32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            every: 2,
            max_steps: 2000,
            scale: 1.0,
        }
    }
}

fn paint(rgb: [u8; 3]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(rgb[0], rgb[1], rgb[2], 255);
    p.anti_alias = false;
    p
}

fn polygon(points: &[(f32, f32)]) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    let (first, rest) = points.split_first()?;
    pb.move_to(first.0, first.1);
    for p in rest {
        pb.line_to(p.0, p.1);
    }
    pb.close();
    pb.finish()
}

fn line(a: (f32, f32), b: (f32, f32)) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    pb.move_to(a.0, a.1);
    pb.line_to(b.0, b.1);
    pb.finish()
}

/// One frame of the env's current state; `tick` picks the lidar ray shown (Gymnasium
/// sweeps one ray per frame).
pub fn frame(env: &BipedalWalker, tick: u64, scale: f32) -> Result<Pixmap> {
    let (w, h) = (
        (VIEWPORT_W as f32 * scale).round() as u32,
        (VIEWPORT_H as f32 * scale).round() as u32,
    );
    let mut pm = Pixmap::new(w.max(1), h.max(1))
        .ok_or_else(|| ReportError::draw("a frame")("an empty frame"))?;
    let poses = env.body_poses()?;
    let hull_x = poses.first().map_or(0.0, |p| p.position[0] as f64);
    let scroll = hull_x - VIEWPORT_W / SCALE / 5.0;
    let s = SCALE as f32 * scale;
    let vh = VIEWPORT_H as f32 * scale;
    // World metres to frame pixels (y up in the world, down in the frame).
    let to =
        |x: f64, y: f64, parallax: f64| (((x - scroll * parallax) as f32) * s, vh - (y as f32) * s);
    let fill = |pm: &mut Pixmap, pts: &[(f32, f32)], rgb: [u8; 3]| {
        if let Some(p) = polygon(pts) {
            pm.fill_path(
                &p,
                &paint(rgb),
                tiny_skia::FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    };
    let outline = |pm: &mut Pixmap, pts: &[(f32, f32)], rgb: [u8; 3]| {
        if let Some(p) = polygon(pts) {
            pm.stroke_path(
                &p,
                &paint(rgb),
                &Stroke {
                    width: scale.max(0.5),
                    ..Stroke::default()
                },
                Transform::identity(),
                None,
            );
        }
    };
    pm.fill(tiny_skia::Color::from_rgba8(215, 215, 255, 255));
    let course = env.course();
    let view = VIEWPORT_W / SCALE;
    for cloud in &course.clouds {
        if cloud.x2 < scroll / 2.0 || cloud.x1 > scroll / 2.0 + view {
            continue;
        }
        let pts: Vec<_> = cloud.poly.iter().map(|p| to(p[0], p[1], 0.5)).collect();
        fill(&mut pm, &pts, PALETTE[1]);
    }
    for poly in ground_polygons(course) {
        if poly[1][0] < scroll || poly[0][0] > scroll + view {
            continue;
        }
        let pts: Vec<_> = poly.iter().map(|p| to(p[0], p[1], 1.0)).collect();
        fill(&mut pm, &pts, PALETTE[2]);
    }
    for poly in &course.obstacles {
        let pts: Vec<_> = poly.iter().map(|p| to(p[0], p[1], 1.0)).collect();
        fill(&mut pm, &pts, PALETTE[1]);
        outline(&mut pm, &pts, PALETTE[5]);
    }
    let stroke = Stroke {
        width: scale.max(0.5),
        ..Stroke::default()
    };
    for i in 0..course.terrain_x.len().saturating_sub(1) {
        let a = to(course.terrain_x[i], course.terrain_y[i], 1.0);
        let b = to(course.terrain_x[i + 1], course.terrain_y[i + 1], 1.0);
        if let Some(p) = line(a, b) {
            pm.stroke_path(
                &p,
                &paint(PALETTE[3 + i % 2]),
                &stroke,
                Transform::identity(),
                None,
            );
        }
    }
    let rays = env.lidar();
    let shown = (tick % 100) as usize;
    if shown < 2 * rays.len() {
        let ray = if shown < rays.len() {
            rays[shown]
        } else {
            rays[2 * rays.len() - shown - 1]
        };
        if let Some(p) = line(to(ray.p1[0], ray.p1[1], 1.0), to(ray.p2[0], ray.p2[1], 1.0)) {
            pm.stroke_path(&p, &paint(PALETTE[6]), &stroke, Transform::identity(), None);
        }
    }
    // Legs (upper 0, lower 0, upper 1, lower 1), then the hull, as Gymnasium's drawlist.
    let hull: Vec<[f64; 2]> = HULL_POLY
        .iter()
        .map(|p| [p[0] / SCALE, p[1] / SCALE])
        .collect();
    let boxed = |hw: f64, hh: f64| vec![[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]];
    let upper = boxed(LEG_W / 2.0, LEG_H / 2.0);
    let lower = boxed(0.8 * LEG_W / 2.0, LEG_H / 2.0);
    type Part<'a> = (usize, &'a Vec<[f64; 2]>, [u8; 3], [u8; 3]);
    let order: [Part; 5] = [
        (1, &upper, PALETTE[9], PALETTE[10]),
        (2, &lower, PALETTE[9], PALETTE[10]),
        (3, &upper, PALETTE[11], PALETTE[12]),
        (4, &lower, PALETTE[11], PALETTE[12]),
        (0, &hull, PALETTE[7], PALETTE[8]),
    ];
    for (body, shape, color1, color2) in order {
        let Some(pose) = poses.get(body) else {
            continue;
        };
        let (c, sn) = ((pose.angle as f64).cos(), (pose.angle as f64).sin());
        let (px, py) = (pose.position[0] as f64, pose.position[1] as f64);
        let pts: Vec<_> = shape
            .iter()
            .map(|v| to(px + c * v[0] - sn * v[1], py + sn * v[0] + c * v[1], 1.0))
            .collect();
        fill(&mut pm, &pts, color1);
        outline(&mut pm, &pts, color2);
    }
    let flag_x = TERRAIN_STEP * 3.0;
    let y1 = TERRAIN_HEIGHT;
    let y2 = y1 + 50.0 / SCALE;
    if let Some(p) = line(to(flag_x, y1, 1.0), to(flag_x, y2, 1.0)) {
        pm.stroke_path(
            &p,
            &paint(PALETTE[13]),
            &stroke,
            Transform::identity(),
            None,
        );
    }
    let flag = [
        to(flag_x, y2, 1.0),
        to(flag_x, y2 - 10.0 / SCALE, 1.0),
        to(flag_x + 25.0 / SCALE, y2 - 5.0 / SCALE, 1.0),
    ];
    fill(&mut pm, &flag, PALETTE[14]);
    Ok(pm)
}

/// Plays one episode (seeded) with `policy` and returns its frames and its return.
pub fn record(
    policy: &mut dyn Policy,
    hardcore: bool,
    seed: u64,
    options: RenderOptions,
) -> Result<(Vec<Pixmap>, f64)> {
    let mut env = BipedalWalker::new(hardcore)?;
    let (mut obs, _) = env.reset(Some(seed))?;
    policy.reset();
    let mut frames = vec![frame(&env, 0, options.scale)?];
    let mut total = 0.0;
    for t in 1..=options.max_steps {
        let step = env.step(&policy.act(&obs))?;
        total += step.reward;
        obs = step.obs;
        if t % options.every.max(1) == 0 || step.done() {
            frames.push(frame(&env, t as u64, options.scale)?);
        }
        if step.done() {
            break;
        }
    }
    Ok((frames, total))
}

fn palette_index(rgb: [u8; 3]) -> u8 {
    let mut best = (u32::MAX, 0u8);
    for (i, p) in PALETTE.iter().enumerate() {
        let d: u32 = (0..3)
            .map(|k| (p[k] as i32 - rgb[k] as i32).unsigned_abs().pow(2))
            .sum();
        if d < best.0 {
            best = (d, i as u8);
        }
    }
    best.1
}

/// An animated GIF at `fps` frames per second, looping.
pub fn write_gif(frames: &[Pixmap], path: &Path, fps: f32) -> Result<()> {
    let first = frames
        .first()
        .ok_or_else(|| ReportError::draw(&file_name(path))("no frames to write"))?;
    let (w, h) = (first.width() as u16, first.height() as u16);
    let flat: Vec<u8> = PALETTE.iter().flatten().copied().collect();
    let mut bytes = Vec::new();
    let name = file_name(path);
    let mut encoder =
        gif::Encoder::new(&mut bytes, w, h, &flat).map_err(ReportError::draw(&name))?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(ReportError::draw(&name))?;
    let delay = (100.0 / fps).round().max(2.0) as u16;
    let mut cache = std::collections::HashMap::new();
    for pm in frames {
        let indices: Vec<u8> = pm
            .data()
            .chunks_exact(4)
            .map(|px| {
                *cache
                    .entry([px[0], px[1], px[2]])
                    .or_insert_with(|| palette_index([px[0], px[1], px[2]]))
            })
            .collect();
        let mut frame = gif::Frame::from_indexed_pixels(w, h, indices, None);
        frame.delay = delay;
        encoder
            .write_frame(&frame)
            .map_err(ReportError::draw(&name))?;
    }
    drop(encoder);
    crate::files::write_atomic(path, &bytes).map_err(ReportError::io("writing", path))
}

/// How a drawing error names the file it was for.
fn file_name(path: &Path) -> String {
    path.display().to_string()
}

pub fn write_png(frame: &Pixmap, path: &Path) -> Result<()> {
    let bytes = frame
        .encode_png()
        .map_err(ReportError::draw(&file_name(path)))?;
    crate::files::write_atomic(path, &bytes).map_err(ReportError::io("writing", path))
}

/// `frame-00000.png`, `frame-00001.png`, ... in `dir`; frames of an earlier, longer render
/// there are removed (a folder of frames is one episode), other files are left alone.
pub fn write_pngs(frames: &[Pixmap], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(ReportError::io("creating", dir))?;
    for (i, f) in frames.iter().enumerate() {
        write_png(f, &dir.join(format!("frame-{i:05}.png")))?;
    }
    let listing = std::fs::read_dir(dir).map_err(ReportError::io("reading", dir))?;
    for entry in listing {
        let entry = entry.map_err(ReportError::io("reading", dir))?;
        let name = entry.file_name();
        let stale = frame_number(&name.to_string_lossy()).is_some_and(|i| i >= frames.len());
        if stale {
            let p = entry.path();
            std::fs::remove_file(&p).map_err(ReportError::io("removing", &p))?;
        }
    }
    Ok(())
}

/// The index of a frame file `frame-NNNNN.png` as [`write_pngs`] names them.
fn frame_number(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("frame-")?.strip_suffix(".png")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The GIF of a run's final actor walking one test episode (half size, every 3rd step).
pub fn gif_of_run(
    run: &Path,
    algo: crate::agent::Algo,
    hardcore: bool,
    seed: u64,
    path: &Path,
) -> Result<f64> {
    let mut actor = TrainedActor::final_of_run(run, algo)?;
    let options = RenderOptions {
        every: 3,
        max_steps: 2000,
        scale: 0.5,
    };
    let (frames, total) = record(&mut actor, hardcore, seed, options)?;
    write_gif(&frames, path, FPS as f32 / options.every as f32)?;
    Ok(total)
}
