//! Integration tests: one binary, one module per concern.

mod alloc_count;
mod cli;
mod common;
mod control;
mod disturbances;
mod drivers;
mod edge;
mod floor;
mod hardening;
mod jump;
mod limit;
mod moves;
mod outside;
mod physics;
mod pil;
mod precision;
mod recording;
mod registry;
mod sensing;
mod sweep_trust;
mod sweeps;
mod your_robot;
