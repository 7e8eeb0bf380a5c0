//! The cube's way over the floor: where its centre goes, and the steps of a walk, each the
//! cube coming to lie still on a face other than the one it last lay still on. Measured on the
//! states alone, whatever moved the cube.

use crate::model::faces::{self, Face};
use crate::model::{CubeState, Model};

/// The track so far.
#[derive(Debug, Clone, Default)]
pub struct Track {
    /// The centre's floor position (x, y in W) at the first state, m.
    pub start_xy: Option<[f64; 2]>,
    /// The centre's floor position at the last state, m.
    pub last_xy: [f64; 2],
    /// The centre's path length over the floor, m.
    pub distance_m: f64,
    /// When each step ended: the cube still on a new face, s.
    pub steps_at_s: Vec<f64>,
    /// The face it last lay still on.
    lying: Option<Face>,
}

/// What a state did to the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Moved {
    /// Nothing new.
    No,
    /// A step ended: the cube lies still on a new face.
    Step,
}

impl Track {
    /// Takes in the next state.
    pub fn observe(&mut self, model: &Model, s: &CubeState) -> Moved {
        let c = s.com_position(model);
        let xy = [c.x, c.y];
        match self.start_xy {
            None => self.start_xy = Some(xy),
            Some(_) => {
                self.distance_m += (xy[0] - self.last_xy[0]).hypot(xy[1] - self.last_xy[1]);
            }
        }
        self.last_xy = xy;
        let down = faces::face_down(model, &s.q);
        if !faces::lying_still(model, s, down) {
            return Moved::No;
        }
        let moved = match self.lying {
            Some(f) if f != down => {
                self.steps_at_s.push(s.t);
                Moved::Step
            }
            _ => Moved::No,
        };
        self.lying = Some(down);
        moved
    }

    /// How far the centre ended from where it started over the floor, m.
    pub fn displacement_m(&self) -> f64 {
        self.start_xy.map_or(0.0, |s| {
            (self.last_xy[0] - s[0]).hypot(self.last_xy[1] - s[1])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Pose, Wheel};

    #[test]
    fn a_step_is_a_new_face_lying_still() {
        let m = Model::default();
        let mut t = Track::default();
        let lie = |w: Wheel, time: f64| CubeState {
            t: time,
            q: Pose::Face(w).attitude(&m),
            ..CubeState::upright()
        };
        assert_eq!(t.observe(&m, &lie(Wheel::B, 0.0)), Moved::No);
        assert_eq!(t.observe(&m, &lie(Wheel::B, 0.1)), Moved::No);
        // Moving is no step; lying still on another face is.
        let mut rolling = lie(Wheel::A, 0.2);
        rolling.omega.x = 1.0;
        assert_eq!(t.observe(&m, &rolling), Moved::No);
        assert_eq!(t.observe(&m, &lie(Wheel::A, 0.3)), Moved::Step);
        assert_eq!(t.observe(&m, &lie(Wheel::A, 0.4)), Moved::No);
        assert_eq!(t.steps_at_s, vec![0.3]);
    }
}
