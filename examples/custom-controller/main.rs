//! A controller of one's own, with the whole `cubli` command line: a PD on the attitude,
//! registered as `my-pd`.
//!
//! ```text
//! cargo run --release --example custom-controller -- run scenes/paper-balance.ron --controller my-pd
//! cargo run --release --example custom-controller -- compare --controllers my-pd,lqr
//! cargo run --release --example custom-controller -- run examples/custom-controller/my-pd.ron
//! ```
//!
//! A scene names it as `controller: Custom(name: "my-pd", settings: (kp: (16, 16, 4)))`;
//! settings left out take `PdSettings::default()`.

use cubli::control::registry::{Context, Registry};
use cubli::control::{Command, Controller};
use cubli::model::CubeState;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The gains, as a scene writes them (N m/rad, N m s/rad, about x_B, y_B, z_B).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default)]
struct PdSettings {
    kp: [f64; 3],
    kd: [f64; 3],
}

impl Default for PdSettings {
    fn default() -> Self {
        Self {
            kp: [16.0, 16.0, 4.0],
            kd: [1.3, 1.3, 0.4],
        }
    }
}

/// Body torque -kp theta - kd omega, towards the scene's reference attitude.
struct Pd {
    gains: PdSettings,
    reference: cubli::control::Reference,
}

impl Controller for Pd {
    fn name(&self) -> &'static str {
        "my-pd"
    }

    fn update(&mut self, measured: &CubeState, _dt: f64) -> Command {
        let error = self.reference.at(measured.t) - measured.angles();
        let (kp, kd) = (Vector3::from(self.gains.kp), Vector3::from(self.gains.kd));
        Command::BodyTorque(kp.component_mul(&error) - kd.component_mul(&measured.omega))
    }
}

fn build(settings: &PdSettings, cx: &Context) -> Result<Box<dyn Controller>, String> {
    if settings
        .kp
        .iter()
        .chain(&settings.kd)
        .any(|g| g.is_nan() || *g < 0.0)
    {
        return Err(format!("gains must be non-negative, got {settings:?}"));
    }
    Ok(Box::new(Pd {
        gains: settings.clone(),
        reference: cx.reference,
    }))
}

fn main() -> std::process::ExitCode {
    cubli::cli::main_with(Registry::new().register("my-pd", "a PD on the attitude", build))
}
