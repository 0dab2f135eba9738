//! The configuration's rules: presets, overrides and files, the schedules of updates and
//! evaluations, and the finished rule.

use super::*;

#[test]
fn updates_start_once_the_buffer_holds_more_than_learning_starts() {
    let mut agent = AgentConfig::preset(Preset::Thesis, Algo::Td3);
    agent.learning_starts = 100;
    assert_eq!(agent.updates_after(0), 0);
    assert_eq!(agent.updates_after(100), 0);
    assert_eq!(agent.updates_after(101), 1);
    assert_eq!(agent.updates_after(91_640), 91_540);
    // A buffer that can never hold more than learning_starts never updates.
    agent.buffer_size = 100;
    assert_eq!(agent.updates_after(91_640), 0);
}

#[test]
fn random_steps_delay_the_first_update() {
    let mut agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
    agent.random_steps = 10_000;
    assert_eq!(agent.updates_after(10_000), 0);
    assert_eq!(agent.updates_after(10_001), 1);
    assert!(!agent.updates_at(9_999, 10_000) && agent.updates_at(10_000, 10_001));
    // learning_starts still counts when it is the later of the two.
    agent.random_steps = 50;
    assert_eq!(agent.updates_after(150), 50);
    assert!(!agent.updates_at(60, 61) && agent.updates_at(100, 101));
}

#[test]
fn only_a_fall_is_stored_with_fall_reward() {
    let mut agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
    assert_eq!(
        agent.stored_reward(-100.0, true),
        -100.0,
        "the env's by default"
    );
    agent.fall_reward = -10.0;
    assert_eq!(agent.stored_reward(-100.0, true), -10.0);
    assert_eq!(
        agent.stored_reward(-0.5, true),
        -0.5,
        "the end of the course"
    );
    assert_eq!(agent.stored_reward(-100.0, false), -100.0);
    let e = agent
        .with_overrides(&["fall_reward=nan".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("'fall_reward'"), "{e}");
}

#[test]
fn evaluations_follow_episodes_and_env_steps() {
    let mut run = RunSettings {
        preset: Preset::Corrected,
        hardcore: false,
        eval_every: 0,
        eval_every_steps: 10_000,
        eval_episodes: 20,
        checkpoint_every: 10,
        max_env_steps: 0,
        agent: AgentConfig::preset(Preset::Corrected, Algo::Td3),
    }
    .run_config(Algo::Td3, 0, 100);
    assert!(!run.evaluates_after(3, 8_000, 9_999));
    assert!(run.evaluates_after(4, 9_999, 10_000));
    assert!(
        run.evaluates_after(9, 19_000, 31_000),
        "two multiples passed: one evaluation"
    );
    assert!(!run.evaluates_after(10, 30_000, 30_500));
    run.eval_every = 5;
    assert!(run.evaluates_after(10, 30_000, 30_500));
    run.eval_every_steps = 0;
    assert!(!run.evaluates_after(9, 19_000, 31_000));
}

#[test]
fn a_run_is_finished_by_its_episodes_its_stop_rule_or_its_env_step_bound() {
    let mut run = RunSettings {
        preset: Preset::Corrected,
        hardcore: false,
        eval_every: 0,
        eval_every_steps: 0,
        eval_episodes: 5,
        checkpoint_every: 10,
        max_env_steps: 0,
        agent: AgentConfig::preset(Preset::Corrected, Algo::Td3),
    }
    .run_config(Algo::Td3, 0, 500);
    assert!(
        !run.finished(500, 499, 10_000_000, false),
        "no bound: episodes only"
    );
    assert!(run.finished(500, 500, 1, false));
    assert!(run.finished(500, 3, 1, true), "stopped by its rule");
    assert!(!run.finished(600, 500, 1, false), "a plan asking for more");
    run.max_env_steps = 200_000;
    assert!(!run.bound_reached(199_999) && run.bound_reached(200_000));
    assert!(!run.finished(500, 10, 199_999, false));
    assert!(run.finished(500, 10, 200_731, false), "past the bound");
}

#[test]
fn fields_at_their_defaults_stay_out_of_config_toml_and_can_be_set() {
    let agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
    let text = toml::to_string(&agent).unwrap();
    for field in ["random_steps", "fall_reward", "stop_test_mean"] {
        assert!(
            !text.contains(field),
            "{field} written at its default: {text}"
        );
    }
    assert_eq!(agent.stop_test_mean, f64::INFINITY, "never, by default");
    let set = agent
        .with_overrides(&[
            "random_steps=10000".into(),
            "fall_reward=-10".into(),
            "stop_test_mean=300".into(),
        ])
        .unwrap();
    assert_eq!((set.random_steps, set.fall_reward), (10_000, -10.0));
    assert_eq!(set.stop_test_mean, 300.0);
    assert!(agent
        .with_overrides(&["stop_test_mean=nan".into()])
        .is_err());
    let text = toml::to_string(&set).unwrap();
    assert!(text.contains("random_steps = 10000") && text.contains("fall_reward = -10.0"));
    let read: crate::agent::config::UnresolvedAgent = toml::from_str(&text).unwrap();
    assert_eq!(read.resolve(Algo::Td3).unwrap(), set);
    let merged = agent
        .merge_toml(
            Algo::Td3,
            "[td3]
random_steps = 500
",
            "my.toml",
        )
        .unwrap();
    assert_eq!(merged.random_steps, 500);
}

#[test]
fn presets_carry_the_study_settings() {
    let td3 = AgentConfig::preset(Preset::Thesis, Algo::Td3);
    assert_eq!(td3.buffer_size, 50_000);
    assert_eq!(td3.optimizer_steps(10), [5, 10], "policy_delay = 2");
    assert!(td3.time_limit_is_terminal);
    let ddpg = AgentConfig::preset(Preset::Thesis, Algo::Ddpg);
    assert_eq!(ddpg.buffer_size, 1_000_000);
    let noise = ddpg.explore().unwrap();
    assert_eq!(noise.ou_increments, Some(Increments::Uniform));
    assert!(!noise.clip_actions);
    let fixed = AgentConfig::preset(Preset::Corrected, Algo::Ddpg);
    let fixed_noise = fixed.explore().unwrap();
    assert_eq!(fixed_noise.ou_increments, Some(Increments::Normal));
    assert!(fixed_noise.ou_reset_each_episode == Some(true) && !fixed.time_limit_is_terminal);
    // Corrected differs from thesis only where the bugs were.
    let mut expect = ddpg.clone();
    let e = expect.explore_mut().unwrap();
    e.ou_increments = Some(Increments::Normal);
    e.ou_reset_each_episode = Some(true);
    e.clip_actions = true;
    expect.time_limit_is_terminal = false;
    assert_eq!(fixed, expect);
    let mut t = td3.clone();
    t.time_limit_is_terminal = false;
    assert_eq!(AgentConfig::preset(Preset::Corrected, Algo::Td3), t);
    // Both flush subnormals (Intel's microcode assists made the thesis preset's DDPG take
    // hours); `flush_subnormals = false` keeps PyTorch's arithmetic.
    assert!(
        td3.flush_subnormals && ddpg.flush_subnormals,
        "the thesis preset flushes subnormals too"
    );
}

#[test]
fn tuned_is_corrected_with_the_departures_it_names() {
    for algo in [Algo::Td3, Algo::Ddpg] {
        let mut expect = AgentConfig::preset(Preset::Corrected, algo);
        expect.fall_reward = -10.0;
        expect.random_steps = 10_000;
        expect.stop_mean_return = 0.0;
        if algo == Algo::Td3 {
            expect.buffer_size = 200_000;
        }
        assert_eq!(AgentConfig::preset(Preset::Tuned, algo), expect, "{algo}");
    }
    // SAC: the paper's, with the fall clipped and the stop rule off.
    let mut expect = AgentConfig::preset(Preset::Paper, Algo::Sac);
    expect.fall_reward = -10.0;
    expect.stop_mean_return = 0.0;
    assert_eq!(AgentConfig::preset(Preset::Tuned, Algo::Sac), expect);
    for field in [
        "fall_reward = -10",
        "random_steps = 10000",
        "stop_mean_return = 0",
        "buffer_size = 200000",
    ] {
        assert!(
            TUNED_TOML.contains(&format!("#   {field}")),
            "{field} not explained"
        );
    }
    assert_eq!("tuned".parse::<Preset>().unwrap(), Preset::Tuned);
}

#[test]
fn overrides_and_files_name_what_is_wrong() {
    let base = AgentConfig::preset(Preset::Thesis, Algo::Td3);
    let c = base
        .with_overrides(&["tau=0.01".into(), "actor_hidden=[64, 64]".into()])
        .unwrap();
    assert_eq!(c.tau, 0.01);
    assert_eq!(c.actor_hidden, [64, 64]);
    let e = base
        .with_overrides(&["taux=1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown config field 'taux'"), "{e}");
    let e = base
        .with_overrides(&["tau=2".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("'tau' = 2"), "{e}");
    let e = base
        .with_overrides(&["gamma=\"x\"".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("gamma"), "{e}");
    let e = base
        .merge_toml(Algo::Td3, "[td3]\nbatch_size = 0\n", "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("batch_size"), "{e}");
    let e = base
        .merge_toml(Algo::Td3, "[td3]\nfoo = 1\n", "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("my.toml") && e.contains("'foo'"), "{e}");
    // A buffer that never holds more than learning_starts transitions never learns.
    for set in [
        "buffer_size=100",
        "learning_starts=50000",
        "learning_starts=60000",
    ] {
        let e = base.with_overrides(&[set.into()]).unwrap_err().to_string();
        assert!(
            e.contains("'buffer_size' = ") && e.contains("'learning_starts' = "),
            "{e}"
        );
    }
    let e = base
        .merge_toml(Algo::Td3, "[td3]\nbuffer_size = 100\n", "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("'buffer_size' = 100"), "{e}");
    let c = base
        .merge_toml(Algo::Td3, "gamma = 0.9\n", "flat.toml")
        .unwrap();
    assert_eq!(c.gamma, 0.9);
    // Bare fields apply to every algorithm, the algorithm's own table on top of them.
    let mixed = "gamma = 0.9\ntau = 0.5\n[td3]\ntau = 0.01\n";
    let c = base.merge_toml(Algo::Td3, mixed, "mixed.toml").unwrap();
    assert_eq!((c.gamma, c.tau), (0.9, 0.01));
    let ddpg = AgentConfig::preset(Preset::Thesis, Algo::Ddpg);
    let c = ddpg.merge_toml(Algo::Ddpg, mixed, "mixed.toml").unwrap();
    assert_eq!((c.gamma, c.tau), (0.9, 0.5));
    // A misspelt field is named wherever it is, the other algorithm's table included.
    for (text, place) in [
        ("gamam = 0.9\n[td3]\ntau = 0.01\n", "'gamam'"),
        ("[td3]\ngamam = 0.9\n", "'gamam' in [td3]"),
        ("[ddpg]\ngamam = 0.9\n", "'gamam' in [ddpg]"),
    ] {
        let e = base
            .merge_toml(Algo::Td3, text, "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains(place), "{e}");
    }
    let e = base
        .merge_toml(Algo::Td3, "td3 = 1\n", "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("[td3] must be a table"), "{e}");
}

#[test]
fn run_config_round_trips_through_toml() {
    let run = RunConfig {
        algo: Algo::Ddpg,
        preset: Preset::Thesis,
        episodes: 5,
        seed: 3,
        hardcore: false,
        eval_every: 0,
        eval_every_steps: 0,
        eval_episodes: 10,
        checkpoint_every: 1,
        max_env_steps: 0,
        physics: "x".into(),
        kernel: "portable".into(),
        cpu: "test".into(),
        agent: AgentConfig::preset(Preset::Thesis, Algo::Ddpg),
        init_from: None,
    };
    let text = run.to_toml();
    assert_eq!(RunConfig::from_toml(&text, "c").unwrap(), run);
}

#[test]
fn every_preset_section_names_only_fields_its_algorithm_reads() {
    for preset in [
        Preset::Thesis,
        Preset::Corrected,
        Preset::Tuned,
        Preset::Paper,
    ] {
        let table: toml::Table = preset.toml().parse().unwrap();
        for (name, section) in &table {
            let algo: Algo = name.parse().unwrap();
            let keys: Vec<String> = section.as_table().unwrap().keys().cloned().collect();
            AgentConfig::preset(preset, algo)
                .check_given(&keys)
                .unwrap_or_else(|(_, e)| panic!("preset '{}' [{name}]: {e}", preset.name()));
        }
    }
}

/// A published run's folder.
fn published(folder: &str, run: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/results")
        .join(folder)
        .join(run)
}

#[test]
fn configs_written_before_each_algorithm_had_its_own_settings_read_as_they_trained() {
    // Published runs list every algorithm's fields; each reads as its algorithm's settings
    // (the preset it trained on), and a config.toml written now lists only those.
    for (folder, run, preset, stale) in [
        (
            "compare-td3-sac-3seeds",
            "td3-seed0",
            Preset::Corrected,
            "ou_theta",
        ),
        (
            "compare-corrected-5seeds",
            "ddpg-seed0",
            Preset::Corrected,
            "policy_delay",
        ),
        (
            "compare-td3-sac-3seeds",
            "sac-seed0",
            Preset::Paper,
            "clip_actions",
        ),
    ] {
        let (config, text) = RunConfig::read_with_text(&published(folder, run)).unwrap();
        assert!(text.contains(&format!("\n{stale} = ")), "{run}");
        assert_eq!(
            config.agent,
            AgentConfig::preset(preset, config.algo),
            "{run}"
        );
        let now = config.to_toml();
        assert!(!now.contains(&format!("\n{stale} = ")), "{run}: {now}");
        assert_eq!(RunConfig::parse(&now, "now").unwrap(), config, "{run}");
        // What a report shows is the file as written.
        assert_eq!(
            format!(
                "{}{}",
                &text[..text.find('\n').unwrap() + 1],
                RunConfig::recorded(&text)
            ),
            text
        );
    }
    // A DDPG that a file gives a delayed actor or target noise is not this walker's DDPG.
    let (_, text) =
        RunConfig::read_with_text(&published("compare-corrected-5seeds", "ddpg-seed0")).unwrap();
    for (from, to, why) in [
        (
            "policy_delay = 1",
            "policy_delay = 2",
            "'policy_delay' = 2: DDPG updates its actor at every update",
        ),
        (
            "target_noise = 0.0",
            "target_noise = 0.2",
            "'target_noise' = 0.2: DDPG's target policy is not smoothed",
        ),
    ] {
        assert!(text.contains(from));
        let e = RunConfig::parse(&text.replace(from, to), "old.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("old.toml: config field ") && e.contains(why),
            "{e}"
        );
    }
    // A field no algorithm has is still refused in a run's file.
    let e = RunConfig::parse(&text.replace("[agent]\n", "[agent]\ntua = 1\n"), "old.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown config field 'tua'"), "{e}");
}

#[test]
fn each_override_is_blamed_for_its_own_error_and_a_recorded_grid_point_reads_as_written() {
    let td3 = AgentConfig::preset(Preset::Corrected, Algo::Td3);
    // Two bad values: the first is named, with its own error.
    let e = td3
        .with_overrides(&["alpha_lr=1".into(), "tau=abc".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("'alpha_lr=1': config field 'alpha_lr' is SAC's"),
        "{e}"
    );
    let e = td3
        .with_overrides(&["tau=abc".into(), "gamma=xyz".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("'tau=abc': ") && e.contains("`tau`") && !e.contains("gamma"),
        "{e}"
    );
    // A plan from before each algorithm had its own settings may sweep a field its
    // algorithm never read: the point reads as the run's own config.toml does.
    let sac = AgentConfig::preset(Preset::Paper, Algo::Sac);
    assert!(sac
        .with_overrides(&["exploration_sigma=0.0".into()])
        .is_err());
    assert_eq!(
        sac.with_recorded_point(&["exploration_sigma=0.0".into()])
            .unwrap(),
        sac
    );
    let ddpg = AgentConfig::preset(Preset::Corrected, Algo::Ddpg);
    assert_eq!(
        ddpg.with_recorded_point(&["policy_delay=1".into()])
            .unwrap(),
        ddpg
    );
    assert!(ddpg
        .with_recorded_point(&["policy_delay=2".into()])
        .is_err());
}

#[test]
fn a_file_gives_each_algorithm_only_its_own_fields() {
    let td3 = AgentConfig::preset(Preset::Corrected, Algo::Td3);
    // Another algorithm's table is checked against that algorithm's fields.
    let e = td3
        .merge_toml(Algo::Td3, "[sac]\nexploration_sigma = 0.2\n", "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("my.toml: [sac]: config field 'exploration_sigma' is TD3's and DDPG's, which SAC does not read"), "{e}");
    // A bare field goes to every algorithm, so each must read it.
    let e = AgentConfig::preset(Preset::Paper, Algo::Sac)
        .merge_toml(Algo::Sac, "policy_delay = 3\n", "my.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("my.toml: config field 'policy_delay' is TD3's, which SAC does not read (in a comparison, a config file's [td3] table"), "{e}");
    let both = "[td3]\npolicy_delay = 3\n[sac]\nalpha_lr = 0.0003\n";
    let merged = td3.merge_toml(Algo::Td3, both, "my.toml").unwrap();
    assert_eq!(merged.optimizer_steps(6), [2, 6]);
}
