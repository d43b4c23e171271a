//! `albedo`: material reflectance from LiDAR intensity.
//!
//! The binary is glue: every command parses its flags into a job of the
//! library's `pipeline`, runs it and prints its report. Errors go to stderr with the file named, and exit with status 2.

mod calibrate;
mod characterize;
mod cli;
mod compare;
mod convert;
mod demo;
mod info;
mod normals;
mod output;
mod reflectance;
mod render;
mod roc;
mod segment;
mod simulate;
mod view;

use clap::Parser;
use std::process::ExitCode;

/// Keeps freed memory in the process for reuse. The stages allocate and
/// free arrays of hundreds of MB in turn (read buffer, sort keys, kd-tree,
/// fits, outputs, write buffers); glibc maps each from the kernel and
/// unmaps it when freed, so every stage faulted its memory in afresh: 1.3 s
/// of kernel time for normals on 10M points on this project's machine, 0.8 s
/// with this, for 200 MB more peak memory (1.33 GB, Open3D 1.51 GB).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only sets allocator parameters; it is called before
    // any other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

fn main() -> ExitCode {
    keep_freed_memory();
    let args = cli::Cli::parse();
    let result = match args.command {
        cli::Command::Info(a) => info::run(a),
        cli::Command::Convert(a) => convert::run(a),
        cli::Command::Normals(a) => normals::run(a),
        cli::Command::Simulate(a) => simulate::run(a),
        cli::Command::Calibrate(a) => calibrate::run(a),
        cli::Command::Characterize(a) => characterize::run(a),
        cli::Command::Reflectance(a) => reflectance::run(a),
        cli::Command::Segment(a) => segment::run(a),
        cli::Command::Roc(a) => roc::run(a),
        cli::Command::Compare(a) => compare::run(a),
        cli::Command::Render(a) => render::run(a),
        cli::Command::View(a) => view::run(a),
        cli::Command::Demo(a) => demo::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            output::print_error(&e);
            ExitCode::from(2)
        }
    }
}
