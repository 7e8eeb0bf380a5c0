//! What every stream is sent: the layout fixed at the start (the model, the series, the
//! ghosts' shapes) and the chunks of rows, logged to one stream at a time.

use nalgebra::{UnitQuaternion, Vector3};
use rerun::{RecordingStream, TimeColumn};

use super::layout::{self, SeriesSpec, f32x3, quat};
use crate::model::Model;

/// Rows buffered before they are sent.
pub(super) const CHUNK_ROWS: usize = 200;
/// Where the cube and its ghosts are drawn.
pub(super) const CUBE: &str = "world/cube";

/// Rows of one chunk, column by column.
#[derive(Default)]
pub(super) struct Buffers {
    pub(super) steps: Vec<i64>,
    pub(super) secs: Vec<f64>,
    /// One flat vector per series (instances per row times rows).
    pub(super) values: Vec<Vec<f64>>,
    pub(super) cube: Vec<rerun::Quaternion>,
    /// Position of O (world), on the floor.
    pub(super) cube_translation: Vec<[f32; 3]>,
    /// Contact points (world) and force arrows, `contact_counts[k]` of them for row k.
    pub(super) contact_points: Vec<[f32; 3]>,
    pub(super) contact_forces: Vec<[f32; 3]>,
    pub(super) contact_counts: Vec<usize>,
    pub(super) rotors: [Vec<rerun::Quaternion>; 3],
    pub(super) torque_vectors: Vec<[f32; 3]>,
    pub(super) gravity_origins: Vec<[f32; 3]>,
    /// Push arrows in B: origin (the point) and vector, zero when no push acts.
    pub(super) push_origins: Vec<[f32; 3]>,
    pub(super) push_vectors: Vec<[f32; 3]>,
    pub(super) ghosts: Vec<(Vec<rerun::Quaternion>, [Vec<rerun::Quaternion>; 3])>,
}

impl Buffers {
    pub(super) fn new(layout: &Layout) -> Self {
        Self {
            values: layout
                .specs
                .iter()
                .map(|s| Vec::with_capacity(CHUNK_ROWS * s.names.len()))
                .collect(),
            ghosts: layout
                .ghost_roots
                .iter()
                .map(|_| Default::default())
                .collect(),
            ..Self::default()
        }
    }
}

/// What every stream is sent: the fixed layout, shared with the live stream's thread.
pub(super) struct Layout {
    pub(super) model: Model,
    pub(super) specs: Vec<SeriesSpec>,
    /// Entity roots of the ghosts.
    pub(super) ghost_roots: Vec<String>,
    /// Whether pushes are drawn.
    pub(super) pushes: bool,
    /// Whether the cube moves over the floor (position and contacts are drawn).
    pub(super) floating: bool,
    /// The recording's properties: what produced it (name, text).
    pub(super) properties: Vec<(String, String)>,
}

/// One thing to log, built once and sent to the file and the live viewer alike.
pub(super) enum Message {
    /// The fixed geometry and series styles.
    Static,
    /// A text event at a step.
    Event {
        step: u64,
        t: f64,
        level: &'static str,
        text: String,
    },
    /// A chunk of rows.
    Rows(Box<Buffers>),
    /// The centre's track over the floor so far (world points, m).
    Track {
        step: u64,
        t: f64,
        points: Vec<[f32; 3]>,
    },
    /// A label on an entity from a step on (a failed motor on its wheel); `None` clears it.
    Mark {
        step: u64,
        t: f64,
        path: String,
        label: Option<String>,
    },
}

pub(super) fn rotor_quat(angle: f64) -> rerun::Quaternion {
    quat(&UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle))
}

impl Layout {
    /// Logs `message` to one stream.
    pub(super) fn send(
        &self,
        rec: &RecordingStream,
        message: &Message,
    ) -> rerun::RecordingStreamResult<()> {
        match message {
            Message::Static => self.log_static(rec),
            Message::Event {
                step,
                t,
                level,
                text,
            } => {
                rec.set_time_sequence("step", *step as i64);
                rec.set_duration_secs("sim_time", *t);
                rec.log(
                    "events",
                    &rerun::TextLog::new(text.as_str()).with_level(*level),
                )
            }
            Message::Rows(b) => self.send_rows(rec, b),
            Message::Track { step, t, points } => {
                rec.set_time_sequence("step", *step as i64);
                rec.set_duration_secs("sim_time", *t);
                rec.log(
                    "world/track",
                    &rerun::LineStrips3D::new([points.clone()])
                        .with_radii([0.002])
                        .with_colors([0x30_A0_FF_FF]),
                )
            }
            Message::Mark {
                step,
                t,
                path,
                label,
            } => {
                rec.set_time_sequence("step", *step as i64);
                rec.set_duration_secs("sim_time", *t);
                match label {
                    Some(text) => rec.log(
                        path.as_str(),
                        &rerun::Points3D::new([[0.0f32, 0.0, 0.0]])
                            .with_radii([0.012])
                            .with_colors([0xFF_20_20_FF])
                            .with_labels([text.as_str()]),
                    ),
                    None => rec.log(path.as_str(), &rerun::Clear::flat()),
                }
            }
        }
    }

    fn log_static(&self, rec: &RecordingStream) -> rerun::RecordingStreamResult<()> {
        layout::log_world(rec, &self.model)?;
        layout::log_cube(rec, &self.model, CUBE, false)?;
        for root in &self.ghost_roots {
            layout::log_cube(rec, &self.model, root, true)?;
        }
        layout::log_series_styles(rec, &self.specs)?;
        for (name, text) in &self.properties {
            rec.send_property(name.as_str(), &rerun::TextDocument::new(text.as_str()))?;
        }
        rec.log_static(
            format!("{CUBE}/motor_torque"),
            // Only what never changes is static: a static component hides the temporal one.
            &rerun::Arrows3D::update_fields()
                .with_origins((0..3).map(|j| f32x3(&self.model.wheel_centre(j))))
                .with_colors(layout::WHEEL_COLOURS),
        )?;
        rec.log_static(
            "world/gravity",
            &rerun::Arrows3D::from_vectors([[0.0f32, 0.0, -(layout::GRAVITY_ARROW_LENGTH as f32)]])
                .with_colors([0x30_30_30_FF])
                .with_labels(["g"]),
        )?;
        if self.floating {
            rec.log_static(
                "world/contacts",
                &rerun::Arrows3D::update_fields()
                    .with_colors([0x00_E0_50_FF])
                    .with_radii([0.005]),
            )?;
        }
        if self.pushes {
            rec.log_static(
                format!("{CUBE}/push"),
                &rerun::Arrows3D::update_fields()
                    .with_colors([0xE0_80_00_FF])
                    .with_labels(["push"]),
            )?;
        }
        Ok(())
    }

    fn send_rows(&self, rec: &RecordingStream, b: &Buffers) -> rerun::RecordingStreamResult<()> {
        let n = b.steps.len();
        let times = [
            TimeColumn::new_sequence("step", b.steps.iter().copied()),
            TimeColumn::new_duration_secs("sim_time", b.secs.iter().copied()),
        ];
        for (spec, values) in self.specs.iter().zip(&b.values) {
            let width = spec.names.len();
            rec.send_columns(
                spec.path.as_str(),
                times.clone(),
                rerun::Scalars::new(values.iter().copied())
                    .columns(std::iter::repeat_n(width, n))?,
            )?;
        }
        let rotation = |q: &[rerun::Quaternion]| {
            rerun::Transform3D::update_fields()
                .with_many_quaternion(q.iter().copied())
                .columns_of_unit_batches()
        };
        if self.floating {
            rec.send_columns(
                CUBE,
                times.clone(),
                rerun::Transform3D::update_fields()
                    .with_many_quaternion(b.cube.iter().copied())
                    .with_many_translation(b.cube_translation.iter().copied())
                    .columns_of_unit_batches()?,
            )?;
            rec.send_columns(
                "world/contacts",
                times.clone(),
                rerun::Arrows3D::update_fields()
                    .with_origins(b.contact_points.iter().copied())
                    .with_vectors(b.contact_forces.iter().copied())
                    .columns(b.contact_counts.iter().copied())?,
            )?;
        } else {
            rec.send_columns(CUBE, times.clone(), rotation(&b.cube)?)?;
        }
        for (j, name) in ["A", "B", "C"].iter().enumerate() {
            rec.send_columns(
                format!("{CUBE}/wheel_{name}/rotor"),
                times.clone(),
                rotation(&b.rotors[j])?,
            )?;
        }
        rec.send_columns(
            format!("{CUBE}/motor_torque"),
            times.clone(),
            rerun::Arrows3D::update_fields()
                .with_vectors(b.torque_vectors.iter().copied())
                .columns(std::iter::repeat_n(3, n))?,
        )?;
        rec.send_columns(
            "world/gravity",
            times.clone(),
            rerun::Arrows3D::update_fields()
                .with_origins(b.gravity_origins.iter().copied())
                .columns_of_unit_batches()?,
        )?;
        if self.pushes {
            rec.send_columns(
                format!("{CUBE}/push"),
                times.clone(),
                rerun::Arrows3D::update_fields()
                    .with_origins(b.push_origins.iter().copied())
                    .with_vectors(b.push_vectors.iter().copied())
                    .columns_of_unit_batches()?,
            )?;
        }
        for (root, gb) in self.ghost_roots.iter().zip(&b.ghosts) {
            rec.send_columns(root.as_str(), times.clone(), rotation(&gb.0)?)?;
            for (j, name) in ["A", "B", "C"].iter().enumerate() {
                rec.send_columns(
                    format!("{root}/wheel_{name}/rotor"),
                    times.clone(),
                    rotation(&gb.1[j])?,
                )?;
            }
        }
        Ok(())
    }
}
