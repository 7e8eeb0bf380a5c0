//! `cubli motor`: a motor's Kt, Kb and Rm from its datasheet (`model::motor::Datasheet`), and
//! the scene lines that give them.

use crate::error::Error;
use crate::model::motor::Datasheet;

use super::common::emit;

// The doc comment of the command is on its `Command` variant, where clap reads it.
#[derive(clap::Args)]
pub struct MotorArgs {
    /// The supply the figures are given at, V.
    #[arg(long, value_name = "V", value_parser = positive, allow_negative_numbers = true)]
    pub volts: f64,
    /// No-load speed at that supply, rpm.
    #[arg(long, value_name = "RPM", value_parser = positive, allow_negative_numbers = true)]
    pub no_load_rpm: Option<f64>,
    /// Stall torque at that supply, N m.
    #[arg(long, value_name = "N_M", value_parser = positive, allow_negative_numbers = true)]
    pub stall_torque: Option<f64>,
    /// Stall current at that supply, A.
    #[arg(long, value_name = "A", value_parser = positive, allow_negative_numbers = true)]
    pub stall_current: Option<f64>,
}

/// A finite number above zero.
fn positive(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("must be a finite number above zero, got {x}")),
        Err(_) => Err(format!("{text:?} is not a number")),
    }
}

/// Runs the command.
pub fn run(args: MotorArgs) -> Result<(), Error> {
    let sheet = Datasheet {
        volts: args.volts,
        no_load: args
            .no_load_rpm
            .map(|rpm| rpm * std::f64::consts::TAU / 60.0),
        stall_torque: args.stall_torque,
        stall_current: args.stall_current,
    };
    let c = sheet.constants().map_err(|why| {
        Error::Usage(format!(
            "cubli motor {why}: give two of --no-load-rpm, --stall-torque and --stall-current"
        ))
    })?;
    // Six figures, and always a real for RON (`24.0`, not `24`).
    let f = |x: f64| {
        let s = crate::format::num(x);
        if s.contains(['.', 'e', 'E']) {
            s
        } else {
            format!("{s}.0")
        }
    };
    emit(&format!(
        "Kt {} N m/A, Kb {} V s/rad, Rm {} ohm\n",
        f(c.kt),
        f(c.kb),
        f(c.rm)
    ));
    if (c.kt - c.kb).abs() > 0.05 * c.kb {
        emit(&format!(
            "note: Kt and Kb differ by {:.1} %: the figures are not of one ideal motor (its \
             friction, its driver, a rounding); the scene takes both as given\n",
            100.0 * (c.kt / c.kb - 1.0)
        ));
    }
    emit(&format!(
        "    params: (kt: {}, kb: {}, rm: {}, v_max: {}),\n",
        f(c.kt),
        f(c.kb),
        f(c.rm),
        f(args.volts)
    ));
    Ok(())
}
