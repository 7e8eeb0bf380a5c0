//! Pictures of the cube for `render_mode="rgb_array"`: the cube's faces shaded by a fixed
//! light, drawn far to near, over the floor, from a camera that follows the corner O; on each
//! outer face a spoke turns with that face's wheel.

use nalgebra::{Point3, UnitQuaternion, Vector3};
use plotters::prelude::*;

use cubli::model::{CubeState, Model};

/// A picture, height x width x 3 bytes (RGB), row by row.
pub fn draw(model: &Model, state: &CubeState, width: u32, height: u32) -> Vec<u8> {
    let mut buf = vec![0u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let _ = root.fill(&RGBColor(235, 238, 242));
        let camera = Camera::new(model, state, width, height);
        floor(&root, &camera, model);
        cube(&root, &camera, model, state);
        let _ = root.present();
    }
    buf
}

/// A pinhole camera looking at the cube's resting centre from the front right, above.
struct Camera {
    eye: Point3<f64>,
    view: UnitQuaternion<f64>,
    focal: f64,
    centre: (f64, f64),
}

impl Camera {
    fn new(model: &Model, state: &CubeState, width: u32, height: u32) -> Self {
        let target = Point3::from(state.position) + Vector3::new(0.0, 0.0, 0.55 * model.params.l);
        let eye = target + 4.2 * model.params.l * Vector3::new(0.78, -0.52, 0.55).normalize();
        let forward = (target - eye).normalize();
        // Rotation taking camera axes (x right, y down, z forward) to world axes.
        let right = forward.cross(&Vector3::z()).normalize();
        let down = forward.cross(&right);
        let m = nalgebra::Matrix3::from_columns(&[right, down, forward]);
        let view = UnitQuaternion::from_matrix(&m).inverse();
        Self {
            eye,
            view,
            focal: 1.1 * f64::from(height.min(width)),
            centre: (f64::from(width) / 2.0, f64::from(height) / 2.0),
        }
    }

    /// Whether a pixel lies within a picture's size of the picture.
    fn near_view(&self, (x, y): (i32, i32)) -> bool {
        let (w, h) = (2.0 * self.centre.0, 2.0 * self.centre.1);
        (-w..2.0 * w).contains(&f64::from(x)) && (-h..2.0 * h).contains(&f64::from(y))
    }

    /// Pixel and depth of a world point (None behind the camera).
    fn project(&self, p: &Point3<f64>) -> Option<((i32, i32), f64)> {
        let c = self.view * (p - self.eye);
        (c.z > 1e-6).then(|| {
            let x = self.centre.0 + self.focal * c.x / c.z;
            let y = self.centre.1 + self.focal * c.y / c.z;
            ((x.round() as i32, y.round() as i32), c.z)
        })
    }
}

fn floor<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    cam: &Camera,
    model: &Model,
) {
    let step = model.side / 2.0;
    let n = 4;
    let span = step * f64::from(n);
    let colour = RGBColor(196, 200, 208);
    // Lines in short pieces, each drawn only when both ends are well in front of the camera.
    let pieces = 16;
    for k in -n..=n {
        let u = step * f64::from(k);
        for along_x in [true, false] {
            for p in 0..pieces {
                let at = |f: f64| {
                    let w = -span + 2.0 * span * f / f64::from(pieces);
                    if along_x {
                        Point3::new(w, u, 0.0)
                    } else {
                        Point3::new(u, w, 0.0)
                    }
                };
                let (a, b) = (
                    cam.project(&at(f64::from(p))),
                    cam.project(&at(f64::from(p + 1))),
                );
                if let (Some((pa, da)), Some((pb, db))) = (a, b)
                    && da.min(db) > 0.2 * span
                    && cam.near_view(pa)
                    && cam.near_view(pb)
                {
                    let _ = root.draw(&PathElement::new(vec![pa, pb], colour));
                }
            }
        }
    }
}

fn cube<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    cam: &Camera,
    model: &Model,
    state: &CubeState,
) {
    let world = |v: &Vector3<f64>| Point3::from(state.position + state.q * v);
    let vertices = model.vertices_body();
    let light = Vector3::new(0.3, -0.5, 0.8).normalize();
    // Each face: wheel axis i, side s (bit i of the vertex index), the four vertices in order.
    let mut faces = Vec::with_capacity(6);
    for i in 0..3 {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        for s in 0..2usize {
            let corner = |bj: usize, bk: usize| (s << i) | (bj << j) | (bk << k);
            let quad = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
            let pts: Vec<Point3<f64>> = quad.iter().map(|&v| world(&vertices[v])).collect();
            let centre = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / 4.0;
            let sign = if s == 1 { 1.0 } else { -1.0 };
            let normal = state.q * (sign * model.a.column(i).into_owned());
            // Faces seen edge-on are left out: their sliver draws as a stray line.
            let facing = (cam.eye.coords - centre).normalize().dot(&normal) > 0.02;
            if facing {
                let depth = (cam.view * (Point3::from(centre) - cam.eye)).z;
                faces.push((depth, i, s, pts, centre, normal));
            }
        }
    }
    faces.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, i, s, pts, centre, normal) in faces {
        let Some(px): Option<Vec<(i32, i32)>> =
            pts.iter().map(|p| cam.project(p).map(|q| q.0)).collect()
        else {
            continue;
        };
        let shade = 0.45 + 0.55 * normal.dot(&light).max(0.0);
        let base = [
            (214.0, 96.0, 64.0),
            (72.0, 140.0, 204.0),
            (96.0, 172.0, 104.0),
        ][i];
        let colour = RGBColor(
            (base.0 * shade) as u8,
            (base.1 * shade) as u8,
            (base.2 * shade) as u8,
        );
        let _ = root.draw(&Polygon::new(px.clone(), colour.filled()));
        let mut outline = px.clone();
        outline.push(px[0]);
        let _ = root.draw(&PathElement::new(
            outline,
            RGBColor(40, 40, 48).stroke_width(2),
        ));
        if s == 1 {
            // The wheel's spoke: along the face, turned by the wheel's angle about a_i.
            let (j, _) = ((i + 1) % 3, (i + 2) % 3);
            let turn = UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(model.a.column(i).into_owned()),
                state.wheel_angle[i],
            );
            let spoke = state.q * (turn * (0.35 * model.side * model.a.column(j).into_owned()));
            let hub = Point3::from(centre);
            if let (Some((a, _)), Some((b, _))) = (cam.project(&hub), cam.project(&(hub + spoke))) {
                let _ = root.draw(&PathElement::new(vec![a, b], WHITE.stroke_width(3)));
                let _ = root.draw(&Circle::new(a, 3, WHITE.filled()));
            }
        }
    }
}
