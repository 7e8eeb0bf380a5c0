//! Command line of the cubli simulator: parses arguments, calls the library, maps errors to
//! messages and exit codes (2 for bad input, 1 for a failed run).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use cubli::error::Error;
use cubli::experiment::{self, RunRequest};
use cubli::plant::PlantKind;
use cubli::scene;

/// Simulator of a cube that balances on one corner with three reaction wheels.
///
/// Scenes are RON files (see scenes/); every field has a default equal to the paper's Table 1.
/// Without a SCENE argument, the embedded scenes/paper-balance.ron is used.
#[derive(Parser)]
#[command(name = "cubli", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlantArg {
    /// The cube and its wheels as a rapier3d-f64 multibody.
    Rapier,
    /// The exact rigid-body equations, RK4.
    Exact,
    /// The paper's Lagrangian model (eq. 11, corrected), RK4.
    Paper,
}

impl From<PlantArg> for PlantKind {
    fn from(p: PlantArg) -> Self {
        match p {
            PlantArg::Rapier => PlantKind::Rapier,
            PlantArg::Exact => PlantKind::Exact,
            PlantArg::Paper => PlantKind::Paper,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and print a summary (final attitude, largest tilt, floor contact).
    ///
    /// A fall is a result: the run stops when a vertex reaches the floor and exits 0.
    Run {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Plant to use instead of the scene's own.
        #[arg(long, value_enum)]
        plant: Option<PlantArg>,
        /// Simulated time in seconds instead of the scene's own.
        #[arg(long, value_name = "S", allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Write the trajectory, one row per step, to this CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
    },
    /// Run a scene on the Rapier plant, replay its voltages into the exact and paper models,
    /// and print their largest differences and the invariant drifts of each plant.
    Crosscheck {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
        /// Write the three trajectories side by side to this CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Keep going after a vertex reaches the floor (no plant models the floor).
        #[arg(long)]
        through_floor: bool,
    },
    /// Validate a scene and print it with every parameter resolved.
    Check {
        /// Scene file (RON). Default: the embedded scenes/paper-balance.ron.
        scene: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

fn load(path: Option<&Path>) -> Result<scene::Scene, Error> {
    Ok(scene::load_or_default(path)?)
}

fn dispatch(command: Command) -> Result<(), Error> {
    match command {
        Command::Run {
            scene,
            plant,
            duration,
            csv,
        } => {
            let scene = load(scene.as_deref())?;
            let request = RunRequest {
                plant: plant.map(Into::into),
                duration,
                csv: csv.clone(),
            };
            let kind = request.plant.unwrap_or(scene.spec.plant);
            println!("scene {} on the {} plant", scene.source, kind.name());
            let summary = experiment::run_scene(&scene, &request)?;
            print!("{summary}");
            if let Some(path) = csv {
                println!("trajectory:     {}", path.display());
            }
            Ok(())
        }
        Command::Crosscheck {
            scene,
            csv,
            through_floor,
        } => {
            let scene = load(scene.as_deref())?;
            if let Some(path) = &csv {
                // Fail on an unusable path before the run, not after it.
                cubli::record::file::AtomicFile::create(path).map_err(|source| {
                    Error::CreateOutput {
                        path: path.clone(),
                        source,
                    }
                })?;
            }
            println!("# crosscheck of {}\n", scene.source);
            let check = experiment::crosscheck(&scene, !through_floor)?;
            print!("{check}");
            if let Some(path) = csv {
                check.write_csv(&path)?;
                println!("\ntrajectories: {}", path.display());
            }
            Ok(())
        }
        Command::Check { scene } => {
            let scene = load(scene.as_deref())?;
            println!("# {} is valid; resolved:", scene.source);
            let text = ron::ser::to_string_pretty(&scene.spec, ron::ser::PrettyConfig::default())
                .expect("plain data serialises");
            println!("{text}");
            Ok(())
        }
    }
}
