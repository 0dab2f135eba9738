//! The report's computations on synthetic runs whose answers are known by construction:
//! rolling-100 crossings (full windows only), their means and spreads over seeds, solved
//! counts, best means and the verdict built from them.

use std::path::PathBuf;

use super::data::RunData;
use super::summary::THRESHOLDS;
use super::Summary;
use crate::agent::csv::{EvalRow, MetricsRow};
use crate::agent::evaluate;
use crate::agent::{AgentConfig, Algo, Preset, RunConfig};
use crate::experiment::ComparePlan;

/// Episodes of 10 env steps each; returns: 400 for episodes 1-5 (a partial window that must
/// not count as crossing anything), -150 up to `switch`, 250 after it.
fn returns(episodes: u64, switch: u64) -> Vec<f64> {
    (1..=episodes)
        .map(|e| match e {
            1..=5 => 400.0,
            e if e <= switch => -150.0,
            _ => 250.0,
        })
        .collect()
}

fn rolling(values: &[f64], upto: usize, window: usize) -> f64 {
    let tail = &values[upto.saturating_sub(window)..upto];
    tail.iter().sum::<f64>() / tail.len() as f64
}

fn run(algo: Algo, seed: u64, episodes: u64, switch: u64, test_mean: f64) -> RunData {
    let rets = returns(episodes, switch);
    let rows = (1..=episodes as usize)
        .map(|e| MetricsRow {
            episode: e as u64,
            env_steps: 10 * e as u64,
            ret: rets[e - 1],
            length: 10,
            mean_10: rolling(&rets, e, 10),
            mean_100: rolling(&rets, e, 100),
            critic_loss: None,
            mean_q: None,
            actor_loss: None,
        })
        .collect();
    let config = RunConfig {
        algo,
        preset: Preset::Thesis,
        episodes,
        seed,
        hardcore: false,
        eval_every: 0,
        eval_every_steps: 0,
        eval_episodes: 10,
        checkpoint_every: 10,
        max_env_steps: 0,
        physics: "test".into(),
        kernel: "portable".into(),
        cpu: "test".into(),
        agent: AgentConfig::preset(Preset::Thesis, algo),
        init_from: None,
    };
    RunData {
        dir: PathBuf::from(format!("{algo}-seed{seed}")),
        algo,
        group: algo.name().to_uppercase(),
        seed,
        hardcore: false,
        recorded_config: RunConfig::recorded(&config.to_toml()).to_string(),
        config,
        episodes: rows,
        evals: Vec::new(),
        wall_seconds: 100.0,
        updates: 1000,
        solved: Some(evaluate::Summary {
            mean: test_mean,
            std: 5.0,
            min: test_mean - 10.0,
            max: test_mean + 10.0,
            episodes: 100,
            solved: test_mean >= evaluate::SOLVED_MEAN,
        }),
        best: None,
        solved_best: None,
    }
}

/// With the switch to 250 after episode `s`, a full window at episode `s + j` holds j
/// episodes of 250 and 100 - j of -150: its mean is -150 + 4 j. So -100 is first reached at
/// j = 13, 0 at 38, 100 at 63, 200 at 88, 250 at 100, and 300 never.
const FIRST_J: [Option<u64>; 6] = [Some(13), Some(38), Some(63), Some(88), Some(100), None];

#[test]
fn first_reaching_counts_full_windows_only() {
    assert_eq!(THRESHOLDS, [-100.0, 0.0, 100.0, 200.0, 250.0, 300.0]);
    let r = run(Algo::Td3, 0, 300, 150, 0.0);
    // The partial windows of episodes 1-5 average 400: above every threshold, not counted.
    assert!(r.episodes[0].mean_100 >= 300.0);
    for (&t, j) in THRESHOLDS.iter().zip(FIRST_J) {
        let want = j.map(|j| (150 + j, 10 * (150 + j)));
        assert_eq!(r.first_reaching(t), want, "threshold {t}");
    }
    // The best full-window mean: 250, once 100 episodes of 250 fill the window.
    assert_eq!(r.best_mean_100(), 250.0);
    // A run shorter than one window reports its best partial mean instead.
    assert_eq!(run(Algo::Td3, 0, 50, 40, 0.0).best_mean_100(), 400.0);
    assert_eq!(run(Algo::Td3, 0, 50, 40, 0.0).first_reaching(-1000.0), None);
}

fn plan(algos: Vec<Algo>, seeds: Vec<u64>) -> ComparePlan {
    ComparePlan {
        algos,
        seeds,
        pretrain_episodes: 0,
        episodes: 300,
        test_episodes: 100,
        test_seed: 1000,
        grid: Vec::new(),
        settings: Default::default(),
        reused: Default::default(),
    }
}

#[test]
fn crossings_means_spreads_and_solved_counts_over_seeds() {
    // TD3 switches at 150, 160, 170 (crossings 10 episodes apart); DDPG never improves.
    let mut runs: Vec<RunData> = [(0, 150, 310.0), (1, 160, 305.0), (2, 170, 280.0)]
        .into_iter()
        .map(|(seed, switch, test)| run(Algo::Td3, seed, 300, switch, test))
        .collect();
    for seed in 0..3 {
        runs.push(run(Algo::Ddpg, seed, 300, 300, -120.0 + seed as f64));
    }
    let s = Summary::build(
        &plan(vec![Algo::Ddpg, Algo::Td3], vec![0, 1, 2]),
        &runs,
        &[],
    );
    let td3 = s.algos.iter().find(|a| a.algo == Algo::Td3).unwrap();
    let ddpg = s.algos.iter().find(|a| a.algo == Algo::Ddpg).unwrap();
    for (k, j) in FIRST_J.iter().enumerate() {
        let c = &td3.crossings[k];
        match j {
            Some(j) => {
                // Episodes 150 + j, 160 + j, 170 + j: mean 160 + j, sample std 10.
                assert_eq!(c.seeds_reached, 3);
                assert_eq!(c.episodes_mean, Some(160.0 + *j as f64));
                assert!((c.episodes_std.unwrap() - 10.0).abs() < 1e-12);
                assert_eq!(c.env_steps_mean, Some(10.0 * (160.0 + *j as f64)));
                assert!((c.env_steps_std.unwrap() - 100.0).abs() < 1e-9);
            }
            None => {
                assert_eq!(c.seeds_reached, 0);
                assert_eq!((c.episodes_mean, c.env_steps_mean), (None, None));
            }
        }
    }
    // DDPG's windows hold -150 only (after episode 105): no threshold is reached.
    assert!(ddpg.crossings.iter().all(|c| c.seeds_reached == 0));
    assert_eq!(td3.solved_seeds, 2);
    assert_eq!(ddpg.solved_seeds, 0);
    let (m, sd) = td3.test_mean;
    assert!((m - 298.333_333_333_333_3).abs() < 1e-9);
    let want_sd = {
        let d = [310.0 - m, 305.0 - m, 280.0 - m];
        (d.iter().map(|x| x * x).sum::<f64>() / 2.0).sqrt()
    };
    assert!((sd - want_sd).abs() < 1e-9);
    assert_eq!(td3.best_mean_100.0, 250.0);
    assert_eq!(td3.seeds[1].reached[0], Some((173, 1730)));
    // The verdict is built from these numbers.
    let v = &s.verdict;
    assert!(
        v.contains("TD3 reached the higher rolling-100 mean (250.0 against"),
        "{v}"
    );
    assert!(
        v.contains(
            "TD3 reached a rolling-100 mean of 250 in every seed (episode 260, 2600 env steps)"
        ),
        "{v}"
    );
    assert!(
        v.contains("DDPG never reached a rolling-100 mean of -100"),
        "{v}"
    );
    assert!(v.contains("TD3 298.3 +- 16.1 (2 of 3 seeds solved)"), "{v}");
    assert!(
        v.contains("DDPG -119.0 +- 1.0 (0 of 3 seeds solved)"),
        "{v}"
    );
    assert!(v.contains("DDPG was the more consistent"), "{v}");
}

#[test]
fn when_both_cross_the_verdict_compares_env_steps_at_the_highest_common_threshold() {
    let runs = vec![
        run(Algo::Td3, 0, 300, 150, 310.0),
        run(Algo::Ddpg, 0, 300, 190, 250.0),
    ];
    let s = Summary::build(&plan(vec![Algo::Ddpg, Algo::Td3], vec![0]), &runs, &[]);
    let v = &s.verdict;
    // Both reach 250 (TD3 at 250, DDPG at 290): TD3 first, in env steps.
    assert!(
        v.contains("Both reached a rolling-100 mean of 250 in every seed; TD3 got there first (2500 env steps, episode 250, against 2900 steps, episode 290)"),
        "{v}"
    );
    // One seed: the spread shown is that of the test episodes, and the caveat is said.
    assert!(v.contains("TD3 310.0 +- 5.0 (1 of 1 seeds solved)"), "{v}");
    assert!(
        v.contains("With one seed, reliability across seeds is not measured"),
        "{v}"
    );
}

/// The dissertation's figures: from scratch, the early scores are the rolling-100 means at
/// episodes 200 (DDPG) and 100 (TD3) and the after-pretraining figures say they were not
/// measured; runs started from pretrained networks measure those instead.
#[test]
fn against_the_dissertation_measures_what_the_protocol_allows() {
    use super::dissertation::{figures, Measured};
    // Switch at 150: episode 200 holds 50 of 250 and 50 of -150 (mean 50); episode 100 is
    // 5 x 400 and 95 x -150 (mean -122.5).
    let runs = vec![
        run(Algo::Ddpg, 0, 300, 150, 0.0),
        run(Algo::Ddpg, 1, 300, 150, 0.0),
        run(Algo::Td3, 0, 300, 150, 0.0),
    ];
    let f = figures(&[Algo::Ddpg, Algo::Td3], &runs, &[]);
    assert_eq!(f.len(), 5);
    let value = |m: &Measured| match m {
        Measured::Value { mean, seeds, .. } => Some((*mean, *seeds)),
        Measured::NotMeasured { .. } => None,
    };
    assert_eq!(value(&f[0].measured), Some((50.0, 2)), "{:?}", f[0]);
    assert!(f[1].dissertation.contains("250 within 500"));
    assert_eq!(value(&f[1].measured), None);
    assert_eq!(value(&f[2].measured), Some((-122.5, 1)));
    assert_eq!(value(&f[3].measured), None);
    // Three runs of 100 s each.
    assert_eq!(value(&f[4].measured), Some((300.0 / 3600.0, 3)));
    assert!(f[4].protocol.ends_with("on test"), "{}", f[4].protocol);
    let md = super::dissertation::markdown(&f);
    assert!(md.contains("## Against the dissertation"));
    assert!(md.contains("not measured: these runs trained from scratch"));

    // Pretrained runs: DDPG's best full window within 500 episodes is 250 (from episode
    // 250 on), TD3 never reaches 300; the early scores are then not this protocol's.
    let pretrained: Vec<RunData> = runs
        .clone()
        .into_iter()
        .map(|mut r| {
            r.config.init_from = Some(crate::agent::config::InitFrom {
                checkpoint: "pre".into(),
                sha256: Default::default(),
            });
            r
        })
        .collect();
    let f = figures(&[Algo::Ddpg, Algo::Td3], &pretrained, &[]);
    assert_eq!(value(&f[0].measured), None);
    assert_eq!(value(&f[1].measured), Some((250.0, 2)));
    // TD3's score is the study's: the mean of the last 10 returns, of fewer before episode
    // 10, so episode 1's 400 reaches 300 (its stop rule would end the run there).
    assert_eq!(value(&f[3].measured), Some((1.0, 1)), "{:?}", f[3]);
    // With the protocol's pretraining runs (from scratch): the early scores are theirs,
    // and their time counts in the total.
    let f = figures(&[Algo::Ddpg, Algo::Td3], &pretrained, &runs);
    assert_eq!(value(&f[0].measured), Some((50.0, 2)));
    assert_eq!(value(&f[2].measured), Some((-122.5, 1)));
    assert_eq!(value(&f[4].measured), Some((600.0 / 3600.0, 6)));
}

#[test]
fn the_title_names_what_ran() {
    let td3 = vec![run(Algo::Td3, 0, 300, 150, 0.0)];
    let md = Summary::build(&plan(vec![Algo::Td3], vec![0]), &td3, &[]).markdown(&td3, &[], &[]);
    assert!(
        md.starts_with("# TD3 on BipedalWalker-v3\n"),
        "{}",
        &md[..60]
    );
    let both = vec![
        run(Algo::Ddpg, 0, 300, 150, 0.0),
        run(Algo::Td3, 0, 300, 150, 0.0),
    ];
    let plan = plan(vec![Algo::Ddpg, Algo::Td3], vec![0]);
    let md = Summary::build(&plan, &both, &[]).markdown(&both, &[], &[]);
    assert!(md.starts_with("# DDPG vs TD3 on BipedalWalker-v3\n"));
    assert!(md.contains("## Against the dissertation"));
}

/// The field's statistics in the summary: IQM of the solved-test means with an interval over
/// three seeds, P(TD3 > DDPG) with its own, the same numbers twice; one seed: no interval.
#[test]
fn iqm_and_probability_of_improvement_over_seeds() {
    let runs: Vec<RunData> = [(Algo::Ddpg, -120.0), (Algo::Td3, 250.0)]
        .into_iter()
        .flat_map(|(algo, base)| {
            (0..3).map(move |seed| run(algo, seed, 300, 150, base + 10.0 * seed as f64))
        })
        .collect();
    let plan3 = plan(vec![Algo::Ddpg, Algo::Td3], vec![0, 1, 2]);
    let s = Summary::build(&plan3, &runs, &[]);
    let td3 = s.algos[1].test_iqm.unwrap();
    assert_eq!(td3.value, 260.0);
    let (lo, hi) = td3.ci95.unwrap();
    assert!(
        (250.0..=260.0).contains(&lo) && (260.0..=270.0).contains(&hi),
        "{td3:?}"
    );
    let (which, p) = s.probability_of_improvement.clone().unwrap();
    assert_eq!(which, "TD3 > DDPG");
    assert_eq!((p.value, p.ci95), (1.0, Some((1.0, 1.0))));
    let again = Summary::build(&plan3, &runs, &[]);
    assert_eq!(again.algos[1].test_iqm, s.algos[1].test_iqm);
    let md = s.markdown(&runs, &[], &[]);
    assert!(
        md.contains("| solved test, interquartile mean over seeds | -110.0 ["),
        "{md}"
    );
    assert!(md.contains("P(TD3 > DDPG): 1.00 [1.00, 1.00] (95% CI, 3 seeds)"));

    let one = vec![run(Algo::Td3, 0, 300, 150, 250.0)];
    let s = Summary::build(&plan(vec![Algo::Td3], vec![0]), &one, &[]);
    assert_eq!(s.algos[0].test_iqm.unwrap().ci95, None);
    assert!(s.probability_of_improvement.is_none());
    assert!(s
        .markdown(&one, &[], &[])
        .contains("250.0 (one seed: no interval exists)"));
}

#[test]
fn final_and_best_actors_side_by_side_when_the_runs_kept_one() {
    let p = plan(vec![Algo::Td3], vec![0, 1]);
    let mut runs = vec![
        run(Algo::Td3, 0, 300, 50, 250.0),
        run(Algo::Td3, 1, 300, 50, 280.0),
    ];
    // Without best actors: no section, no best figures.
    let without = Summary::build(&p, &runs, &[]);
    assert!(without.algos[0].best.is_none());
    assert!(!without
        .markdown(&runs, &[], &[])
        .contains("Final and best actors"));
    for (r, test) in runs.iter_mut().zip([310.0, 305.0]) {
        r.best = Some(crate::agent::best::BestEval {
            episode: 200 + r.seed,
            env_steps: 2000 + 1000 * r.seed,
            mean: 301.5,
            std: 2.0,
            episodes: 10,
        });
        r.solved_best = Some(evaluate::Summary {
            mean: test,
            std: 4.0,
            min: test - 5.0,
            max: test + 5.0,
            episodes: 100,
            solved: true,
        });
    }
    let summary = Summary::build(&p, &runs, &[]);
    let td3 = &summary.algos[0];
    assert_eq!(td3.solved_seeds, 0, "the final actors did not pass");
    let best = td3.best.expect("every seed kept a best actor");
    assert_eq!(best.solved_seeds, 2);
    assert_eq!(best.test_iqm.unwrap().value, 307.5);
    assert_eq!(td3.seeds[1].best.unwrap().episode, 201);
    let md = summary.markdown(&runs, &[], &[]);
    assert!(md.contains("## Final and best actors"), "{md}");
    assert!(
        md.contains(
            "| td3 seed 1 | 280.0 +- 5.0 | 201 (301.5 +- 2.0 over 10) | 305.0 +- 4.0 (solved) | 3000 env steps |"
        ),
        "{md}"
    );
    assert!(md.contains("best-evaluation actor IQM 307.5"), "{md}");
    assert_eq!(td3.seeds[0].solved_within, Some(2000));
    assert!(
        md.contains("2 / 2 solved by either actor, within 2000-3000 env steps"),
        "{md}"
    );
    let json = serde_json::to_value(&summary).unwrap();
    assert_eq!(json["algos"][0]["seeds"][0]["best"]["test_mean"], 310.0);
}

/// Seeds of different lengths: the band ends where the shortest seed ends, each seed's own
/// line runs to its end, evaluations sit at each seed's own steps, and a pretraining phase
/// ends at 0 for every seed.
#[test]
fn curves_draw_the_band_while_every_seed_runs_and_each_seed_to_its_end() {
    use super::curves::{by_episode, by_steps, Phase};
    let mut short = run(Algo::Td3, 0, 50, 20, 0.0);
    let long = run(Algo::Td3, 1, 80, 20, 0.0);
    short.evals = vec![EvalRow {
        episode: 50,
        env_steps: 500,
        mean: 12.5,
        std: 0.0,
        min: 12.5,
        max: 12.5,
        episodes: 5,
    }];
    let runs = [&short, &long];
    let measured = Phase { greyed: false };
    let episodes = by_episode(Algo::Td3, &runs, measured);
    assert_eq!(episodes.points.len(), 50);
    assert_eq!(episodes.points.last().unwrap().0, 50.0);
    assert_eq!(episodes.seeds.len(), 2);
    assert_eq!(episodes.seeds[1].last().unwrap().0, 80.0);
    // The short seed's one evaluation is not every seed's: no mean is drawn for it.
    assert!(episodes.evals.is_empty());
    let steps = by_steps(Algo::Td3, &runs, measured);
    let band_end = steps.points.last().unwrap().0;
    assert!(band_end <= 500.0 && band_end > 490.0, "{band_end}");
    assert_eq!(steps.seeds[0].last().unwrap().0, 500.0);
    assert_eq!(steps.seeds[1].last().unwrap().0, 800.0);
    assert_eq!(steps.evals, vec![(500.0, 12.5)]);
    // The band's value is the mean of both seeds' rolling-10 returns at its last point.
    let at = |r: &RunData, x: f64| {
        let i = r.episodes.partition_point(|e| e.env_steps as f64 <= x);
        let rets: Vec<f64> = r.episodes[..i].iter().map(|e| e.ret).collect();
        let tail = &rets[rets.len().saturating_sub(10)..];
        tail.iter().sum::<f64>() / tail.len() as f64
    };
    let expected = (at(&short, band_end) + at(&long, band_end)) / 2.0;
    assert!((steps.points.last().unwrap().1 - expected).abs() < 1e-9);

    let greyed = Phase { greyed: true };
    let before = by_episode(Algo::Td3, &runs, greyed);
    assert_eq!(before.points.last().unwrap().0, 0.0);
    assert_eq!(before.seeds[0].last().unwrap().0, 0.0);
    assert_eq!(before.seeds[1].last().unwrap().0, 0.0);
    assert_eq!(before.seeds[1][0].0, -79.0);
    let before = by_steps(Algo::Td3, &runs, greyed);
    assert_eq!(before.points.last().unwrap().0, 0.0);
    assert_eq!(before.seeds[0].last().unwrap().0, 0.0);
    assert_eq!(before.seeds[1].last().unwrap().0, 0.0);
    assert!(before.points[0].0 >= -500.0, "{}", before.points[0].0);
    // One seed: no per-seed lines, the band is the seed.
    let one = by_steps(Algo::Td3, &[&long], measured);
    assert!(one.seeds.is_empty());
    assert_eq!(one.points.last().unwrap().0, 800.0);
}

#[test]
fn a_run_bounded_in_env_steps_is_neither_called_stopped_nor_counted_in_episodes_alone() {
    let p = plan(vec![Algo::Td3], vec![0]);
    // 300 episodes of 10 steps against a plan of 5000 episodes: the 3,000-step bound ended it.
    let mut runs = vec![run(Algo::Td3, 0, 300, 50, 250.0)];
    runs[0].config.episodes = 5000;
    runs[0].config.max_env_steps = 3000;
    let summary = Summary::build(&p, &runs, &[]);
    assert!(!summary.algos[0].seeds[0].stopped_by_rule);
    let md = summary.markdown(&runs, &[], &[]);
    assert!(md.contains("or 3000 env steps per run"), "{md}");
    // The same run short of its bound stopped by the rule.
    runs[0].config.max_env_steps = 4000;
    assert!(Summary::build(&p, &runs, &[]).algos[0].seeds[0].stopped_by_rule);
}
