//! The laws' gains as the configuration frame lays them out ([`crate::message::Law`]), both
//! directions in one place: what the simulator writes and a board reads cannot disagree.

use cubli_control::fuzzy_pid::FuzzyPidGains;
use cubli_control::pid::PidGains;

/// The PID's gains on the wire: `kp[3], ki[3], kd[3], tf, i_limit`.
pub fn pid_to_wire(g: &PidGains<f32>) -> [f32; 11] {
    let mut out = [0.0; 11];
    out[..3].copy_from_slice(&g.kp);
    out[3..6].copy_from_slice(&g.ki);
    out[6..9].copy_from_slice(&g.kd);
    out[9] = g.tf;
    out[10] = g.i_limit;
    out
}

/// The inverse of [`pid_to_wire`].
pub fn pid_from_wire(w: &[f32; 11]) -> PidGains<f32> {
    let three = |k: usize| [w[k], w[k + 1], w[k + 2]];
    PidGains {
        kp: three(0),
        ki: three(3),
        kd: three(6),
        tf: w[9],
        i_limit: w[10],
    }
}

/// The fuzzy PID's gains on the wire: the PID's 11 base gains, then `ke[3], kec[3], ku_p[3],
/// ku_i[3], ku_d[3]`.
pub fn fuzzy_pid_to_wire(g: &FuzzyPidGains<f32>) -> [f32; 26] {
    let mut out = [0.0; 26];
    out[..11].copy_from_slice(&pid_to_wire(&g.base));
    for (k, x) in [g.ke, g.kec, g.ku_p, g.ku_i, g.ku_d].iter().enumerate() {
        out[11 + 3 * k..14 + 3 * k].copy_from_slice(x);
    }
    out
}

/// The inverse of [`fuzzy_pid_to_wire`].
pub fn fuzzy_pid_from_wire(w: &[f32; 26]) -> FuzzyPidGains<f32> {
    let three = |k: usize| [w[k], w[k + 1], w[k + 2]];
    let mut base = [0.0; 11];
    base.copy_from_slice(&w[..11]);
    FuzzyPidGains {
        base: pid_from_wire(&base),
        ke: three(11),
        kec: three(14),
        ku_p: three(17),
        ku_i: three(20),
        ku_d: three(23),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_come_back_as_they_went() {
        let w: [f32; 26] = core::array::from_fn(|k| k as f32 + 0.5);
        assert_eq!(fuzzy_pid_to_wire(&fuzzy_pid_from_wire(&w)), w);
        let g = fuzzy_pid_from_wire(&w);
        assert_eq!(
            (g.base.kp, g.base.i_limit, g.ke[0], g.ku_d[2]),
            ([0.5, 1.5, 2.5], 10.5, 11.5, 25.5)
        );
        let p: [f32; 11] = core::array::from_fn(|k| -(k as f32));
        assert_eq!(pid_to_wire(&pid_from_wire(&p)), p);
    }
}
