//! active-irl on the host: file formats, CLI and experiments over `active-irl-core`.
pub mod io;
