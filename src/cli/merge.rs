//! `cubli merge`: join the shards of a sweep (folders written by `sweep --shard`) into one result.

use std::path::PathBuf;

use crate::error::Error;

use super::common::emit;

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// The shards' folders.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Folder for the joined trials.csv, sweep.json and summary.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(args: MergeArgs) -> Result<(), Error> {
    let MergeArgs { shards, out } = args;
    if out.join("trials.csv").exists() || out.join("sweep.json").exists() {
        return Err(Error::Usage(format!(
            "--out {}: holds results already; choose another folder",
            out.display()
        )));
    }
    let (_, summary) = crate::experiment::sweep::merge(&shards, &out)?;
    emit(&summary.to_string());
    emit(&format!("\nresults: {}\n", out.display()));
    summary.all_ran(&out)
}
