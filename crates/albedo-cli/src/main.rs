//! `albedo`: material reflectance from LiDAR intensity.
//!
//! The binary is glue: every command parses its flags, calls the library and
//! prints. Errors go to stderr with the file named, and exit with status 2.

mod calibrate;
mod characterize;
mod cli;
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
mod stages;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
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
        cli::Command::Render(a) => render::run(a),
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
