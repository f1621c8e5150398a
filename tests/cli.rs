//! The `daelstm` binary as a user runs it.
