//! Shared helpers of the integration tests (`tests/tests/it/`): loading the float64 test
//! vectors of `tests/vectors/` and the f32 tolerances of their README, running the CLI,
//! workspace buffers, Algorithm 2's settings, tables of error cases ([`table`]), the
//! proptest strategies ([`strategies`]) and the async loop's expert and executor
//! ([`asynch`]).

pub mod asynch;
pub mod reference;
pub mod strategies;
pub mod table;

use std::collections::HashSet;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::Mutex;

use active_irl::io::{self, MdpFile};
use active_irl_core::posterior::Inference;
use active_irl_core::sampler::{LocalOptions, LocalProposal, OffBox};
use active_irl_core::{MapOptions, Pair, WorkspaceMut};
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
            // The profile's folder is named after it (`debug` for `dev`): `release`, or the
            // `mutants` profile of scripts/mutants, builds the binary of the mutated code.
            let profile = dir
                .file_name()
                .and_then(|n| n.to_str())
                .filter(|&n| n != "debug");
            let mut build = std::process::Command::new(env!("CARGO"));
            build.args([
                "build",
                "--quiet",
                "-p",
                "active-irl",
                "--bin",
                "active-irl",
            ]);
            if let Some(profile) = profile {
                build.args(["--profile", profile]);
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
/// All tests run in one process, so a name may be taken only once: a second use panics
/// rather than letting two tests share a folder.
pub fn temp_dir(test: &str) -> PathBuf {
    static TAKEN: Mutex<Option<HashSet<String>>> = Mutex::new(None);
    let fresh = TAKEN
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .get_or_insert_with(HashSet::new)
        .insert(test.to_string());
    assert!(fresh, "temp_dir({test:?}) is already used by another test");
    let dir = std::env::temp_dir().join(format!("active-irl-tests-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Runs the CLI with `args`.
pub fn run_cli<S: AsRef<OsStr>>(args: &[S]) -> Output {
    cli().args(args).output().expect("the CLI runs")
}

/// Runs the CLI with `args` and asserts that it succeeded (showing its stderr otherwise).
pub fn run_ok<S: AsRef<OsStr> + std::fmt::Debug>(args: &[S]) -> Output {
    let out = run_cli(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs the CLI with `args` (which should hold `--json`) and parses its stdout.
pub fn run_json<S: AsRef<OsStr> + std::fmt::Debug>(args: &[S]) -> Value {
    let out = run_ok(args);
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{args:?}: stdout is not JSON: {e}"))
}

/// Asserts that a CLI run was an input error: exit code 2, nothing on stdout, no panic, and
/// every one of `fragments` on stderr. `what` names the case in the messages.
pub fn assert_input_error(out: &Output, what: &str, fragments: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{what}: exit code; stderr: {stderr}"
    );
    assert!(out.stdout.is_empty(), "{what}: partial result on stdout");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    for fragment in fragments {
        assert!(
            stderr.contains(fragment),
            "{what}: {fragment:?} not named: {stderr}"
        );
    }
}

/// `template` with every argument that is exactly one of the `vars`' names (`"{mdp}"`)
/// replaced by its value.
pub fn fill_args(template: &[&str], vars: &[(&str, &str)]) -> Vec<String> {
    template
        .iter()
        .map(|arg| {
            let value = vars.iter().find(|(name, _)| name == arg).map(|(_, v)| *v);
            value.unwrap_or(arg).to_string()
        })
        .collect()
}

/// Writes the vector's MDP and demonstration to `<temp>/<test>-<name>/case.{mdp,demo}.json`;
/// returns their paths.
pub fn write_case(test: &str, v: &Vector) -> (String, String) {
    let dir = temp_dir(&format!("{test}-{}", v.name));
    let mdp = dir.join("case.mdp.json");
    let demo = dir.join("case.demo.json");
    std::fs::write(&mdp, serde_json::to_vec(&v.json["mdp"]).unwrap()).unwrap();
    std::fs::write(&demo, serde_json::to_vec(&v.json["demo"]).unwrap()).unwrap();
    (mdp.display().to_string(), demo.display().to_string())
}

/// The paper's quadratic problem: `gen quadratic` written to `dir`, and the paper's initial
/// demonstration (`vectors/files/quadratic1d_paper.demo.csv`: right at x = -1, -0.9, -0.8,
/// left at 0.8, 0.9, 1). Returns the two paths.
pub fn quadratic_files(dir: &Path) -> (String, String) {
    let out = run_ok(&["gen", "quadratic"]);
    let mdp = dir.join("quadratic.mdp.json");
    std::fs::write(&mdp, &out.stdout).unwrap();
    let demo = vectors_dir().join("files/quadratic1d_paper.demo.csv");
    (mdp.display().to_string(), demo.display().to_string())
}

/// A smooth 4 x 4 grid-world (`gen gridworld --reward smooth --seed 2`) written to `dir`,
/// and a demonstration of its greedy policy at states 0, 5, 10 and 15. Returns the two paths.
pub fn smooth_grid_files(dir: &Path) -> (String, String) {
    let mdp = dir.join("grid.mdp.json");
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "4",
        "--height",
        "4",
        "--reward",
        "smooth",
        "--seed",
        "2",
    ]);
    std::fs::write(&mdp, &out.stdout).unwrap();
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,E\n5,N\n10,W\n15,S\n").unwrap();
    (
        mdp.to_str().unwrap().to_string(),
        demo.to_str().unwrap().to_string(),
    )
}

/// The bytes of the output file `name` in `dir` (a panic naming it when it cannot be read).
pub fn read_output(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Whether every entry is finite.
pub fn all_finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Owned buffers of a [`WorkspaceMut`] of the documented lengths.
pub struct WorkspaceBuffers {
    floats: Vec<f32>,
    bytes: Vec<u8>,
}

impl WorkspaceBuffers {
    /// Zeroed buffers for `s` states and `a` actions.
    pub fn new(s: usize, a: usize) -> Self {
        WorkspaceBuffers {
            floats: vec![0.0; WorkspaceMut::f32_len(s, a)],
            bytes: vec![0; WorkspaceMut::u8_len(s)],
        }
    }

    /// The workspace over these buffers (`s` and `a` as given to `new`).
    pub fn view(&mut self, s: usize, a: usize) -> WorkspaceMut<'_> {
        WorkspaceMut::from_slices(s, a, &mut self.floats, &mut self.bytes).expect("workspace")
    }
}

/// Algorithm 2 with the default MAP settings and `samples` points of the local sampler in a
/// ball (or Gaussian) of `radius`.
pub fn local_inference(
    radius: f32,
    proposal: LocalProposal,
    off_box: OffBox,
    samples: u32,
) -> Inference {
    Inference::Local {
        map: MapOptions::DEFAULT,
        local: LocalOptions {
            radius,
            proposal,
            off_box,
        },
        samples,
    }
}
