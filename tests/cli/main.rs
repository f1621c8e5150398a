//! The `daelstm` binary as a user runs it: real files in, named errors for bad ones.
//!
//! One module per subcommand, each holding the tests of what that subcommand does; what several
//! of them share is in `helpers` (and, with the other test binaries, in `tests/common`).

#[path = "../common/mod.rs"]
mod common;
mod helpers;

mod data;
mod demo;
mod drive;
mod export;
mod predict;
mod resume;
mod score;
mod train;
