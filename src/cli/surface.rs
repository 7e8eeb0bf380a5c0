//! `cubli surface`: the control surface of one fuzzy output over (e, ec) in [-6, 6] x [-6, 6],
//! like MATLAB's gensurf.

use std::path::{Path, PathBuf};

use crate::control::Defuzz;
use crate::error::Error;
use crate::experiment::{budget, surface};
use crate::record::file;
use crate::scene;

use super::common::{DefuzzArg, LargeArgs, SurfaceOutput, admit, emit, positive_number};

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct SurfaceArgs {
    /// Which correction: kp, ki or kd.
    #[arg(long, value_enum)]
    pub output: SurfaceOutput,
    /// Defuzzifier: centroid (exact), sampled (MATLAB's 101-point sum) or weighted-average
    /// (the paper's eq. 12).
    #[arg(long, value_enum, default_value = "centroid")]
    pub defuzz: DefuzzArg,
    /// Grid spacing on both inputs (positive).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true,
          value_parser = positive_number)]
    pub step: f64,
    /// A rule file instead of the paper's embedded assets/fuzzy-pid.ron.
    #[arg(long, value_name = "FILE")]
    pub rules: Option<PathBuf>,
    /// Write columns e, ec, value to this CSV file instead of printing a coarse table.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    #[command(flatten)]
    pub large: LargeArgs,
}

/// Runs the command.
pub fn run(args: SurfaceArgs) -> Result<(), Error> {
    let SurfaceArgs {
        output,
        defuzz,
        step,
        rules,
        csv,
        large,
    } = args;
    let inputs: Vec<PathBuf> = rules.iter().cloned().collect();
    let outputs: Vec<(&str, &Path)> = csv.iter().map(|p| ("--csv", p.as_path())).collect();
    file::check_outputs(&inputs, &outputs)?;
    let engine = match &rules {
        Some(p) => scene::load_rules(p)?,
        None => crate::control::FuzzyEngine::paper(),
    };
    let defuzz = match defuzz {
        DefuzzArg::Centroid => Defuzz::Centroid,
        DefuzzArg::Sampled => Defuzz::Sampled(101),
        DefuzzArg::WeightedAverage => Defuzz::WeightedAverage,
    };
    let cells = surface::Surface::cells(&engine, step).map_err(Error::Usage)?;
    let mut work = budget::Work::inferences(cells, defuzz);
    if let Some(path) = &csv {
        work = work.writing("the CSV", path, cells * 40);
    }
    admit(&work, &large)?;
    let k = output as usize;
    let grid = surface::Surface::compute(&engine, k, defuzz, step).map_err(Error::Usage)?;
    match csv {
        Some(path) => {
            grid.write_csv(&path)?;
            emit(&format!("surface: {}\n", path.display()));
        }
        None => emit(&grid.table(2.0)),
    }
    Ok(())
}
