//! The compiled scene: a validated spec with its models, initial state and rule bases, and
//! what runs need of it (controllers, plant configuration, balance, stops).

use std::path::{Path, PathBuf};

use crate::control::edge::EdgeBalance;
use crate::control::fall::Onto;
use crate::control::fuzzy::FuzzyEngine;
use crate::control::jump::{JumpSettings, JumpUp};
use crate::control::{Controller, ControllerKind, ControllerSpec, Precision};
use crate::model::{Balance, CubeState, Model, Pose, Stop, Support};
use crate::plant::PlantConfig;

use super::*;

/// A validated scene with its units resolved.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where the scene came from, for messages and file names.
    pub(crate) source: String,
    pub(crate) spec: SceneSpec,
    /// The nominal model: what the controller, the allocation and the LQR design assume.
    pub(crate) model: Model,
    /// The true model the plant runs (`params` with `true_params` over it).
    pub(crate) truth: Model,
    pub(crate) initial: CubeState,
    /// Compiled rule bases of the scene's fuzzy PIDs, by their `rules` path.
    pub(super) engines: Vec<(Option<String>, FuzzyEngine)>,
    /// The files the scene was read from: the scene itself and its rule files.
    pub(crate) files: Vec<PathBuf>,
    /// Settings that are valid but outside the range where the results mean much, each
    /// naming the file, line, field and rule.
    pub(crate) warnings: Vec<String>,
    /// The scene text, for locating fields in later messages.
    pub(super) text: String,
    /// The fields set from the command line (`--set`), path and value as typed, in order.
    pub(crate) set: Vec<(String, String)>,
}

impl Scene {
    /// The fields set from the command line (`--set PATH=VALUE`), as typed.
    pub fn set(&self) -> &[(String, String)] {
        &self.set
    }

    /// The scene, saying that `set` was set on it.
    pub(crate) fn with_set(mut self, set: Vec<(String, String)>) -> Self {
        self.set = set;
        self
    }

    /// The text the scene was read from (where its fields' lines are found).
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Where the scene came from, for messages and file names.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The scene as written, with every default filled in.
    pub fn spec(&self) -> &SceneSpec {
        &self.spec
    }

    /// The nominal model: what the controller, the allocation and the LQR design assume.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The true model the plant runs.
    pub fn truth(&self) -> &Model {
        &self.truth
    }

    /// The initial state.
    pub fn initial(&self) -> &CubeState {
        &self.initial
    }

    /// The scene started elsewhere, the rest as it is: its attitude (`initial.attitude_deg`,
    /// on top of the pose), an edge pose's angle (`initial.pose`'s degrees) and its seed. What
    /// these change is checked (finite numbers, a floor start above the floor); nothing else is
    /// built again, so it costs a fraction of setting the fields through the spec.
    pub fn with_start(
        &self,
        attitude_deg: Option<[f64; 3]>,
        edge_deg: Option<f64>,
        seed: u64,
    ) -> Result<Scene, SceneError> {
        let mut scene = self.clone();
        let init = &mut scene.spec.initial;
        if let Some(a) = attitude_deg {
            if !a.iter().all(|x| x.is_finite()) {
                return Err(self.error_at("initial.attitude_deg", "must be finite".into()));
            }
            init.attitude_deg = a;
        }
        if let Some(deg) = edge_deg {
            let Pose::Edge(w, _) = init.pose else {
                return Err(self.error_at("initial.pose", "is no Edge pose to turn".into()));
            };
            if !deg.is_finite() {
                return Err(self.error_at("initial.pose", "must be finite".into()));
            }
            init.pose = Pose::Edge(w, deg);
        }
        scene.spec.seed = seed;
        scene.initial = super::load::initial_state(&scene.spec.initial, &scene.model);
        if let Some(v) = super::validate::floor_start(&scene.spec, &scene.truth, &scene.initial) {
            return Err(self.error_at(&v.field, v.rule));
        }
        Ok(scene)
    }

    /// The files the scene was read from: the scene itself and its rule files.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Settings that are valid but outside the range where the results mean much.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The scene's goal for a run under `controller`.
    pub fn goal(&self, controller: ControllerKind) -> crate::sim::goal::Goal {
        let mut goal = self.spec.goal.resolve(controller);
        if let ControllerSpec::Walk(w) = self.controller_spec(Some(controller)) {
            goal.steps = Some(w.path.len());
        }
        goal
    }

    /// The short name of the scene: its file stem.
    pub fn name(&self) -> String {
        Path::new(self.source.split(' ').next().unwrap_or("scene"))
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    }

    /// The same scene with another duration (s), checked by the scene's own rules; the error
    /// names the command-line option, or the field the new duration breaks.
    pub fn with_duration(&self, duration: f64) -> Result<Scene, String> {
        let mut scene = self.clone();
        scene.spec.duration = duration;
        match validate(&scene.spec) {
            Err(Violation { field, rule }) if field == "duration" => {
                Err(format!("--duration {rule}"))
            }
            Err(Violation { field, rule }) => Err(format!(
                "{}: field `{field}`: {rule} (with --duration {duration})",
                self.source
            )),
            Ok(()) => Ok(scene),
        }
    }

    /// Number of physics steps in the run.
    pub fn steps(&self) -> u64 {
        (self.spec.duration / self.spec.dt).round() as u64
    }

    /// The settings for controller `kind`: the scene's own controller if it is of that kind,
    /// else the first alternative of that kind, else the built-in defaults. `None` picks the
    /// scene's own controller.
    pub fn controller_spec(&self, kind: Option<ControllerKind>) -> ControllerSpec {
        let Some(kind) = kind else {
            return self.spec.controller.clone();
        };
        std::iter::once(&self.spec.controller)
            .chain(&self.spec.alternatives)
            .find(|c| c.kind() == kind)
            .cloned()
            .unwrap_or_else(|| kind.default_spec())
    }

    /// Builds a controller to run in this scene, for its model, step and reference: the
    /// scene's rules about the controller hold for this one (the scene was validated with its
    /// own), and a design that fails (an LQR whose Riccati iteration does not converge) names
    /// the scene and the field.
    pub fn build_controller(
        &self,
        spec: &ControllerSpec,
    ) -> Result<Box<dyn Controller>, SceneError> {
        if let Err(v) = super::validate::recovery_rule(&self.spec, spec.kind()) {
            return Err(self.error_at(
                &v.field,
                format!("{} (the controller asked to run)", v.rule),
            ));
        }
        self.design_controller(spec)
    }

    /// Designs the controller `spec` for this scene (as [`Scene::build_controller`] without
    /// the rules about the controller that runs): settings that only a supervisor runs, such
    /// as a jump-up's catching controllers among the alternatives, are checked so.
    pub fn design_controller(
        &self,
        spec: &ControllerSpec,
    ) -> Result<Box<dyn Controller>, SceneError> {
        let engine = || match spec {
            ControllerSpec::FuzzyPid(s) => self.engine(&s.rules),
            _ => FuzzyEngine::paper(),
        };
        let dt = self.spec.dt * self.spec.control_every as f64;
        if let ControllerSpec::JumpUp(j) = spec {
            return self.build_jump(j, dt);
        }
        if let ControllerSpec::Fall(f) = spec {
            return self.build_fall(f, dt, self.spec.initial.pose);
        }
        if let ControllerSpec::Walk(w) = spec {
            let parts = WalkParts {
                scene: self.clone(),
                dt,
            };
            // Every edge's laws are built once here, so that a design that fails is refused
            // with the scene rather than ending the walk at that step.
            for edge in crate::model::Wheel::ALL {
                parts.jump_on(edge)?;
                for onto in crate::model::Wheel::ALL.into_iter().filter(|o| *o != edge) {
                    parts.fall_on(edge, onto, 0.0)?;
                }
            }
            return Ok(Box::new(crate::control::walk::Walk::new(
                w.clone(),
                &self.model,
                Box::new(parts),
            )));
        }
        let built = match self.start_balance() {
            Balance::Edge(w) => {
                let edge = match self.spec.precision {
                    Precision::F64 => EdgeBalance::<f64>::new(spec, &self.model, w, dt, engine)
                        .map(|c| c.map(|c| Box::new(c) as Box<dyn Controller>)),
                    Precision::F32 => EdgeBalance::<f32>::new(spec, &self.model, w, dt, engine)
                        .map(|c| c.map(|c| Box::new(c) as Box<dyn Controller>)),
                };
                edge.map_err(crate::control::BuildError::from)
                    .and_then(|c| {
                        Ok(match c {
                            Some(c) => c,
                            None => spec.build(
                                &self.model,
                                self.spec.reference,
                                dt,
                                self.spec.precision,
                                FuzzyEngine::paper,
                            )?,
                        })
                    })
            }
            Balance::Corner | Balance::Face(_) | Balance::Floor => self.corner(spec, dt, engine),
        };
        built.map_err(|e| {
            let field = self.field_of(spec);
            SceneError::Invalid {
                source: self.source.clone(),
                line: field.as_deref().and_then(|f| locate_field(&self.text, f)),
                field: field
                    .unwrap_or_else(|| format!("({} built-in settings)", spec.kind().name())),
                rule: format!("the controller design failed: {e}"),
            }
        })
    }

    /// The corner controller of `spec` at the control period `dt` (s), behind the scene's
    /// recovery law if it has one.
    fn corner(
        &self,
        spec: &ControllerSpec,
        dt: f64,
        engine: impl FnOnce() -> FuzzyEngine,
    ) -> Result<Box<dyn Controller>, crate::control::BuildError> {
        spec.build(
            &self.model,
            self.spec.reference,
            dt,
            self.spec.precision,
            engine,
        )
        .map(|c| self.with_recovery(c))
    }

    /// `balance` behind the scene's recovery law, if it has one.
    fn with_recovery(&self, balance: Box<dyn Controller>) -> Box<dyn Controller> {
        use crate::control::Recovery;
        match (&self.spec.recovery, self.spec.precision) {
            (None, _) => balance,
            (Some(r), Precision::F64) => Box::new(Recovery::<f64>::new(r, &self.model, balance)),
            (Some(r), Precision::F32) => Box::new(Recovery::<f32>::new(r, &self.model, balance)),
        }
    }

    /// The jump-up supervisor with the scene's brake and its catching controllers: the
    /// scene's settings of `j.catch`, on the edge and on the corner.
    fn build_jump(&self, j: &JumpSettings, dt: f64) -> Result<Box<dyn Controller>, SceneError> {
        match self.spec.precision {
            Precision::F64 => self.build_jump_in::<f64>(j, dt),
            Precision::F32 => self.build_jump_in::<f32>(j, dt),
        }
    }

    /// [`Scene::build_jump`] in the scalar `T`.
    fn build_jump_in<T: cubli_control::Real>(
        &self,
        j: &JumpSettings,
        dt: f64,
    ) -> Result<Box<dyn Controller>, SceneError> {
        let catch = self.controller_spec(Some(j.catch));
        let engine = || match &catch {
            ControllerSpec::FuzzyPid(s) => self.engine(&s.rules),
            _ => FuzzyEngine::paper(),
        };
        let design = |e: crate::control::BuildError| {
            self.error_at(
                "controller",
                format!("the jump-up's catching controller: {e}"),
            )
        };
        let edge = EdgeBalance::<T>::new(&catch, &self.model, j.edge, dt, engine)
            .map_err(|e| design(e.into()))?
            .ok_or_else(|| design(crate::control::BuildError::JumpUpNeedsScene))?;
        let corner = self.corner(&catch, dt, engine).map_err(design)?;
        let brake = self
            .spec
            .actuator
            .brake
            .ok_or_else(|| self.error_at("actuator.brake", "a jump-up needs brakes".into()))?;
        Ok(Box::new(JumpUp::<T>::new(
            *j,
            &self.model,
            brake,
            Box::new(edge),
            corner,
        )))
    }

    /// The fall of `f` from `start`: the scene's LQR on the corner along the fall's path, and
    /// on the edge.
    fn build_fall(
        &self,
        f: &crate::control::FallSettings,
        dt: f64,
        start: Pose,
    ) -> Result<Box<dyn Controller>, SceneError> {
        match self.spec.precision {
            Precision::F64 => self.build_fall_in::<f64>(f, dt, start),
            Precision::F32 => self.build_fall_in::<f32>(f, dt, start),
        }
    }

    /// [`Scene::build_fall`] in the scalar `T`.
    fn build_fall_in<T: cubli_control::Real>(
        &self,
        f: &crate::control::FallSettings,
        dt: f64,
        start: Pose,
    ) -> Result<Box<dyn Controller>, SceneError> {
        let lqr = self.controller_spec(Some(crate::control::ControllerKind::Lqr));
        let ControllerSpec::Lqr(weights) = &lqr else {
            return Err(self.error_at("controller", "a fall runs the LQR".into()));
        };
        let design = |e: String| self.error_at("controller", format!("the fall's LQR: {e}"));
        let via = f.edge(start);
        let corner =
            crate::control::Lqr::<T>::new(weights, &self.model, f.reference(&self.model, via), dt)
                .map_err(|e| design(e.to_string()))?;
        let edge = EdgeBalance::<T>::new(&lqr, &self.model, via, dt, FuzzyEngine::paper)
            .map_err(|e| design(e.to_string()))?
            .ok_or_else(|| design("no edge law".into()))?;
        Ok(Box::new(crate::control::fall::Fall::new(
            *f,
            &self.model,
            start,
            Box::new(corner),
            Box::new(edge),
        )))
    }

    /// Where the scene holds `spec`: `controller` or `alternatives[k]`; `None` for settings
    /// that are not in the scene (built-in defaults).
    fn field_of(&self, spec: &ControllerSpec) -> Option<String> {
        if &self.spec.controller == spec {
            return Some("controller".into());
        }
        self.spec
            .alternatives
            .iter()
            .position(|a| a == spec)
            .map(|k| format!("alternatives[{k}]"))
    }

    /// The compiled rule base for a `rules` path of this scene (the paper's when absent).
    pub fn engine(&self, rules: &Option<String>) -> FuzzyEngine {
        self.engines
            .iter()
            .find(|(p, _)| p == rules)
            .map(|(_, e)| e.clone())
            .unwrap_or_else(FuzzyEngine::paper)
    }

    /// What the cube balances on at the start: the edge of an edge support or pose, else the
    /// corner (what a controller other than a fall is built for).
    fn start_balance(&self) -> Balance {
        match (self.spec.support, self.spec.initial.pose) {
            (Support::Edge(w), _) | (_, Pose::Edge(w, _)) => Balance::Edge(w),
            _ => Balance::Corner,
        }
    }

    /// What the run balances on, as its summary and goal measure it: where a fall ends, else
    /// the edge of an edge support or an edge pose, else the corner.
    pub fn balance(&self) -> Balance {
        match (
            self.spec.support,
            self.spec.initial.pose,
            &self.spec.controller,
        ) {
            (_, _, ControllerSpec::Walk(_)) => Balance::Floor,
            // A fall ends where it goes, whatever it starts on.
            (_, _, ControllerSpec::Fall(f)) => match f.onto {
                Onto::Edge(w) => Balance::Edge(w),
                Onto::Face(w) => Balance::Face(w),
            },
            (Support::Edge(w), _, _) | (_, Pose::Edge(w, _), _) => Balance::Edge(w),
            _ => Balance::Corner,
        }
    }

    /// The stops of the run: the scene's, or its support's default.
    pub fn stops(&self) -> Vec<Stop> {
        self.spec
            .stop_when
            .clone()
            .unwrap_or_else(|| self.spec.support.default_stops())
    }

    /// A message about `field` of this scene, with its line.
    pub fn error_at(&self, field: &str, rule: String) -> SceneError {
        SceneError::Invalid {
            source: self.source.clone(),
            line: locate_field(&self.text, field),
            field: field.to_string(),
            rule,
        }
    }

    /// How to build the plant: the true model, the initial state, the step.
    pub fn plant_config(&self) -> PlantConfig {
        PlantConfig {
            model: self.truth.clone(),
            initial: self.initial,
            support: self.spec.support,
            dt: self.spec.dt,
            substeps: self.spec.substeps,
        }
    }
}

/// A walk's laws: the scene's jump-up (first stage only) and fall, on any edge through O.
struct WalkParts {
    scene: Scene,
    /// The control period, s.
    dt: f64,
}

impl WalkParts {
    fn jump_on(&self, edge: crate::model::Wheel) -> Result<Box<dyn Controller>, SceneError> {
        let ControllerSpec::JumpUp(mut j) =
            self.scene.controller_spec(Some(ControllerKind::JumpUp))
        else {
            return Err(self
                .scene
                .error_at("controller", "a walk jumps: it needs a JumpUp".into()));
        };
        j.edge = edge;
        // The walk lowers the cube from the edge; the jump never goes on to the corner.
        j.hold_s = f64::INFINITY;
        self.scene.build_jump(&j, self.dt)
    }

    fn fall_on(
        &self,
        edge: crate::model::Wheel,
        onto: crate::model::Wheel,
        start_s: f64,
    ) -> Result<Box<dyn Controller>, SceneError> {
        let ControllerSpec::Fall(mut f) = self.scene.controller_spec(Some(ControllerKind::Fall))
        else {
            return Err(self
                .scene
                .error_at("controller", "a walk falls: it needs a Fall".into()));
        };
        f.onto = Onto::Face(onto);
        f.start_s = start_s;
        f.hold_s = 0.0;
        self.scene.build_fall(&f, self.dt, Pose::Edge(edge, 0.0))
    }
}

impl crate::control::walk::WalkParts for WalkParts {
    fn jump(&self, edge: crate::model::Wheel) -> Result<Box<dyn Controller>, String> {
        self.jump_on(edge).map_err(|e| e.to_string())
    }

    fn fall(
        &self,
        edge: crate::model::Wheel,
        onto: crate::model::Wheel,
        start_s: f64,
    ) -> Result<Box<dyn Controller>, String> {
        self.fall_on(edge, onto, start_s).map_err(|e| e.to_string())
    }
}
