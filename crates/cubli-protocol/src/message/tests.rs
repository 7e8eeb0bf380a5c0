//! The messages' encodings: sizes, round trips, refusals of what does not decode.

use super::*;

fn sample_rules() -> Rules {
    let mut v = Variable {
        min: -3.0,
        max: 3.0,
        n: 3,
        terms: [(0, [0.0; 4]); MAX_TERMS],
    };
    v.terms[0] = (2, [-2.0, -1.0, 0.0, 0.0]);
    v.terms[1] = (0, [-1.0, 0.0, 1.0, 0.0]);
    v.terms[2] = (3, [1.0, 2.0, 0.0, 0.0]);
    let mut rules = [[[0u8; MAX_TERMS]; MAX_TERMS]; 3];
    rules[1][2][0] = 2;
    Rules {
        variables: [v; 5],
        rules,
    }
}

#[test]
fn every_message_round_trips() {
    let drive = Drive {
        saturation: 1,
        ..Drive::sample()
    };
    let laws = [
        Law::Pid([0.5; 11]),
        Law::FuzzyPid {
            gains: [1.5; 26],
            defuzz: 1,
            samples: 101,
            rules: sample_rules(),
        },
        Law::Lqr {
            k: [2.0; 24],
            a: [0.25; 9],
        },
    ];
    let inputs = [
        Input::Measured,
        Input::Estimated {
            kp: 2.0,
            ki: 0.1,
            q0: [1.0, 0.0, 0.0, 0.0],
        },
    ];
    let recoveries = [None, Some([7.5, 0.4, 0.2, 0.1, f32::INFINITY, 5.2])];
    for law in laws {
        for input in inputs {
            for recovery in recoveries {
                let c = Config {
                    drive,
                    dt: 1e-3,
                    control_dt: 2e-3,
                    input,
                    law,
                    recovery,
                };
                let mut buf = [0u8; crate::MAX_PAYLOAD];
                let bytes = c.encode(&mut buf).unwrap();
                assert_eq!(Config::decode(bytes), Ok(c));
                assert_eq!(
                    Config::decode(&bytes[..bytes.len() - 1]),
                    Err(Malformed::Short)
                );
            }
        }
    }
    let s = Step {
        control: true,
        reference: [0.1, 0.2, 0.3],
        q: [1.0, 0.0, 0.0, 0.0],
        omega: [1.0, 2.0, 3.0],
        force: Some([0.0, 0.0, 9.81]),
        wheel_speed: [4.0, 5.0, 6.0],
    };
    assert_eq!(Step::decode(&s.encode()), Ok(s));
    let r = Reply {
        volts: [1.0, -2.0, 3.0],
        ticks: 12345,
        ..Reply::default()
    };
    assert_eq!(Reply::decode(&r.encode()), Ok(r));
    let ready = Ready {
        ticks: 1,
        reserved: 0,
        clock_hz: 168_000_000,
    };
    assert_eq!(Ready::decode(&ready.encode()), Ok(ready));
    let no = Refusal {
        code: RefusalCode::Config,
        version: 1,
        seq: 9,
    };
    assert_eq!(Refusal::decode(&no.encode()), Ok(no));
}

#[test]
fn the_largest_configuration_fits_a_frame() {
    let mut rules = sample_rules();
    for v in rules.variables.iter_mut() {
        v.n = MAX_TERMS as u8;
    }
    let c = Config {
        drive: Drive {
            a: [0.0; 9],
            rm: 1.0,
            kt: 1.0,
            kb: 1.0,
            v_max: 1.0,
            i_max: 1.0,
            failed_wheel: 0,
            saturation: 0,
        },
        dt: 1e-3,
        control_dt: 1e-3,
        input: Input::Estimated {
            kp: 1.0,
            ki: 1.0,
            q0: [1.0, 0.0, 0.0, 0.0],
        },
        law: Law::FuzzyPid {
            gains: [0.0; 26],
            defuzz: 0,
            samples: 0,
            rules,
        },
        recovery: Some([0.0; 6]),
    };
    let mut buf = [0u8; crate::MAX_PAYLOAD];
    assert!(c.encode(&mut buf).is_some());
}
