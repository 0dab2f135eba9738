//! The one progress-bar factory: bars on a terminal, plain lines otherwise, nothing when quiet.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use walker::agent::EpisodeReport;

#[derive(Clone)]
pub struct Progress {
    quiet: bool,
    bars: Option<MultiProgress>,
}

/// One run's progress: a bar, or lines on stderr.
pub struct RunProgress {
    label: String,
    bar: Option<ProgressBar>,
    quiet: bool,
}

impl Progress {
    pub fn new(quiet: bool) -> Progress {
        let bars = (!quiet && std::io::stderr().is_terminal())
            .then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        Progress { quiet, bars }
    }

    pub fn run(&self, label: &str, episodes: u64, done: u64) -> RunProgress {
        let bar = self.bars.as_ref().map(|m| {
            let bar = m.add(ProgressBar::new(episodes));
            bar.set_style(
                ProgressStyle::with_template(
                    "{prefix:>18} [{bar:28.cyan/blue}] {pos:>4}/{len} {msg} eta {eta}",
                )
                .expect("a valid template")
                .progress_chars("=> "),
            );
            bar.set_prefix(label.to_string());
            bar.set_position(done);
            bar.enable_steady_tick(Duration::from_millis(500));
            bar
        });
        RunProgress {
            label: label.to_string(),
            bar,
            quiet: self.quiet,
        }
    }

    /// A total bar over several runs (episodes of all of them).
    pub fn total(&self, episodes: u64, done: u64) -> Option<ProgressBar> {
        self.bars.as_ref().map(|m| {
            let bar = m.add(ProgressBar::new(episodes));
            bar.set_style(
                ProgressStyle::with_template("{prefix:>18} [{bar:28.green/white}] {pos:>4}/{len} episodes, {elapsed_precise} elapsed, eta {eta}")
                    .expect("a valid template")
                    .progress_chars("=> "),
            );
            bar.set_prefix("total");
            bar.set_position(done);
            bar
        })
    }

    /// A line above the bars (or on stderr).
    pub fn println(&self, line: &str) {
        if self.quiet {
            return;
        }
        match &self.bars {
            Some(m) => {
                let _ = m.println(line);
            }
            None => eprintln!("{line}"),
        }
    }
}

impl RunProgress {
    pub fn episode(&self, r: &EpisodeReport) {
        let eval = r
            .eval
            .map(|e| format!(", eval {:.1}", e.mean))
            .unwrap_or_default();
        let msg = format!(
            "last {:>7.1}, mean10 {:>7.1}, {:>5.0} steps/s{eval}",
            r.ret, r.mean_10, r.env_steps_per_s
        );
        match &self.bar {
            Some(bar) => {
                bar.set_position(r.episode);
                bar.set_message(msg);
            }
            None if !self.quiet => eprintln!(
                "{} episode {}/{}: return {:.1} in {} steps, mean10 {:.1}, mean100 {:.1}, {} env steps, {:.0} steps/s, {:.0} updates/s{eval}",
                self.label, r.episode, r.episodes, r.ret, r.length, r.mean_10, r.mean_100, r.env_steps, r.env_steps_per_s, r.updates_per_s
            ),
            None => {}
        }
    }

    /// `done` episodes written, `msg` beside them (a run watched from outside its process).
    pub fn advance(&self, done: u64, episodes: u64, msg: &str) {
        match &self.bar {
            Some(bar) => {
                bar.set_position(done);
                bar.set_message(msg.to_string());
            }
            None if !self.quiet => eprintln!("{} episode {done}/{episodes}: {msg}", self.label),
            None => {}
        }
    }

    pub fn finish(&self, msg: &str) {
        match &self.bar {
            Some(bar) => bar.finish_with_message(msg.to_string()),
            None if !self.quiet => eprintln!("{} {msg}", self.label),
            None => {}
        }
    }
}

/// Set on Ctrl-C (SIGINT), SIGTERM (what Slurm and `kill` send) and SIGHUP (a closed
/// terminal): running training stops after its current episode and saves; a second
/// signal quits at once (the last checkpoint on disk stays whole).
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let seen = flag.clone();
    let _ = ctrlc::set_handler(move || {
        if seen.swap(true, Ordering::SeqCst) {
            eprintln!(
                "\nsecond interrupt: quitting now; --resume continues from the last checkpoint"
            );
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: finishing the current episode, then saving a checkpoint (interrupt again to quit now)");
    });
    flag
}

use walker::experiment::local::PARENT_ENV;

/// Sets `flag` when this process's parent is no longer the one the local engine named in
/// [`PARENT_ENV`] (it was reparented: its parent died), so that a comparison killed with
/// SIGKILL leaves no training behind; the run stops as on SIGTERM (episode finished,
/// checkpoint saved). Checked twice a second; does nothing without the variable.
pub fn stop_with_parent(flag: &Arc<AtomicBool>) {
    let Some(parent) = std::env::var(PARENT_ENV)
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    else {
        return;
    };
    let flag = flag.clone();
    std::thread::spawn(move || loop {
        if std::os::unix::process::parent_id() != parent {
            eprintln!("the comparison that started this run is gone: finishing the episode, then saving a checkpoint");
            flag.store(true, Ordering::SeqCst);
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
    });
}
