//! The statistics of many seeds that the field asks for (Agarwal et al. 2021, "Deep RL at the
//! Edge of the Statistical Precipice", the rliable library): the interquartile mean of the
//! seeds' final scores with a 95% bootstrap confidence interval, and for two algorithms the
//! probability that one improves on the other, with its interval.
//!
//! One task (BipedalWalker), so the stratified bootstrap resamples seeds within each
//! algorithm. Resamples come from a generator seeded by the report: the same runs give the
//! same intervals. With one seed there is no interval, and the report says so.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::rng::Pcg64;

/// Bootstrap resamples per interval.
pub const RESAMPLES: usize = 2000;
/// The report's generator for resampling (a purpose of its own, from seed 0).
const BOOTSTRAP_STREAM: u64 = 0xB007;

/// The mean of the middle half: 25% trimmed from each end, as scipy's `trim_mean(x, 0.25)`
/// that rliable uses (`floor(0.25 n)` values cut at each end). None without values.
pub fn iqm(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    let middle = &sorted[cut..sorted.len() - cut];
    Some(middle.iter().sum::<f64>() / middle.len() as f64)
}

/// P(X > Y) over every pair of a score of `x` and one of `y`, ties counting a half (the
/// Mann-Whitney statistic over n m). None when either is empty.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for &a in x {
        for &b in y {
            wins += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(wins / (x.len() * y.len()) as f64)
}

/// A point estimate and its 95% percentile bootstrap interval (None with fewer than 2 seeds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub value: f64,
    pub ci95: Option<(f64, f64)>,
    /// Seeds behind it (per algorithm; the smaller for a comparison).
    pub seeds: usize,
}

impl Estimate {
    pub fn text(&self, digits: usize) -> String {
        match self.ci95 {
            Some((lo, hi)) => format!(
                "{:.digits$} [{lo:.digits$}, {hi:.digits$}] (95% CI, {} seeds)",
                self.value, self.seeds
            ),
            None => format!("{:.digits$} (one seed: no interval exists)", self.value),
        }
    }
}

/// The 2.5% and 97.5% percentiles of `stats` (linear between order statistics, numpy's
/// default).
fn percentile_interval(mut stats: Vec<f64>) -> (f64, f64) {
    stats.sort_by(f64::total_cmp);
    let at = |q: f64| {
        let pos = q * (stats.len() - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        stats[lo] + (stats[hi] - stats[lo]) * (pos - lo as f64)
    };
    (at(0.025), at(0.975))
}

fn resample(values: &[f64], rng: &mut Pcg64, into: &mut Vec<f64>) {
    into.clear();
    into.extend((0..values.len()).map(|_| values[rng.random_range(0..values.len())]));
}

/// A report generator for one purpose (`stream`): the same runs give the same intervals.
pub fn generator(stream: u64) -> Pcg64 {
    Pcg64::for_purpose(stream, BOOTSTRAP_STREAM)
}

/// The 95% percentile-bootstrap interval of the mean of `values` (one per seed), from
/// `resamples` resamples; None with fewer than two values.
pub fn mean_interval(values: &[f64], rng: &mut Pcg64, resamples: usize) -> Option<(f64, f64)> {
    if values.len() < 2 {
        return None;
    }
    let mut sample = Vec::with_capacity(values.len());
    let stats = (0..resamples)
        .map(|_| {
            resample(values, rng, &mut sample);
            sample.iter().sum::<f64>() / sample.len() as f64
        })
        .collect();
    Some(percentile_interval(stats))
}

/// The IQM of `scores` (one per seed) with its bootstrap interval; `stream` tells apart the
/// report's intervals so that each is reproducible on its own.
pub fn iqm_estimate(scores: &[f64], stream: u64) -> Option<Estimate> {
    let value = iqm(scores)?;
    let ci95 = (scores.len() >= 2).then(|| {
        let mut rng = Pcg64::for_purpose(stream, BOOTSTRAP_STREAM);
        let mut sample = Vec::with_capacity(scores.len());
        let stats = (0..RESAMPLES)
            .map(|_| {
                resample(scores, &mut rng, &mut sample);
                iqm(&sample).expect("non-empty")
            })
            .collect();
        percentile_interval(stats)
    });
    Some(Estimate {
        value,
        ci95,
        seeds: scores.len(),
    })
}

/// P(X > Y) with its bootstrap interval (seeds of each resampled on their own).
pub fn improvement_estimate(x: &[f64], y: &[f64], stream: u64) -> Option<Estimate> {
    let value = probability_of_improvement(x, y)?;
    let seeds = x.len().min(y.len());
    let ci95 = (seeds >= 2).then(|| {
        let mut rng = Pcg64::for_purpose(stream, BOOTSTRAP_STREAM);
        let (mut sx, mut sy) = (Vec::new(), Vec::new());
        let stats = (0..RESAMPLES)
            .map(|_| {
                resample(x, &mut rng, &mut sx);
                resample(y, &mut rng, &mut sy);
                probability_of_improvement(&sx, &sy).expect("non-empty")
            })
            .collect();
        percentile_interval(stats)
    });
    Some(Estimate { value, ci95, seeds })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_trims_a_quarter_at_each_end() {
        // scipy.stats.trim_mean([1, 2, 3, 4, 100, -50, 7, 8], 0.25) = 4.0 (2 cut each end).
        assert_eq!(
            iqm(&[1.0, 2.0, 3.0, 4.0, 100.0, -50.0, 7.0, 8.0]),
            Some(4.0)
        );
        // Five values: floor(1.25) = 1 cut each end.
        assert_eq!(iqm(&[5.0, 1.0, 3.0, 2.0, 400.0]), Some(10.0 / 3.0));
        // Fewer than four: nothing cut.
        assert_eq!(iqm(&[1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(iqm(&[]), None);
    }

    #[test]
    fn improvement_counts_pairs_and_half_ties() {
        assert_eq!(
            probability_of_improvement(&[3.0, 4.0], &[1.0, 2.0]),
            Some(1.0)
        );
        assert_eq!(probability_of_improvement(&[1.0], &[2.0]), Some(0.0));
        assert_eq!(
            probability_of_improvement(&[2.0, 0.0], &[2.0, 1.0]),
            Some(0.375)
        );
        assert_eq!(probability_of_improvement(&[], &[1.0]), None);
    }

    #[test]
    fn intervals_are_reproducible_contain_the_estimate_and_need_two_seeds() {
        let scores = [300.1, 139.2, 243.7, 288.0, 206.8];
        let a = iqm_estimate(&scores, 1).unwrap();
        assert_eq!(
            a,
            iqm_estimate(&scores, 1).unwrap(),
            "same seed, same interval"
        );
        let (lo, hi) = a.ci95.unwrap();
        assert!(lo <= a.value && a.value <= hi, "{a:?}");
        assert!(lo >= 139.2 && hi <= 300.1 && lo < hi, "{a:?}");
        assert_ne!(a.ci95, iqm_estimate(&scores, 2).unwrap().ci95);
        let one = iqm_estimate(&[250.0], 1).unwrap();
        assert_eq!((one.value, one.ci95), (250.0, None));
        assert!(one.text(1).contains("no interval exists"));
        let p = improvement_estimate(&scores, &[-100.0, -120.0, -90.0], 3).unwrap();
        assert_eq!(p.value, 1.0);
        assert_eq!(p.ci95, Some((1.0, 1.0)));
        assert_eq!(p.seeds, 3);
    }

    #[test]
    fn a_mean_interval_brackets_the_mean_and_needs_two_values() {
        let values = [10.0, 20.0, 30.0, 40.0];
        let (lo, hi) = mean_interval(&values, &mut generator(1), 1000).unwrap();
        assert!(
            (10.0..25.0).contains(&lo) && hi > 25.0 && hi <= 40.0,
            "{lo} {hi}"
        );
        assert_eq!(
            mean_interval(&values, &mut generator(1), 1000),
            Some((lo, hi)),
            "seeded: reproducible"
        );
        assert_eq!(
            mean_interval(&[5.0, 5.0], &mut generator(2), 100),
            Some((5.0, 5.0))
        );
        assert_eq!(mean_interval(&[5.0], &mut generator(2), 100), None);
    }
}
