//! Every byte the CLI writes goes through here: the terminal streams ([`stdout`], [`stderr`])
//! and the output files ([`write_atomic`]). Each write is fallible: a closed pipe on stdout
//! ends the command quietly ([`CliError::closed_pipe`]), any other failure (a full disk) is an
//! error that names the stream or the file. An output file is written to a temporary file in
//! its folder and renamed into place, so it is there whole or not at all.

use std::io::Write;
use std::path::Path;

use crate::errors::CliError;

/// Writes `text` to stdout and flushes it. A closed pipe (`| head`) is
/// [`CliError::closed_pipe`]; any other failure (stdout on a full disk) is a failure naming
/// stdout.
pub fn stdout(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| stream_error("stdout", e))
}

/// Writes `text` to stderr (unbuffered). Errors as for [`stdout`]; callers that report an
/// error on stderr already ignore a failure of stderr itself, as there is nowhere left to say
/// it.
pub fn stderr(text: &str) -> Result<(), CliError> {
    let mut err = std::io::stderr().lock();
    err.write_all(text.as_bytes())
        .and_then(|()| err.flush())
        .map_err(|e| stream_error("stderr", e))
}

fn stream_error(stream: &str, e: std::io::Error) -> CliError {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        CliError::closed_pipe()
    } else {
        CliError::failure(format!("writing to {stream}: {e}"))
    }
}

/// Writes `contents` to `path` whole or not at all: into a temporary file in the same folder
/// (`.NAME.XXXXXX.tmp`), synced, then renamed over `path`. An interrupted write leaves at most
/// the temporary file, never a half-written `path`.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), CliError> {
    let shown = path.display();
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        CliError::failure(format!("{shown}: cannot {what}: {e}"))
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut builder = tempfile::Builder::new();
    let prefix = format!(".{name}.");
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // As `File::create` would: read-write for all, less the umask.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut temp = builder
        .tempfile_in(dir)
        .map_err(|e| fail("create a temporary file beside it", &e))?;
    temp.write_all(contents)
        .and_then(|()| temp.as_file().sync_all())
        .map_err(|e| fail("write", &e))?;
    temp.persist(path)
        .map_err(|e| fail("move the written file into place", &e.error))?;
    Ok(())
}
