//! `docs/FORMATS.md` begins with the whole of `../shared/FORMATS.md`, byte for byte, when that
//! file exists beside the checkout (it does on the developers' machines and in CI; a user's
//! fresh clone has only the copy, and this test then checks only that the page is there and
//! starts as the shared file does). The project's additions follow the copy.

use std::path::Path;

#[test]
fn formats_page_begins_with_the_shared_formats() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let page_path = root.join("docs/FORMATS.md");
    let page = std::fs::read(&page_path).expect("docs/FORMATS.md is in the repository");
    assert!(
        page.starts_with(b"# File formats"),
        "docs/FORMATS.md must start with the shared file's title `# File formats`"
    );
    let shared_path = root.join("../shared/FORMATS.md");
    let Ok(shared) = std::fs::read(&shared_path) else {
        eprintln!("no shared/FORMATS.md beside the checkout: only the page's start is checked");
        return;
    };
    if page.starts_with(&shared) {
        return;
    }
    let differs_at = page
        .iter()
        .zip(&shared)
        .position(|(a, b)| a != b)
        .unwrap_or(page.len().min(shared.len()));
    let line = 1 + shared[..differs_at].iter().filter(|&&b| b == b'\n').count();
    panic!(
        "docs/FORMATS.md does not begin with shared/FORMATS.md ({} bytes): they differ from \
         byte {differs_at} (line {line} of the shared file); copy the shared file over the \
         start of the page again and keep the project's additions after it",
        shared.len()
    );
}
