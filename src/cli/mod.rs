//! The binary's modules: the arguments ([`args`]), one module per command
//! (its `run`), what the commands share ([`common`]), and the stderr
//! [`logger`] and [`progress`] bars.

pub mod accuracy;
pub mod args;
pub mod bench;
pub mod cache;
pub mod common;
pub mod gallery;
pub mod info;
pub mod logger;
pub mod profile;
pub mod progress;
pub mod reference;
pub mod render;
pub mod report;
pub mod selftest;
pub mod techniques;
pub mod vdm;
pub mod view;
