//! Ghosts: second cubes drawn translucent beside the main one, another plant driven by the
//! same voltages or the attitude estimate.

use crate::model::CubeState;
use crate::plant::PlantKind;

/// Where a ghost's states come from.
pub enum GhostSource {
    /// The run's ghost plant number k, driven by the same input ([`StepRecord::ghosts`]).
    Stepped(usize),
    /// States recorded beforehand, one per record.
    Recorded(Vec<CubeState>),
    /// What the controller was given ([`StepRecord::measured`]): the estimated attitude.
    Measured,
}

/// A second cube drawn translucent beside the main one: another plant, or the estimate.
pub struct Ghost {
    /// The plant it runs; `None` for the attitude estimate.
    pub kind: Option<PlantKind>,
    /// Which plant the ghost runs.
    pub source: GhostSource,
}

impl Ghost {
    /// The estimated attitude, drawn as a second cube.
    pub fn estimate() -> Self {
        Self {
            kind: None,
            source: GhostSource::Measured,
        }
    }
}

/// What the recorder draws of a ghost.
#[cfg(feature = "viewer")]
impl Ghost {
    pub(super) fn name(&self) -> &'static str {
        self.kind.map(PlantKind::name).unwrap_or("estimate")
    }

    pub(super) fn root(&self) -> String {
        format!("world/ghost_{}", self.name())
    }

    pub(super) fn difference_path(&self) -> &'static str {
        match self.kind {
            Some(PlantKind::Rapier) => "plots/difference/rapier",
            Some(PlantKind::RapierRigid) => "plots/difference/rapier-rigid",
            Some(PlantKind::Exact) => "plots/difference/exact",
            Some(PlantKind::Paper) => "plots/difference/paper",
            None => "plots/difference/estimate",
        }
    }

    pub(super) fn state(&self, r: &crate::sim::StepRecord, k: usize) -> Option<CubeState> {
        match &self.source {
            GhostSource::Stepped(i) => r.ghosts.get(*i).copied().flatten(),
            GhostSource::Recorded(v) => v.get(k).copied(),
            GhostSource::Measured => Some(r.measured),
        }
    }
}
