//! The messages' encodings: sizes, round trips, refusals of what does not decode.

use super::*;

use cubli_control::allocation::Saturation;
use cubli_control::fuzzy::{Defuzz, Shape};
use cubli_control::fuzzy_pid::FuzzyPidGains;
use cubli_control::pid::PidGains;
use cubli_control::recovery::RecoveryGains;

fn sample_rules() -> Rules {
    let mut v = Variable {
        min: -3.0,
        max: 3.0,
        n: 4,
        terms: [Shape::Triangle(0.0, 0.0, 0.0); MAX_TERMS],
    };
    v.terms[0] = Shape::LeftShoulder(-2.0, -1.0);
    v.terms[1] = Shape::Triangle(-1.0, 0.0, 1.0);
    v.terms[2] = Shape::Trapezoid(0.0, 1.0, 1.5, 2.0);
    v.terms[3] = Shape::RightShoulder(1.0, 2.0);
    let mut rules = [[[0u8; MAX_TERMS]; MAX_TERMS]; 3];
    rules[1][2][0] = 2;
    Rules {
        variables: [v; 5],
        rules,
    }
}

/// A counted input: two IMUs, the second turned about z, fused by their weights.
fn counted_input() -> Input {
    use cubli_control::counts::{CountedImu, Fusion, MAX_IMUS};
    let along = CountedImu {
        gyro_lsb: 1.0e-3,
        accel_lsb: 4.8e-3,
        to_body: None,
    };
    let turned = CountedImu {
        to_body: Some(nalgebra::Matrix3::new(
            0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        )),
        ..along
    };
    let mut weights = [0.0; MAX_IMUS];
    weights[..2].copy_from_slice(&[0.75, 0.25]);
    Input::Counted {
        kp: 2.0,
        ki: 0.2,
        q0: [1.0, 0.0, 0.0, 0.0],
        sensors: Sensors::new(&[along, turned], Fusion::Intercept(weights), 0.003, 5).unwrap(),
    }
}

fn pid_gains(x: f32) -> PidGains<f32> {
    PidGains {
        kp: [x, 2.0 * x, 3.0 * x],
        ki: [4.0 * x; 3],
        kd: [-x; 3],
        tf: 0.01,
        i_limit: 1.5,
    }
}

fn fuzzy_gains() -> FuzzyPidGains<f32> {
    FuzzyPidGains {
        base: pid_gains(0.5),
        ke: [1.0; 3],
        kec: [2.0; 3],
        ku_p: [3.0; 3],
        ku_i: [4.0; 3],
        ku_d: [5.0; 3],
    }
}

#[test]
fn configurations_round_trip() {
    let drives = [
        Drive {
            saturation: Saturation::TiltFirst,
            ..Drive::sample()
        },
        Drive {
            failed_wheel: Some(2),
            ..Drive::sample()
        },
    ];
    let laws = [
        Law::Pid(pid_gains(0.5)),
        Law::FuzzyPid {
            gains: fuzzy_gains(),
            defuzz: Defuzz::Sampled(101),
            rules: sample_rules(),
        },
        Law::FuzzyPid {
            gains: fuzzy_gains(),
            defuzz: Defuzz::WeightedAverage,
            rules: sample_rules(),
        },
        Law::Lqr {
            k: [2.0; 24],
            a: [0.25; 9],
        },
        Law::Nonlinear {
            body: [1.4, 0.135, 9.81, 0.00155],
            j: [0.5; 9],
            a: [0.25; 9],
            gains: [0.05, 0.3, 50.0, 1.2],
        },
    ];
    let inputs = [
        Input::Measured,
        Input::Estimated {
            kp: 2.0,
            ki: 0.1,
            q0: [1.0, 0.0, 0.0, 0.0],
        },
        counted_input(),
    ];
    let recoveries = [
        None,
        Some(RecoveryGains {
            lambda: 7.5,
            engage: 0.4,
            release: 0.2,
            band: 0.1,
            yaw_budget: f32::INFINITY,
            capture: 5.2,
        }),
    ];
    let mut cases = std::vec::Vec::new();
    for law in &laws {
        for input in &inputs {
            for recovery in &recoveries {
                for drive in &drives {
                    for telemetry in [false, true] {
                        cases.push((law, input, recovery, drive, telemetry));
                    }
                }
            }
        }
    }
    for (law, input, recovery, drive, telemetry) in cases {
        let c = Config {
            drive: *drive,
            telemetry,
            dt: 1e-3,
            control_dt: 2e-3,
            input: *input,
            law: *law,
            recovery: *recovery,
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

#[test]
fn steps_and_replies_round_trip() {
    let measured = Input::Measured;
    let imu = Input::Estimated {
        kp: 2.0,
        ki: 0.1,
        q0: [1.0, 0.0, 0.0, 0.0],
    };
    let counted = counted_input();
    let mut imus = [[0i16; 6]; cubli_control::counts::MAX_IMUS];
    imus[0] = [1, -2, 3, -4, 5, i16::MIN];
    imus[1] = [i16::MAX, 0, 0, 0, 0, 2048];
    let steps = [
        (
            measured,
            Reading::State {
                q: [1.0, 0.0, 0.0, 0.0],
                omega: [1.0, 2.0, 3.0],
                wheel_speed: [4.0, 5.0, 6.0],
            },
        ),
        (
            imu,
            Reading::Imu {
                gyro: [1.0, 2.0, 3.0],
                force: Some([0.0, 0.0, 9.81]),
                wheel_speed: [4.0, 5.0, 6.0],
            },
        ),
        (
            imu,
            Reading::Imu {
                gyro: [1.0, 2.0, 3.0],
                force: None,
                wheel_speed: [4.0, 5.0, 6.0],
            },
        ),
        (
            counted,
            Reading::Counts {
                imus,
                n: 2,
                wheels: [7, -8, i32::MAX],
            },
        ),
    ];
    for (input, reading) in steps {
        let s = Step {
            control: true,
            reference: [0.1, 0.2, 0.3],
            reading,
        };
        let mut buf = [0u8; Step::MAX];
        let bytes = s.encode(&mut buf);
        let force = matches!(reading, Reading::Imu { force: Some(_), .. });
        assert_eq!(bytes.len(), Step::size(&input, force));
        assert_eq!(Step::decode(bytes, &input), Ok(s));
        let other = if input == measured { imu } else { measured };
        assert!(Step::decode(bytes, &other).is_err(), "{input:?}");
        assert!(Step::decode(&bytes[..bytes.len() - 1], &input).is_err());
    }
}

/// A reply with every combination of its parts, and a ready frame naming channels, read back.
#[test]
fn replies_and_ready_frames_round_trip() {
    for parts in 0..16u8 {
        let (read, telemetry) = (parts & 1 != 0, parts & 2 != 0);
        let r = Reply {
            volts: [1.0, -2.0, 3.0],
            torque: [0.5; 3],
            ticks: 12345,
            read: read.then_some(Read {
                q: [0.5; 4],
                rate: [0.25; 3],
            }),
            telemetry: telemetry.then_some(ReplyTelemetry {
                error: [0.1; 3],
                error_rate: [0.2; 3],
                gains: [0.3; 9],
                stack: 2048,
            }),
            drivers: (parts & 4 != 0).then_some(Drivers {
                modes: [Mode::Coast, Mode::Drive, Mode::Short],
                brake: [0.0, 1.5, 0.0],
            }),
            signals: (parts & 8 != 0).then(|| Values::new(&[1.0, f32::NAN, -3.0])),
        };
        let mut buf = [0u8; Reply::MAX];
        let bytes = r.encode(&mut buf);
        let extra =
            if parts & 4 != 0 { Reply::DRIVERS } else { 0 } + if parts & 8 != 0 { 12 } else { 0 };
        assert_eq!(bytes.len(), Reply::size(read, telemetry) + extra);
        let back = Reply::decode(bytes, 3).unwrap();
        // NaN is not equal to itself: compare the bits.
        let bits = |r: &Reply| {
            r.signals
                .map(|v| v.as_slice().iter().map(|x| x.to_bits()).sum::<u32>())
        };
        assert_eq!(bits(&back), bits(&r));
        assert_eq!(
            Reply {
                signals: None,
                ..back
            },
            Reply { signals: None, ..r }
        );
        assert_eq!(
            Reply::decode(&bytes[..bytes.len() - 1], 3),
            Err(Malformed::Short)
        );
        if parts & 8 != 0 {
            assert_eq!(Reply::decode(bytes, 2), Err(Malformed::Trailing));
        }
    }
    let mut bad_mode = [0u8; Reply::MAX];
    let r = Reply {
        drivers: Some(Drivers::default()),
        ..Reply::default()
    };
    let n = r.encode(&mut bad_mode).len();
    bad_mode[Reply::COMMAND] = 3;
    assert_eq!(
        Reply::decode(&bad_mode[..n], 0),
        Err(Malformed::tag("mode", 3))
    );
    let mut ready = Ready::new(1, Ready::BY_INTERRUPT, 168_000_000);
    let mut buf = [0u8; Ready::MAX];
    assert_eq!(ready.encode(&mut buf).len(), Ready::SIZE);
    ready
        .name(Channel::new("angle_alpha", "rad").unwrap())
        .unwrap();
    ready.name(Channel::new("pwm.A", "").unwrap()).unwrap();
    assert_eq!(Ready::decode(ready.encode(&mut buf)), Ok(ready));
    assert_eq!(ready.channels()[1].name(), "pwm.A");
    assert_eq!(ready.channels()[0].unit(), "rad");
}

#[test]
fn channels_that_cannot_be_recorded_are_refused() {
    assert_eq!(Channel::new("", "rad"), Err(BadChannel::NameLength));
    assert_eq!(
        Channel::new(&"x".repeat(33), ""),
        Err(BadChannel::NameLength)
    );
    assert_eq!(Channel::new("a,b", ""), Err(BadChannel::NameByte(b',')));
    assert_eq!(Channel::new("a b", ""), Err(BadChannel::NameByte(b' ')));
    assert_eq!(Channel::new("a", "m,s"), Err(BadChannel::UnitByte(b',')));
    assert_eq!(
        Channel::new("a", &"m".repeat(17)),
        Err(BadChannel::UnitLength)
    );
    let mut ready = Ready::default();
    for k in 0..MAX_CHANNELS {
        ready
            .name(Channel::new(&std::format!("c{k}"), "V").unwrap())
            .unwrap();
    }
    assert_eq!(
        ready.name(Channel::new("c16", "").unwrap()),
        Err(BadChannel::TooMany(17))
    );
    let mut two = Ready::default();
    two.name(Channel::new("x", "").unwrap()).unwrap();
    assert_eq!(
        two.name(Channel::new("x", "m").unwrap()),
        Err(BadChannel::Repeats(0))
    );
    // The same refusals from the bytes of a peer that does not check: a repeated name, a
    // seventeenth channel, a comma in a name.
    let frame = |names: &[&str]| {
        let mut p = std::vec![1u8, 0, 0, 0, 0, 0, names.len() as u8];
        for n in names {
            p.push(n.len() as u8);
            p.extend_from_slice(n.as_bytes());
            p.push(0);
        }
        p
    };
    assert_eq!(
        Ready::decode(&frame(&["x", "y", "x"])),
        Err(Err((2, BadChannel::Repeats(0))))
    );
    let many: std::vec::Vec<std::string::String> = (0..17).map(|k| std::format!("c{k}")).collect();
    let many: std::vec::Vec<&str> = many.iter().map(|s| s.as_str()).collect();
    assert_eq!(
        Ready::decode(&frame(&many)),
        Err(Err((17, BadChannel::TooMany(17))))
    );
    assert_eq!(
        Ready::decode(&frame(&["a,b"])),
        Err(Err((0, BadChannel::NameByte(b','))))
    );
    assert_eq!(
        Ready::decode(&frame(&["a"])[..8]),
        Err(Ok(Malformed::Short))
    );
    let no = Refusal {
        code: RefusalCode::Config,
        version: 1,
        seq: 9,
    };
    assert_eq!(Refusal::decode(&no.encode()), Ok(no));
}

#[test]
fn tags_without_a_meaning_are_named() {
    let c = Config {
        drive: Drive::sample(),
        telemetry: false,
        dt: 1e-3,
        control_dt: 1e-3,
        input: Input::Measured,
        law: Law::FuzzyPid {
            gains: fuzzy_gains(),
            defuzz: Defuzz::Centroid,
            rules: sample_rules(),
        },
        recovery: None,
    };
    let mut buf = [0u8; crate::MAX_PAYLOAD];
    let bytes = c.encode(&mut buf).unwrap().to_vec();
    // The defuzzifier after the tags and 26 gains (69 + 104), then the u16 samples, then e's
    // universe (8 bytes) and count: its first term's shape.
    let defuzz = 69 + 104;
    let shape = defuzz + 3 + 9;
    for (at, value, field) in [
        (56, 3, "failed wheel"),
        (57, 2, "saturation"),
        (58, 2, "telemetry"),
        (67, 3, "input"),
        (68, 5, "law"),
        (defuzz, 3, "defuzzifier"),
        (shape, 4, "shape"),
        (shape - 1, 10, "terms"),
    ] {
        let mut bad = bytes.clone();
        bad[at] = value;
        assert_eq!(
            Config::decode(&bad),
            Err(Malformed::Tag { field, value }),
            "{field}"
        );
    }
    let mut longer = bytes.clone();
    longer.push(1);
    assert_eq!(Config::decode(&longer), Err(Malformed::Short));
    longer.extend([0; 25]);
    assert_eq!(Config::decode(&longer), Err(Malformed::Trailing));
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
            failed_wheel: Some(0),
            saturation: Saturation::Scale,
        },
        telemetry: true,
        dt: 1e-3,
        control_dt: 1e-3,
        input: {
            // Eight IMUs, each turned (a matrix each) and weighted.
            let Input::Counted {
                kp,
                ki,
                q0,
                mut sensors,
            } = counted_input()
            else {
                unreachable!()
            };
            sensors.imus = [sensors.imus[1]; cubli_control::counts::MAX_IMUS];
            sensors.n = cubli_control::counts::MAX_IMUS as u8;
            sensors.fusion = cubli_control::counts::Fusion::Intercept([0.125; 8]);
            Input::Counted {
                kp,
                ki,
                q0,
                sensors,
            }
        },
        law: Law::FuzzyPid {
            gains: fuzzy_gains(),
            defuzz: Defuzz::Centroid,
            rules,
        },
        recovery: Some(RecoveryGains {
            lambda: 0.0,
            engage: 0.0,
            release: 0.0,
            band: 0.0,
            yaw_budget: 0.0,
            capture: 0.0,
        }),
    };
    let mut buf = [0u8; crate::MAX_PAYLOAD];
    let bytes = c.encode(&mut buf).expect("fits");
    assert_eq!(Config::decode(bytes), Ok(c));
}

/// The bytes of the frame PROTOCOL.md writes out after `<!-- golden: name -->`.
fn golden(name: &str) -> std::vec::Vec<u8> {
    let doc = include_str!("../../PROTOCOL.md");
    let marker = std::format!("<!-- golden: {name} -->");
    let at = doc
        .find(&marker)
        .expect("the document writes the frame out")
        + marker.len();
    let block = &doc[at..];
    let start = block.find("```text\n").expect("in a text block") + "```text\n".len();
    let end = start + block[start..].find("```").expect("closed");
    block[start..end]
        .split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).expect("hex bytes"))
        .collect()
}

fn framed(kind: crate::Kind, seq: u16, payload: &[u8]) -> std::vec::Vec<u8> {
    let mut out = [0u8; crate::MAX_FRAME];
    let n = crate::encode(kind, seq, payload, &mut out).unwrap();
    out[..n].to_vec()
}

#[test]
fn the_document_s_frames_are_the_code_s() {
    let config = Config::sample();
    let mut buf = [0u8; crate::MAX_PAYLOAD];
    let doc = golden("config");
    assert_eq!(
        framed(crate::Kind::Config, 1, config.encode(&mut buf).unwrap()),
        doc
    );
    assert_eq!(
        Config::decode(&doc[crate::HEADER..doc.len() - crate::TRAILER]),
        Ok(config)
    );

    let step = Step {
        control: true,
        reference: [0.0, 0.0, 0.5],
        reading: Reading::State {
            q: [1.0, 0.0, 0.0, 0.0],
            omega: [0.25, -0.5, 1.0],
            wheel_speed: [10.0, -20.0, 30.0],
        },
    };
    let mut buf = [0u8; Step::MAX];
    assert_eq!(
        framed(crate::Kind::Step, 2, step.encode(&mut buf)),
        golden("step")
    );

    let reply = Reply {
        volts: [1.5, -2.0, 0.25],
        torque: [0.125, -0.25, 0.0625],
        ticks: 6600,
        read: None,
        telemetry: Some(ReplyTelemetry {
            error: [0.0, 0.0, 0.5],
            error_rate: [-0.25, 0.5, -1.0],
            gains: [10.0, 50.0, 1.0, 10.0, 50.0, 1.0, 5.0, 20.0, 0.5],
            stack: 15652,
        }),
        drivers: None,
        signals: None,
    };
    let mut buf = [0u8; Reply::MAX];
    let doc = golden("reply");
    assert_eq!(framed(crate::Kind::Reply, 2, reply.encode(&mut buf)), doc);
    assert_eq!(
        Reply::decode(&doc[crate::HEADER..doc.len() - crate::TRAILER], 0),
        Ok(reply)
    );

    let mut ready = Ready::new(0, 0, 0);
    ready.name(Channel::new("tilt", "rad").unwrap()).unwrap();
    ready.name(Channel::new("pwm_A", "").unwrap()).unwrap();
    let mut buf = [0u8; Ready::MAX];
    let doc = golden("ready");
    assert_eq!(framed(crate::Kind::Ready, 1, ready.encode(&mut buf)), doc);
    assert_eq!(
        Ready::decode(&doc[crate::HEADER..doc.len() - crate::TRAILER]),
        Ok(ready)
    );

    let driven = Reply {
        volts: [3.0, 0.0, 0.0],
        torque: [f32::NAN; 3],
        drivers: Some(Drivers {
            modes: [Mode::Drive, Mode::Coast, Mode::Short],
            brake: [0.0, 0.0, 2.5],
        }),
        signals: Some(Values::new(&[0.03125, 128.0])),
        ..Reply::default()
    };
    let mut buf = [0u8; Reply::MAX];
    let doc = golden("driven");
    assert_eq!(framed(crate::Kind::Reply, 3, driven.encode(&mut buf)), doc);
    let back = Reply::decode(&doc[crate::HEADER..doc.len() - crate::TRAILER], 2).unwrap();
    assert_eq!(
        (back.drivers, back.signals),
        (driven.drivers, driven.signals)
    );
}
