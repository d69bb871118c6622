//! The copied vectors in `tests/vectors/` are byte-for-byte those of `../shared/vectors`
//! when that folder exists beside the checkout (it does on the developers' machines and in CI;
//! a user's fresh clone has only the copy, and this test then checks nothing but the copy).

use std::path::Path;

fn files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("readable dir") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push(path.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn the_copied_vectors_equal_the_shared_ones() {
    let copy = active_irl_tests::vectors_dir();
    let copied = files(&copy);
    assert!(
        copied.len() >= 14,
        "tests/vectors holds the vectors: {copied:?}"
    );
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/vectors");
    if !shared.is_dir() {
        eprintln!("no shared/vectors beside the checkout: only the copy is checked");
        return;
    }
    assert_eq!(files(&shared), copied, "the same files");
    for name in &copied {
        let a = std::fs::read(shared.join(name)).unwrap();
        let b = std::fs::read(copy.join(name)).unwrap();
        assert!(
            a == b,
            "tests/vectors/{name} differs from shared/vectors/{name}: copy it again"
        );
    }
}
