//! active-irl on the host: the file formats (`io`), the command line (`cli`) and the paper's
//! experiments, over the allocation-free `active-irl-core`.
pub mod active;
pub mod cli;
pub mod experiments;
pub mod io;
pub mod optimal;
pub mod posterior;
