//! Integration tests: one binary, one module per concern.

mod cli;
mod common;
mod physics;
