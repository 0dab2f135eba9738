//! `walker render`: one episode drawn like Gymnasium's window, as a GIF, a PNG or PNG frames.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use super::actor_source::ActorSource;
use crate::bad_input;
use walker::env::Heuristic;
use walker::policy::{Policy, ZeroPolicy};
use walker::report::render::{record, write_gif, write_png, write_pngs, RenderOptions};

#[derive(Debug, Args)]
#[command(
    about = "Render one episode (software rasteriser: no display, no GPU) as FILE.gif, FILE.png or DIR/ of frames",
    after_help = "Example: walker render --checkpoint runs/td3-thesis-seed0 --seed 3 --out walk.gif"
)]
pub struct RenderArgs {
    /// The actor that drives (or --policy).
    #[command(flatten)]
    source: ActorSource,
    /// A built-in policy instead of an actor.
    #[arg(long, value_parser = ["heuristic", "zero"], conflicts_with_all = ["checkpoint", "actor"])]
    policy: Option<String>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    hardcore: bool,
    /// FILE.gif (animation), FILE.png (the last frame), or DIR/ (frame-00000.png, ...).
    #[arg(long, value_name = "PATH")]
    out: PathBuf,
    /// Draw every N-th step.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// Stop after N steps.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(1..))]
    max_steps: u32,
    /// Size relative to Gymnasium's 600 x 400 window.
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
}

pub fn run(args: &RenderArgs) -> Result<()> {
    if !(0.1..=4.0).contains(&args.scale) {
        return Err(bad_input!(
            "--scale {}: must lie between 0.1 and 4",
            args.scale
        ));
    }
    // A GIF or PNG goes into a folder that must exist (a frames folder is created).
    let is_file_out = args
        .out
        .extension()
        .is_some_and(|e| e == "gif" || e == "png");
    if is_file_out {
        let parent = args
            .out
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."));
        if !parent.is_dir() {
            return Err(bad_input!(
                "--out {}: the folder {} does not exist",
                args.out.display(),
                parent.display()
            ));
        }
    }
    if args.out.exists() && !args.force {
        let is_empty_dir = args.out.is_dir() && std::fs::read_dir(&args.out)?.next().is_none();
        if !is_empty_dir {
            return Err(bad_input!(
                "--out {}: already exists (use --force to replace it)",
                args.out.display()
            ));
        }
    }
    let (mut policy, hardcore): (Box<dyn Policy>, bool) = match args.policy.as_deref() {
        Some("zero") => (Box::new(ZeroPolicy), args.hardcore),
        Some(_) => (Box::new(Heuristic::new()), args.hardcore),
        None if !args.source.given() => {
            return Err(bad_input!(
                "give --checkpoint DIR, --algo ALGO and --actor FILE, or --policy"
            ))
        }
        None => {
            let (actor, config) = args.source.load()?;
            (
                Box::new(actor),
                args.hardcore || config.is_some_and(|c| c.hardcore),
            )
        }
    };
    let options = RenderOptions {
        every: args.every,
        max_steps: args.max_steps,
        scale: args.scale,
    };
    let (frames, total) = record(policy.as_mut(), hardcore, args.seed, options)?;
    let out = &args.out;
    let text = out.to_string_lossy();
    if text.ends_with('/') || out.is_dir() {
        write_pngs(&frames, out)?;
    } else {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("gif") => write_gif(
                &frames,
                out,
                walker::env::constants::FPS as f32 / args.every as f32,
            )?,
            Some("png") => write_png(frames.last().expect("at least the reset frame"), out)?,
            _ => {
                return Err(bad_input!(
                    "--out {}: give FILE.gif, FILE.png or a folder ending in /",
                    out.display()
                ))
            }
        }
    }
    eprintln!(
        "{}: {} frames, episode return {total:.1}",
        out.display(),
        frames.len()
    );
    Ok(())
}
