//! report.md, written from the summary's numbers alone.

use std::path::{Path, PathBuf};

use super::*;

impl Summary {
    pub fn markdown(
        &self,
        runs: &[RunData],
        curves: &[PathBuf],
        gifs: &[(Algo, u64, PathBuf)],
    ) -> String {
        let mut md = String::new();
        let seeds = self.seeds.len();
        let file = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        // The title names what ran: "DDPG vs TD3", or "TD3" alone.
        let title = self
            .algos
            .iter()
            .map(|a| a.group.clone())
            .collect::<Vec<_>>()
            .join(" vs ");
        md.push_str(&format!(
            "# {title} on BipedalWalker{}-v3\n\n{}, seeds {:?}, {}, physics {}.\n\n",
            if self.hardcore { "Hardcore" } else { "" },
            if self.pretrain_episodes > 0 {
                format!(
                    "The study's protocol: {} pretraining episodes per run (fewer where its stop rule \
                     ended them), then {} measured episodes from the pretrained networks, with a new \
                     replay buffer, noise and optimizers",
                    self.pretrain_episodes, self.episodes
                )
            } else if self.max_env_steps > 0 {
                format!(
                    "Up to {} episodes or {} env steps per run (a run ends after the episode that reaches either)",
                    self.episodes, self.max_env_steps
                )
            } else {
                format!("{} episodes per run", self.episodes)
            },
            self.seeds,
            if self.preset.contains('=') {
                let each: Vec<String> = self.preset.split(", ").map(|p| format!("`{p}`")).collect();
                format!("presets {}", each.join(", "))
            } else {
                format!("preset `{}`", self.preset)
            },
            self.machine.physics
        ));
        md.push_str(&format!("{}\n\n", self.verdict));
        if let Some(png) = curves.first() {
            md.push_str(&format!("![learning curves]({})\n\n", file(png)));
        }
        md.push_str(if seeds > 1 {
            "## Results per algorithm (mean +- std over seeds)\n\nRolling-100 means count from episode 100 on.\n\n"
        } else {
            "## Results\n\nRolling-100 means count from episode 100 on.\n\n"
        });
        md.push_str("| | ");
        md.push_str(
            &self
                .algos
                .iter()
                .map(|a| a.group.clone())
                .collect::<Vec<_>>()
                .join(" | "),
        );
        md.push_str(" |\n|---|");
        md.push_str(&"---|".repeat(self.algos.len()));
        md.push('\n');
        let pm = |m: f64, s: f64, digits: usize| {
            if seeds > 1 {
                format!("{m:.digits$} +- {s:.digits$}")
            } else {
                format!("{m:.digits$}")
            }
        };
        let fmt_pm =
            |m: Option<f64>, s: Option<f64>, reached: usize, n: usize| match (opt(m), opt(s)) {
                (Some(m), Some(s)) if n > 1 => format!("{m:.0} +- {s:.0} ({reached}/{n})"),
                (Some(m), _) => format!(
                    "{m:.0}{}",
                    if n > 1 {
                        format!(" ({reached}/{n})")
                    } else {
                        String::new()
                    }
                ),
                _ => "not reached".into(),
            };
        for (k, &t) in THRESHOLDS.iter().enumerate() {
            md.push_str(&format!("| episodes to rolling-100 >= {t:.0} |"));
            for a in &self.algos {
                let c = &a.crossings[k];
                md.push_str(&format!(
                    " {} |",
                    fmt_pm(
                        c.episodes_mean,
                        c.episodes_std,
                        c.seeds_reached,
                        a.seeds.len()
                    )
                ));
            }
            md.push('\n');
            md.push_str(&format!("| env steps to rolling-100 >= {t:.0} |"));
            for a in &self.algos {
                let c = &a.crossings[k];
                md.push_str(&format!(
                    " {} |",
                    fmt_pm(
                        c.env_steps_mean,
                        c.env_steps_std,
                        c.seeds_reached,
                        a.seeds.len()
                    )
                ));
            }
            md.push('\n');
        }
        let row = |md: &mut String, label: &str, f: &dyn Fn(&AlgoSummary) -> String| {
            md.push_str(&format!("| {label} |"));
            for a in &self.algos {
                md.push_str(&format!(" {} |", f(a)));
            }
            md.push('\n');
        };
        row(&mut md, "best rolling-100 mean", &|a| {
            pm(a.best_mean_100.0, a.best_mean_100.1, 1)
        });
        let test_label = if seeds > 1 {
            format!(
                "solved test, mean of {} deterministic episodes",
                self.test_episodes
            )
        } else {
            format!(
                "solved test, mean +- std of {} deterministic episodes",
                self.test_episodes
            )
        };
        row(&mut md, &test_label, &|a| {
            if seeds > 1 {
                pm(a.test_mean.0, a.test_mean.1, 1)
            } else {
                format!("{:.1} +- {:.1}", a.seeds[0].test_mean, a.seeds[0].test_std)
            }
        });
        row(
            &mut md,
            "solved test, interquartile mean over seeds",
            &|a| a.test_iqm.map_or("-".into(), |e| e.text(1)),
        );
        row(&mut md, "seeds solved (test mean >= 300)", &|a| {
            format!("{} / {}", a.solved_seeds, a.seeds.len())
        });
        row(&mut md, "wall time", &|a| {
            format!("{:.2} h", a.wall_seconds.0 / 3600.0)
        });
        row(&mut md, "updates/s", &|a| {
            format!("{:.0}", a.updates_per_s.0)
        });
        if let Some((which, e)) = &self.probability_of_improvement {
            md.push_str(&format!(
                "\nProbability of improvement on the solved test, P({}): {}. Intervals: \
                 percentile bootstrap over seeds ({} resamples, seeded: the same runs give the \
                 same intervals), as rliable computes them (Agarwal et al. 2021).\n",
                which,
                e.text(2),
                statistics::RESAMPLES
            ));
        }
        md.push_str("\n## Runs\n\n| run | episodes | env steps | best rolling-100 | solved test (mean +- std) | stop rule | wall | updates/s |\n|---|---|---|---|---|---|---|---|\n");
        for a in &self.algos {
            for s in &a.seeds {
                if let Some(p) = self
                    .pretraining
                    .iter()
                    .find(|p| p.group == a.group && p.seed == s.seed)
                {
                    md.push_str(&format!(
                        "| {} (pretraining) | {} | {} | {:.1} | - | {} | {:.2} h | - |\n",
                        a.run_label(s.seed),
                        p.episodes,
                        p.env_steps,
                        p.best_mean_100,
                        if p.stopped_by_rule { "stopped" } else { "-" },
                        p.wall_seconds / 3600.0
                    ));
                }
                md.push_str(&format!(
                    "| {} | {} | {} | {:.1} | {:.1} +- {:.1}{} | {} | {:.2} h | {:.0} |\n",
                    a.run_label(s.seed),
                    s.episodes,
                    s.env_steps,
                    s.best_mean_100,
                    s.test_mean,
                    s.test_std,
                    if s.solved { " (solved)" } else { "" },
                    if s.stopped_by_rule { "stopped" } else { "-" },
                    s.wall_seconds / 3600.0,
                    s.updates_per_s
                ));
            }
        }
        md.push_str(&best_actors(&self.algos, self.test_episodes));
        md.push_str(&dissertation::markdown(&self.against_the_dissertation));
        if !gifs.is_empty() {
            md.push_str(
                "\n## Gaits\n\nEach algorithm's best seed walking the first test course (seed ",
            );
            md.push_str(&format!("{}), deterministic policy:\n\n", self.test_seed));
            for (algo, seed, path) in gifs {
                md.push_str(&format!(
                    "{} (seed {seed}): ![{algo} gait]({})\n\n",
                    algo.name().to_uppercase(),
                    file(path)
                ));
            }
        }
        md.push_str(&format!(
            "\n## Machine\n\nThis report was written on {} ({} cores, {} kernel), {}; {}. Each run's config.toml names the CPU and kernel it was trained on.\n",
            self.machine.cpu,
            self.machine.cores,
            self.machine.kernel,
            self.machine.physics,
            self.machine.walker
        ));
        md.push_str("\n## Configuration\n\n");
        for (group, config) in &self.configs {
            md.push_str(&format!("### {group}\n\n```toml\n{config}```\n\n"));
        }
        let _ = runs;
        md.push_str(&format!("Solved: the mean of deterministic returns over {} episodes reaches {SOLVED_MEAN:.0}.\n", self.test_episodes));
        md
    }
}

/// The final and best actors' section ([`selection`]), empty when no run kept a best actor.
fn best_actors(algos: &[AlgoSummary], test_episodes: u64) -> String {
    if !algos
        .iter()
        .any(|a| a.seeds.iter().any(|s| s.best.is_some()))
    {
        return String::new();
    }
    let mut md = format!(
        "\n## Final and best actors\n\nEach run evaluated its actor at regular intervals on courses of \
         its own seed and kept the actor of its best evaluation (as RL Baselines3 Zoo's \
         EvalCallback keeps best_model). Both actors then played the same solved test \
         ({test_episodes} deterministic episodes, courses apart from the evaluations').\n\n\
         | run | final actor: solved test | best-evaluation actor: episode (eval mean) | best-evaluation actor: solved test | solved within |\n\
         |---|---|---|---|---|\n"
    );
    let solved = |yes: bool| if yes { " (solved)" } else { "" };
    for a in algos {
        for s in &a.seeds {
            let final_test = format!(
                "{:.1} +- {:.1}{}",
                s.test_mean,
                s.test_std,
                solved(s.solved)
            );
            let (chosen, best_test) = match &s.best {
                Some(b) => (
                    format!(
                        "{} ({:.1} +- {:.1} over {})",
                        b.episode, b.eval_mean, b.eval_std, b.eval_episodes
                    ),
                    format!(
                        "{:.1} +- {:.1}{}",
                        b.test_mean,
                        b.test_std,
                        solved(b.solved)
                    ),
                ),
                None => ("no evaluation kept".into(), "-".into()),
            };
            let within = s
                .solved_within
                .map_or("-".into(), |n| format!("{n} env steps"));
            md.push_str(&format!(
                "| {} | {final_test} | {chosen} | {best_test} | {within} |\n",
                a.run_label(s.seed)
            ));
        }
    }
    let over: Vec<String> = algos
        .iter()
        .filter_map(|a| {
            let best = a.best.as_ref()?;
            let iqm = |e: Option<Estimate>| e.map_or("-".into(), |e| e.text(1));
            let mut within: Vec<u64> = a.seeds.iter().filter_map(|s| s.solved_within).collect();
            within.sort_unstable();
            let by_either = match within.as_slice() {
                [] => String::new(),
                [one] => format!(", 1 / {} solved by either actor, within {one} env steps", a.seeds.len()),
                w => format!(
                    ", {} / {} solved by either actor, within {}-{} env steps",
                    w.len(),
                    a.seeds.len(),
                    w[0],
                    w[w.len() - 1]
                ),
            };
            Some(format!(
                "{}: final actor IQM {} ({} / {} solved), best-evaluation actor IQM {} ({} / {} solved){by_either}",
                a.group,
                iqm(a.test_iqm),
                a.solved_seeds,
                a.seeds.len(),
                iqm(best.test_iqm),
                best.solved_seeds,
                a.seeds.len()
            ))
        })
        .collect();
    if !over.is_empty() {
        md.push_str(&format!("\nOver seeds: {}.\n", over.join("; ")));
    }
    md
}
