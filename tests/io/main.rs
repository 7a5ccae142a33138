//! Formats and commands: bad input refused clearly, CSV import, parser
//! properties, batch processing of archives.

#[path = "../common/mod.rs"]
mod common;

mod bad_input;
mod bad_phase;
mod batch;
mod import;
mod import_phase;
mod lean;
mod numpy_peers;
mod parser_props;
mod quiet;
mod stream;
