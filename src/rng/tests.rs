//! The port against numpy's own outputs (tests/data/numpy_rng.json, scripts/numpy_vectors.py).

use super::*;
use serde::Deserialize;

#[derive(Deserialize)]
struct Vectors {
    script: Vec<serde_json::Value>,
    cases: Vec<Case>,
    sequence_entropy: Vec<Sequence>,
}

#[derive(Deserialize)]
struct Case {
    seed: u64,
    state_u32: Vec<u32>,
    state_u64: Vec<u64>,
    raw_u64: Vec<u64>,
    script: Vec<serde_json::Value>,
    continued: Vec<f64>,
}

#[derive(Deserialize)]
struct Sequence {
    entropy: Vec<u64>,
    state_u32: Vec<u32>,
}

fn vectors() -> Vectors {
    let text = include_str!("../../tests/data/numpy_rng.json");
    serde_json::from_str(text).expect("numpy_rng.json parses")
}

#[test]
fn seed_sequence_matches_numpy() {
    for case in vectors().cases {
        let seq = SeedSequence::new(case.seed);
        assert_eq!(
            seq.generate_state_u32(8),
            case.state_u32,
            "seed {}",
            case.seed
        );
        assert_eq!(
            seq.generate_state_u64(4),
            case.state_u64,
            "seed {}",
            case.seed
        );
    }
}

#[test]
fn seed_sequence_of_several_integers_matches_numpy() {
    for case in vectors().sequence_entropy {
        let seq = SeedSequence::from_words(&case.entropy);
        assert_eq!(
            seq.generate_state_u32(8),
            case.state_u32,
            "entropy {:?}",
            case.entropy
        );
    }
}

#[test]
fn pcg64_raw_outputs_match_numpy() {
    for case in vectors().cases {
        let mut rng = numpy_generator(case.seed);
        let raw: Vec<u64> = (0..case.raw_u64.len())
            .map(|_| rng.next_u64_raw())
            .collect();
        assert_eq!(raw, case.raw_u64, "seed {}", case.seed);
    }
}

#[test]
fn generator_draws_match_numpy_bit_for_bit() {
    let v = vectors();
    for case in &v.cases {
        let mut rng = numpy_generator(case.seed);
        for (i, (op, expected)) in v.script.iter().zip(&case.script).enumerate() {
            let op = op.as_array().unwrap();
            let name = op[0].as_str().unwrap();
            match name {
                "uniform" => {
                    let got = rng.uniform(op[1].as_f64().unwrap(), op[2].as_f64().unwrap());
                    assert_eq!(
                        got.to_bits(),
                        expected.as_f64().unwrap().to_bits(),
                        "seed {} draw {i}",
                        case.seed
                    );
                }
                "random" => {
                    let got = rng.random();
                    assert_eq!(
                        got.to_bits(),
                        expected.as_f64().unwrap().to_bits(),
                        "seed {} draw {i}",
                        case.seed
                    );
                }
                "integers" => {
                    let got = rng.integers(op[1].as_i64().unwrap(), op[2].as_i64().unwrap());
                    assert_eq!(
                        got,
                        expected.as_i64().unwrap(),
                        "seed {} draw {i} {op:?}",
                        case.seed
                    );
                }
                other => panic!("unknown op {other}"),
            }
        }
        for (i, expected) in case.continued.iter().enumerate() {
            assert_eq!(
                rng.uniform(-1.0, 1.0).to_bits(),
                expected.to_bits(),
                "seed {} continued {i}",
                case.seed
            );
        }
    }
}

#[test]
fn saved_state_restores_the_same_stream() {
    let mut rng = numpy_generator(99);
    rng.next_u32_buffered();
    let saved = rng.save();
    let mut copy = Pcg64::restore(&saved).unwrap();
    for _ in 0..100 {
        assert_eq!(rng.integers(0, 1000), copy.integers(0, 1000));
        assert_eq!(rng.random().to_bits(), copy.random().to_bits());
    }
    let mut bad = saved.clone();
    bad.inc = "zz".into();
    assert!(Pcg64::restore(&bad).is_err());
}

#[test]
fn purposes_give_different_streams() {
    let mut a = Pcg64::for_purpose(1, 0);
    let mut b = Pcg64::for_purpose(1, 1);
    let mut c = Pcg64::for_purpose(1, 0);
    let (x, y, z) = (a.next_u64_raw(), b.next_u64_raw(), c.next_u64_raw());
    assert_ne!(x, y);
    assert_eq!(x, z);
}
