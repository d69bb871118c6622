//! Shared helpers of the integration tests: loading the float64 test vectors of
//! `tests/vectors/` and the f32 tolerances of their README.

use std::path::PathBuf;

use active_irl::io::{self, MdpFile};
use active_irl_core::Pair;
use serde_json::Value;

/// The folder of the copied test vectors.
pub fn vectors_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("vectors")
}

/// One gradient/likelihood vector.
pub struct Vector {
    /// The case's name.
    pub name: String,
    /// The whole JSON document.
    pub json: Value,
    /// The MDP, read through the host reader.
    pub mdp: MdpFile,
    /// The demonstration (empty when the vector has none).
    pub demo: Vec<Pair>,
    /// `eta`.
    pub eta: f32,
    /// `theta`, when the MDP has features.
    pub theta: Option<Vec<f32>>,
}

impl Vector {
    /// `expected.<key>` as a flat f64 list (nested lists flattened row-major).
    pub fn expected(&self, key: &str) -> Vec<f64> {
        flatten(&self.json["expected"][key])
    }

    /// `expected.<key>` as a number.
    pub fn expected_scalar(&self, key: &str) -> f64 {
        self.json["expected"][key].as_f64().unwrap_or(f64::NAN)
    }

    /// `q = max(1, max|Q|)` of the README's tolerances.
    pub fn q_scale(&self) -> f64 {
        self.expected("Q")
            .iter()
            .fold(1.0f64, |m, v| m.max(v.abs()))
    }

    /// The demonstration's length `n`.
    pub fn n(&self) -> f64 {
        self.demo.len() as f64
    }

    /// The gradient tolerance: `1e-3 max|expected| + eps32 eta n / (1 - gamma)`.
    pub fn gradient_tolerance(&self, expected: &[f64]) -> f64 {
        let max = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let gamma = self.json["mdp"]["gamma"].as_f64().unwrap_or(0.0);
        1e-3 * max + 1e-4 * self.eta as f64 * self.n() / (1.0 - gamma)
    }
}

/// Flattens nested JSON number lists into one row-major list.
pub fn flatten(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(flatten).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap_or(f64::NAN)],
        _ => Vec::new(),
    }
}

/// Reads `tests/vectors/<name>.json`.
pub fn load_vector(name: &str) -> Vector {
    let path = vectors_dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: Value = serde_json::from_str(&text).expect("vector is JSON");
    let mdp_bytes = serde_json::to_vec(&json["mdp"]).expect("mdp object");
    let mdp = io::parse_mdp(&format!("{name}.mdp"), &mdp_bytes).unwrap_or_else(|e| panic!("{e}"));
    let demo = if json.get("demo").is_some() {
        let demo_bytes = serde_json::to_vec(&json["demo"]).expect("demo object");
        io::parse_demo(&format!("{name}.demo"), &demo_bytes, &mdp).unwrap_or_else(|e| panic!("{e}"))
    } else {
        Vec::new()
    };
    let eta = json["eta"].as_f64().unwrap_or(0.0) as f32;
    let theta = json
        .get("theta")
        .map(|t| flatten(t).into_iter().map(|v| v as f32).collect());
    Vector {
        name: name.to_string(),
        json,
        mdp,
        demo,
        eta,
        theta,
    }
}

/// The names of the gradient/likelihood vectors (those with `expected.V`).
pub const GRADIENT_VECTORS: [&str; 8] = [
    "chain3",
    "grid3x2_det",
    "grid4x4_state_action",
    "grid5x5_slip01",
    "grid10x10_slip02",
    "grid15x15_goal",
    "quadratic1d_paper",
    "quadratic1d_offtarget",
];

/// Asserts `max_i |got_i - want_i| <= tol`, naming the case and the worst index.
pub fn assert_close(case: &str, what: &str, got: &[f32], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{case}: {what}: length");
    let (mut worst, mut at) = (0.0f64, 0usize);
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let e = (g as f64 - w).abs();
        if e > worst || e.is_nan() {
            worst = e;
            at = i;
        }
    }
    assert!(
        worst <= tol,
        "{case}: {what}[{at}]: got {}, want {}, error {worst:e} > tolerance {tol:e}",
        got[at],
        want[at]
    );
}

/// The `active-irl` binary under test: `$ACTIVE_IRL_BIN` when set (the check script builds
/// the binary once and sets it), otherwise this workspace's binary, built on first use with
/// `cargo build` in the test's profile.
pub fn cli_binary() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            if let Some(bin) = std::env::var_os("ACTIVE_IRL_BIN") {
                return PathBuf::from(bin);
            }
            // target/<profile>/deps/<test> -> target/<profile>/active-irl
            let exe = std::env::current_exe().expect("test executable path");
            let dir = exe
                .parent()
                .and_then(|d| d.parent())
                .expect("target dir")
                .to_path_buf();
            let bin = dir.join(format!("active-irl{}", std::env::consts::EXE_SUFFIX));
            let release = dir.file_name().is_some_and(|n| n == "release");
            let mut build = std::process::Command::new(env!("CARGO"));
            build.args([
                "build",
                "--quiet",
                "-p",
                "active-irl",
                "--bin",
                "active-irl",
            ]);
            if release {
                build.arg("--release");
            }
            let status = build.status().expect("cargo build runs");
            assert!(status.success(), "building the active-irl binary failed");
            bin
        })
        .clone()
}

/// A `Command` for the CLI.
pub fn cli() -> std::process::Command {
    std::process::Command::new(cli_binary())
}

/// A fresh temporary folder for one test (removed by the OS's tmp cleaning, named by test).
pub fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("active-irl-tests-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}
