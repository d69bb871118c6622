//! Which inputs are read: regular files and pipes only, up to a size limit (the CLI's
//! `--max-input-bytes`).

use std::fs::File;
use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use super::InputError;

/// The default of the largest input file read ([`max_input_bytes`]): 64 MiB, far above any
/// MDP the solvers handle in reasonable time (a 100 x 100 grid-world is about 2 MB).
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 64 << 20;

static MAX_INPUT_BYTES: AtomicU64 = AtomicU64::new(DEFAULT_MAX_INPUT_BYTES);

/// Sets the largest input file the readers accept, in bytes (the CLI's `--max-input-bytes`).
pub fn set_max_input_bytes(limit: u64) {
    MAX_INPUT_BYTES.store(limit, Ordering::Relaxed);
}

/// The largest input file the readers accept, in bytes.
pub fn max_input_bytes() -> u64 {
    MAX_INPUT_BYTES.load(Ordering::Relaxed)
}

/// What a path is, for messages: `a regular file`, `a pipe`, `a socket`, `a character
/// device`, `a block device`, `a folder` or `a special file`.
pub fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    let kind = meta.file_type();
    if kind.is_file() {
        return "a regular file";
    }
    if kind.is_dir() {
        return "a folder";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return "a pipe";
        }
        if kind.is_socket() {
            return "a socket";
        }
        if kind.is_char_device() {
            return "a character device";
        }
        if kind.is_block_device() {
            return "a block device";
        }
    }
    "a special file"
}

/// What an input path is, when it is not something to read (a regular file, a pipe or a
/// socket).
fn refused_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    match file_kind(meta) {
        "a regular file" | "a pipe" | "a socket" => None,
        other => Some(other),
    }
}

/// Opens `path` for reading: a regular file or a pipe, nothing else (a device such as
/// `/dev/zero` never ends).
pub fn open_input(file: &str, path: &Path) -> Result<File, InputError> {
    let opened = File::open(path)
        .map_err(|e| InputError::new(file, "", format!("cannot read the file: {e}")))?;
    let meta = opened
        .metadata()
        .map_err(|e| InputError::new(file, "", format!("cannot read the file: {e}")))?;
    if let Some(kind) = refused_kind(&meta) {
        return Err(InputError::new(
            file,
            "",
            format!("is {kind}; give a regular file or a pipe"),
        ));
    }
    Ok(opened)
}

/// Reads all of `reader`, at most [`max_input_bytes`]; `file` names it in errors.
pub fn read_limited(file: &str, reader: impl Read) -> Result<Vec<u8>, InputError> {
    let limit = max_input_bytes();
    let mut bytes = Vec::new();
    reader
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| InputError::new(file, "", format!("cannot read the file: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(file, limit));
    }
    Ok(bytes)
}

fn too_large(file: &str, limit: u64) -> InputError {
    InputError::new(
        file,
        "",
        format!(
            "larger than the input limit of {limit} bytes; raise it with --max-input-bytes \
             if the file is meant to be this large"
        ),
    )
}

/// Reads a regular file or a pipe up to the size limit.
pub(super) fn read_bytes(file: &str, path: &Path) -> Result<Vec<u8>, InputError> {
    let opened = open_input(file, path)?;
    let limit = max_input_bytes();
    if opened
        .metadata()
        .is_ok_and(|m| m.is_file() && m.len() > limit)
    {
        return Err(too_large(file, limit));
    }
    read_limited(file, opened)
}
