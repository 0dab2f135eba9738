//! Reading the PyTorch fixtures written by scripts/torch_fixtures.py (tests/data/torch).

use std::path::PathBuf;

use ndarray::Array2;
use walker::nn::serialize::Loaded;

/// Agreement with PyTorch: absolute below 1, relative above.
pub const TOL: f32 = 1e-5;

pub fn fixture_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/torch")
        .join(format!("{name}.safetensors"))
}

pub fn fixture(name: &str) -> Loaded {
    Loaded::read(&fixture_path(name))
        .unwrap_or_else(|e| panic!("{e} (run scripts/torch_fixtures.py)"))
}

pub fn shape_of(file: &Loaded, name: &str) -> Vec<usize> {
    file.shape(name).unwrap_or_else(|e| panic!("{e}"))
}

/// A 2-d tensor, or a 1-d one as a single row.
pub fn matrix(file: &Loaded, name: &str) -> Array2<f32> {
    let shape = shape_of(file, name);
    let data = file.tensor::<f32>(name, &shape).unwrap();
    let (rows, cols) = match shape.as_slice() {
        [r, c] => (*r, *c),
        [n] => (1, *n),
        other => panic!("{name}: shape {other:?}"),
    };
    Array2::from_shape_vec((rows, cols), data).unwrap()
}

pub fn vector(file: &Loaded, name: &str) -> Vec<f32> {
    let shape = shape_of(file, name);
    file.tensor::<f32>(name, &shape).unwrap()
}

pub fn scalar(file: &Loaded, name: &str) -> f32 {
    vector(file, name)[0]
}

pub fn within(what: &str, ours: impl IntoIterator<Item = f32>, theirs: &[f32], tol: f32) {
    let ours: Vec<f32> = ours.into_iter().collect();
    assert_eq!(ours.len(), theirs.len(), "{what}: length");
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        let tol = tol * b.abs().max(1.0);
        assert!((a - b).abs() <= tol, "{what}[{i}]: ours {a} vs PyTorch {b}");
    }
}

pub fn close(what: &str, ours: impl IntoIterator<Item = f32>, theirs: &[f32]) {
    within(what, ours, theirs, TOL)
}

/// A PyTorch-saved actor (`tests/data/torch/{name}_state.safetensors`) run by `walker act
/// --algo ALGO` on the observations of `{name}_io`: walker's actions and PyTorch's.
pub fn act_on_fixture(algo: &str, name: &str) -> (Vec<f32>, Vec<f32>) {
    let io = fixture(&format!("{name}_io"));
    let obs = io.tensor::<f32>("obs", &[32, 24]).unwrap();
    let expected = io.tensor::<f32>("action", &[32, 4]).unwrap();
    let input: String = obs
        .chunks(24)
        .map(|row| format!("{}\n", serde_json::to_string(row).unwrap()))
        .collect();
    let out = super::cli::walker()
        .args(["act", "--algo", algo, "--actor"])
        .arg(fixture_path(&format!("{name}_state")))
        .write_stdin(input)
        .output()
        .unwrap();
    super::cli::ok(&out);
    let got = String::from_utf8_lossy(&out.stdout)
        .lines()
        .flat_map(|l| serde_json::from_str::<Vec<f32>>(l).unwrap())
        .collect();
    (got, expected)
}
