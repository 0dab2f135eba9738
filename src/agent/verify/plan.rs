//! config.toml against the plan a comparison made for the run: algorithm, seed, settings,
//! where its networks start.

use super::*;

/// config.toml against the plan: algorithm, seed, settings, where its networks start.
pub(super) fn against_plan(
    path: &Path,
    config: &RunConfig,
    expected: &Expected,
) -> Result<(), VerifyError> {
    if config.algo != expected.algo {
        return Err(bad(
            path,
            format!("a {} run, planned as {}", config.algo, expected.algo),
        ));
    }
    if config.seed != expected.seed {
        return Err(bad(
            path,
            format!("seed {}, planned as seed {}", config.seed, expected.seed),
        ));
    }
    if let Some(settings) = &expected.settings {
        let found = config.settings();
        if found != *settings {
            return Err(bad(
                path,
                format!(
                    "its settings are not the ones planned in compare.toml ({})",
                    settings_difference(settings, &found)
                ),
            ));
        }
    }
    let source = config.init_from.as_ref().map(|i| i.checkpoint.as_str());
    // Plans that record their settings are this walker's, which records sources exactly.
    let same = if expected.settings.is_some() {
        source == expected.init_from.as_deref()
    } else {
        same_source(source, expected.init_from.as_deref())
    };
    if !same {
        return Err(bad(
            path,
            format!(
                "its networks start from {}, planned from {}",
                source.unwrap_or("its seed"),
                expected.init_from.as_deref().unwrap_or("its seed")
            ),
        ));
    }
    Ok(())
}

/// Whether a recorded source is the planned one. Comparisons record it relative to the
/// run's folder (`../td3-seed0-pretrain`); walkers before that recorded the checkpoint as
/// reached from where the comparison ran (`runs/cmp/td3-seed0-pretrain/checkpoint`): the
/// same run when it ends in the planned folder's name.
pub(super) fn same_source(recorded: Option<&str>, planned: Option<&str>) -> bool {
    match (recorded, planned) {
        (None, None) => true,
        (Some(r), Some(p)) => {
            let r = Path::new(r);
            let r = if r.ends_with("checkpoint") {
                r.parent().unwrap_or(r)
            } else {
                r
            };
            r == Path::new(p)
                || Path::new(p)
                    .file_name()
                    .is_some_and(|name| r.ends_with(name))
        }
        _ => false,
    }
}

/// The first fields in which two settings differ, as `field: planned -> found`.
pub(super) fn settings_difference(planned: &RunSettings, found: &RunSettings) -> String {
    let flatten = |s: &RunSettings| -> Vec<(String, String)> {
        let table = toml::Table::try_from(s).expect("settings serialise");
        let mut out = Vec::new();
        for (k, v) in table {
            match v {
                toml::Value::Table(t) => out.extend(
                    t.into_iter()
                        .map(|(k2, v2)| (format!("{k}.{k2}"), v2.to_string())),
                ),
                v => out.push((k, v.to_string())),
            }
        }
        out
    };
    let (a, b) = (flatten(planned), flatten(found));
    let diffs: Vec<String> = a
        .iter()
        .filter_map(|(k, v)| {
            let other = b.iter().find(|(k2, _)| k2 == k).map(|(_, v2)| v2.as_str());
            (other != Some(v.as_str()))
                .then(|| format!("{k}: planned {v}, found {}", other.unwrap_or("nothing")))
        })
        .take(3)
        .collect();
    diffs.join("; ")
}
