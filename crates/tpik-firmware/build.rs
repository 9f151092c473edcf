//! Build-time code generation: the firmware has no file system, and tpik-core's `urdf` and
//! `config` features need std. So, on the host, this script loads `urdf/trident.urdf` and
//! `config/trident.toml` with tpik-core's own loaders (the one source of truth) and emits
//! Rust source that builds the same `Model` and `Controller` through the core's no_std API
//! (`Model::add_frame`, the task constructors, `Controller::add_level`/`add_task`/...), in the
//! order and with the numbers the loaders use, generic over the scalar. `tests/generated.rs`
//! checks on the host that the generated model, tasks and `y` equal the loaders' exactly.
//!
//! It also runs the kinematic TRIDENT mission (f64, on the host) and embeds a fixed sequence
//! of its states for the firmware to step through.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tpik_core::config::{self, AlgorithmConfig, GoalConfig, PoseConfig, RowsConfig, TaskConfig};
use tpik_core::controller::{Controller, Input};
use tpik_core::model::urdf::{self, Names};
use tpik_core::model::{Joint, Model};
use tpik_core::tasks::{Goal, Task};

/// Frame capacity while loading (the generated model holds exactly its frames).
const FRAMES: usize = 32;
/// Level and row capacity while loading (the generated controller holds exactly its own).
const LEVELS: usize = 12;
const ROWS: usize = 16;

/// States of the kinematic mission embedded in the firmware.
const STATES: usize = 40;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let root = manifest.join("../..");
    for f in ["build.rs", "memory.x"] {
        println!("cargo:rerun-if-changed={f}");
    }

    // cortex-m-rt's link.x includes memory.x from the linker's search path
    std::fs::copy(manifest.join("memory.x"), out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());

    let stacks: [(&str, &str, &str); 2] = [
        ("trident", "urdf/trident.urdf", "config/trident.toml"),
        (
            "trident_dual",
            "urdf/trident_dual.urdf",
            "config/trident_dual.toml",
        ),
    ];
    let mut fingerprint = Fnv::new();
    for (name, urdf_file, toml_file) in stacks {
        let (u, t) = (root.join(urdf_file), root.join(toml_file));
        println!("cargo:rerun-if-changed={}", u.display());
        println!("cargo:rerun-if-changed={}", t.display());
        let src = match name {
            "trident" => stack::<13>(&u, &t, urdf_file, toml_file),
            _ => stack::<20>(&u, &t, urdf_file, toml_file),
        };
        fingerprint.add(src.as_bytes());
        std::fs::write(out.join(format!("{name}.rs")), src).unwrap();
    }
    let states = mission(
        &root.join("urdf/trident.urdf"),
        &root.join("config/trident.toml"),
    );
    fingerprint.add(states.as_bytes());
    let states = format!(
        "{states}\n/// FNV-1a of the generated stacks and states: the firmware prints it, the host\n\
         /// test compares it with its own (a stale firmware build fails loudly).\n\
         pub const FINGERPRINT: u64 = {:#018x};\n",
        fingerprint.0
    );
    std::fs::write(out.join("states.rs"), states).unwrap();
}

/// 64-bit FNV-1a.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn add(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// An `f64` as a Rust literal that reads back to the same bits.
fn lit(x: f64) -> String {
    if x == f64::INFINITY {
        "f64::INFINITY".into()
    } else if x == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else {
        assert!(x.is_finite(), "NaN in a model or stack");
        format!("{x:?}")
    }
}

fn lits(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| lit(*x)).collect();
    format!("[{}]", items.join(", "))
}

fn pose(p: &PoseConfig) -> String {
    format!("pose::<T>({}, {})", lits(&p.xyz), lits(&p.rpy))
}

fn fail(what: &str, e: impl std::fmt::Display) -> ! {
    panic!("tpik-firmware build.rs: {what}: {e}")
}

/// The generated module of one stack: the model, the controller and their names.
fn stack<const N: usize>(
    urdf_path: &Path,
    toml_path: &Path,
    urdf_file: &str,
    toml_file: &str,
) -> String {
    let (model, names): (Model<f64, N, FRAMES>, Names) =
        urdf::load(urdf_path).unwrap_or_else(|e| fail("loading the URDF", e));
    let cfg = config::load(toml_path).unwrap_or_else(|e| fail("loading the stack", e));
    let mut built: Controller<f64, N, FRAMES, LEVELS, ROWS> = cfg
        .build(model.clone(), &names, toml_file)
        .unwrap_or_else(|e| fail("building the stack", e));
    // the raw numbers of each joint (the model keeps the poses as quaternions; the loader
    // converts xyz/rpy to the scalar first, so the generated code must start from them too)
    let robot = urdf_rs::read_file(urdf_path).unwrap_or_else(|e| fail("reading the URDF", e));

    let frames = model.frame_count();
    let levels = cfg.levels.len();
    let mut rows = vec![0usize; levels];
    for i in 0..built.task_count() {
        let level = built.task_level(i).unwrap();
        let task = built.task_mut(i).unwrap();
        rows[level] += Task::<f64, N, FRAMES>::rows(&*task);
    }
    let max_rows = rows.iter().copied().max().unwrap_or(1);

    let mut s = String::new();
    let w = &mut s;
    writeln!(
        w,
        "// @generated by crates/tpik-firmware/build.rs from {urdf_file} and {toml_file}: do not edit.\n"
    )
    .unwrap();
    writeln!(w, "use super::support::*;\n").unwrap();
    writeln!(
        w,
        "/// `y = [q̇ ({}); v (6)]`.\npub const N: usize = {N};",
        N - 6
    )
    .unwrap();
    writeln!(
        w,
        "/// Frames of the model (the URDF's links).\npub const F: usize = {frames};"
    )
    .unwrap();
    writeln!(
        w,
        "/// Levels of the stack (the least-priority one apart).\npub const L: usize = {levels};"
    )
    .unwrap();
    writeln!(
        w,
        "/// Rows of the largest level ({rows:?}).\npub const R: usize = {max_rows};"
    )
    .unwrap();
    writeln!(
        w,
        "/// Tasks of the stack.\npub const TASKS: usize = {};",
        built.task_count()
    )
    .unwrap();
    writeln!(
        w,
        "/// The solver's rows per level: the largest level's, or the least-priority level's `N`.\n\
         pub const S: usize = if R > N {{ R }} else {{ N }};\n\
         /// The controller of this stack.\npub type Stack<T> = Controller<T, N, F, L, R, S>;"
    )
    .unwrap();
    writeln!(
        w,
        "/// Link name of each frame.\npub const FRAME_NAMES: [&str; F] = {:?};",
        names.frames
    )
    .unwrap();
    writeln!(
        w,
        "/// Name of each arm joint, in `q` order.\npub const JOINT_NAMES: [&str; N - 6] = {:?};",
        names.joints
    )
    .unwrap();
    writeln!(
        w,
        "/// `level: type` of each task.\npub const TASK_NAMES: [&str; TASKS] = {:?};\n",
        cfg.task_names()
    )
    .unwrap();

    // the model, frame by frame as urdf::parse adds them
    writeln!(w, "/// The model of `{urdf_file}`.").unwrap();
    writeln!(w, "pub fn model<T: Real>() -> Result<Model<T, N, F>> {{").unwrap();
    writeln!(w, "    let mut m = Model::<T, N, F>::new()?;").unwrap();
    for f in 1..frames {
        let frame = model.frame(f).unwrap();
        let link = &names.frames[f];
        let joint = robot
            .joints
            .iter()
            .find(|j| &j.child.link == link)
            .unwrap_or_else(|| fail("the URDF", format!("no joint to link {link}")));
        let origin = format!(
            "origin::<T>({}, {})",
            lits(&joint.origin.xyz.0),
            lits(&joint.origin.rpy.0)
        );
        let parent = frame.parent;
        writeln!(
            w,
            "    // frame {f} \"{link}\": joint \"{}\" from frame {parent} \"{}\"",
            joint.name, names.frames[parent]
        )
        .unwrap();
        match frame.joint {
            Joint::Fixed => writeln!(
                w,
                "    m.add_frame({parent}, {origin}, JointKind::Fixed, Vector3::zeros(), free())?;"
            )
            .unwrap(),
            Joint::Revolute { index, .. } | Joint::Prismatic { index, .. } => {
                let kind = if matches!(frame.joint, Joint::Revolute { .. }) {
                    "Revolute"
                } else {
                    "Prismatic"
                };
                let l = model.limits(index).unwrap();
                writeln!(
                    w,
                    "    m.add_frame({parent}, {origin}, JointKind::{kind}, vector::<T>({}), limits::<T>({}, {}, {}))?;",
                    lits(&joint.axis.xyz.0),
                    lit(l.lower),
                    lit(l.upper),
                    lit(l.velocity)
                )
                .unwrap();
            }
        }
    }
    writeln!(w, "    m.complete()?;\n    Ok(m)\n}}\n").unwrap();

    // the controller, as StackConfig::build makes it: its parameters, then the rest of it
    // configured in place (the firmware builds it into a static)
    let sv = &cfg.solver;
    let params = match sv.algorithm {
        AlgorithmConfig::Icat => format!(
            "Params::icat(T::lit({}), T::lit({}), T::lit({}))",
            lit(sv.lambda),
            lit(sv.threshold),
            lit(sv.eta)
        ),
        AlgorithmConfig::Paper => format!(
            "Params::paper(T::lit({}), T::lit({}))",
            lit(sv.lambda),
            lit(sv.threshold)
        ),
    };
    writeln!(w, "/// The solver's parameters of `{toml_file}`.").unwrap();
    writeln!(
        w,
        "pub fn params<T: Real>() -> Result<Params<T>> {{\n    {params}\n}}\n"
    )
    .unwrap();
    writeln!(w, "/// The controller of `{toml_file}` on [`model`].").unwrap();
    writeln!(w, "pub fn controller<T: Real>() -> Result<Stack<T>> {{").unwrap();
    writeln!(w, "    let model = model::<T>()?;").unwrap();
    writeln!(
        w,
        "    let mut c = Stack::<T>::new(model.clone(), params::<T>()?)?;"
    )
    .unwrap();
    writeln!(w, "    configure(&mut c, &model)?;\n    Ok(c)\n}}\n").unwrap();
    writeln!(
        w,
        "/// Everything of `{toml_file}` after `Controller::new(model, params())`: the least-priority\n\
         /// weights, the vehicle's actuated velocities, the bounds, the levels and tasks, the actions."
    )
    .unwrap();
    writeln!(
        w,
        "pub fn configure<T: Real>(c: &mut Stack<T>, model: &Model<T, N, F>) -> Result<()> {{"
    )
    .unwrap();
    writeln!(
        w,
        "    c.set_least_priority(least_priority::<T, N>({}, {}));",
        lit(cfg.least_priority.arm),
        lit(cfg.least_priority.vehicle)
    )
    .unwrap();
    let actuated: Vec<bool> = config::VEHICLE_VELOCITIES
        .iter()
        .map(|v| cfg.vehicle.actuated.iter().any(|a| a == v))
        .collect();
    writeln!(w, "    c.set_actuated_vehicle_velocities({actuated:?});").unwrap();
    if let Some(v) = &cfg.velocity_limits {
        writeln!(
            w,
            "    velocity_limits(c, model, {}, {}, {}, {})?;",
            v.joints_from_urdf,
            lit(v.vehicle_linear),
            lit(v.vehicle_angular),
            lit(v.floor)
        )
        .unwrap();
    }
    let frame = |name: &str| -> usize {
        names
            .frame(name)
            .unwrap_or_else(|| fail("the stack", format!("no link {name}")))
    };
    let goal = |g: &GoalConfig| match g {
        GoalConfig::Object(p) => format!("Goal::Object({})", pose(p)),
        GoalConfig::World(p) => format!("Goal::World({})", pose(p)),
    };
    for (li, level) in cfg.levels.iter().enumerate() {
        writeln!(
            w,
            "    // level {} \"{}\"\n    let l = c.add_level({})?;",
            li + 1,
            level.name.clone().unwrap_or_default(),
            level.equality
        )
        .unwrap();
        for task in &level.tasks {
            let t = match task {
                TaskConfig::JointLimits { band, gain } => format!(
                    "JointLimits(JointLimits::new(model, T::lit({}), T::lit({}))?)",
                    lit(*band),
                    lit(*gain)
                ),
                TaskConfig::Manipulability {
                    frame: f,
                    min,
                    band,
                    gain,
                    rows,
                } => format!(
                    "Manipulability(ManipulabilityTask::new(model, {}, ManipulabilityRows::{}, T::lit({}), T::lit({}), T::lit({}))?)",
                    frame(f),
                    match rows {
                        RowsConfig::Full => "Full",
                        RowsConfig::Position => "Position",
                    },
                    lit(*min),
                    lit(*band),
                    lit(*gain)
                ),
                TaskConfig::CameraCentering {
                    camera,
                    max,
                    band,
                    gain,
                } => format!(
                    "CameraCentering(CameraCentering::new(model, {}, T::lit({}), T::lit({}), T::lit({}))?)",
                    frame(camera),
                    lit(*max),
                    lit(*band),
                    lit(*gain)
                ),
                TaskConfig::HorizontalDistance {
                    frame: f,
                    max,
                    band,
                    gain,
                } => format!(
                    "HorizontalDistance(HorizontalDistance::new(model, {}, T::lit({}), T::lit({}), T::lit({}))?)",
                    frame(f),
                    lit(*max),
                    lit(*band),
                    lit(*gain)
                ),
                TaskConfig::Altitude {
                    frame: f,
                    min,
                    max,
                    band,
                    gain,
                } => format!(
                    "Altitude(Altitude::new(model, {}, T::lit({}), T::lit({}), T::lit({}), T::lit({}))?)",
                    frame(f),
                    lit(*min),
                    lit(*max),
                    lit(*band),
                    lit(*gain)
                ),
                TaskConfig::Tilt { max, band, gain } => format!(
                    "Tilt(Tilt::new(T::lit({}), T::lit({}), T::lit({}))?)",
                    lit(*max),
                    lit(*band),
                    lit(*gain)
                ),
                TaskConfig::FramePosition {
                    frame: f,
                    goal: g,
                    gain,
                    max_speed,
                } => format!(
                    "FramePosition(FramePosition::new(model, {}, {}, T::lit({}), T::lit({}))?)",
                    frame(f),
                    goal(g),
                    lit(*gain),
                    lit(*max_speed)
                ),
                TaskConfig::FrameOrientation {
                    frame: f,
                    goal: g,
                    gain,
                    max_speed,
                } => format!(
                    "FrameOrientation(FrameOrientation::new(model, {}, {}, T::lit({}), T::lit({}))?)",
                    frame(f),
                    goal(g),
                    lit(*gain),
                    lit(*max_speed)
                ),
                TaskConfig::VehicleHeading { yaw, gain } => format!(
                    "VehicleHeading(VehicleHeading::new(T::lit({}), T::lit({}))?)",
                    lit(*yaw),
                    lit(*gain)
                ),
                TaskConfig::ArmPosture { reference, gain } => format!(
                    "ArmPosture(ArmPosture::new(&{}.map(T::lit), T::lit({}))?)",
                    lits(reference),
                    lit(*gain)
                ),
                TaskConfig::Closure {
                    a,
                    b,
                    relative,
                    gain,
                } => format!(
                    "Closure(Closure::new(model, {}, {}, {}, T::lit({}))?)",
                    frame(a),
                    frame(b),
                    pose(relative),
                    lit(*gain)
                ),
                TaskConfig::HeldObject {
                    frame: f,
                    grasp,
                    goal: g,
                    gain,
                    max_speed,
                    max_rate,
                } => format!(
                    "HeldObject(HeldObject::new(model, {}, {}, {}, T::lit({}), T::lit({}), T::lit({}))?)",
                    frame(f),
                    pose(grasp),
                    goal(g),
                    lit(*gain),
                    lit(*max_speed),
                    lit(*max_rate)
                ),
            };
            writeln!(w, "    c.add_task(l, AnyTask::{t})?;").unwrap();
        }
    }
    if !cfg.actions.is_empty() {
        let mut masks = [0u64; tpik_core::controller::MAX_ACTIONS];
        let mut duration = 0.5;
        for (ai, action) in cfg.actions.iter().enumerate() {
            for name in &action.levels {
                let l = cfg
                    .levels
                    .iter()
                    .position(|lv| lv.name.as_deref() == Some(name.as_str()))
                    .unwrap();
                masks[ai] |= 1 << l;
            }
            duration = action.transition;
        }
        writeln!(
            w,
            "    c.set_actions(&{:?}, T::lit({}))?;",
            &masks[..cfg.actions.len()],
            lit(duration)
        )
        .unwrap();
    }
    writeln!(w, "    Ok(())\n}}").unwrap();
    s
}

/// The kinematic TRIDENT mission (`src/kinematic.rs`'s `Mission::default()`: the same start
/// about 3 m from the black box and above it, the same arm posture, `y` integrated exactly
/// at 100 Hz; without the vision noise, the object seen where it is), in f64; `STATES`
/// states evenly spaced over the approach and grasp, each with the vehicle velocity of the
/// step before (as a navigation would measure it, for the arm-vehicle coordination).
fn mission(urdf_path: &Path, toml_path: &Path) -> String {
    const N: usize = 13;
    let (model, names): (Model<f64, N, FRAMES>, Names) =
        urdf::load(urdf_path).unwrap_or_else(|e| fail("loading the URDF", e));
    let cfg = config::load(toml_path).unwrap_or_else(|e| fail("loading the stack", e));
    let mut c: Controller<f64, N, FRAMES, LEVELS, ROWS> = cfg
        .build(model, &names, "config/trident.toml")
        .unwrap_or_else(|e| fail("building the stack", e));
    let ee = names.frame("end_effector").expect("an end_effector link");
    let object = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.15),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
    );
    let start = Vector3::<f64>::new(-2.6, 1.5, 3.0);
    let yaw = (-start.y).atan2(-start.x);
    let mut vehicle = Isometry3::from_parts(
        Translation3::from(start),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    );
    let mut q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0];
    let grasp = Goal::Object(Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.25),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    ))
    .resolve(&object);
    let dt = 0.01;
    let mut trajectory = Vec::new();
    let mut velocity = [0.0; 6];
    let mut within_since: Option<f64> = None;
    for k in 0..6000 {
        let time = k as f64 * dt;
        let out = *c
            .step(&Input {
                q: &q,
                vehicle,
                object,
                vehicle_velocity: None,
                time,
            })
            .unwrap_or_else(|e| fail("the kinematic mission", e));
        trajectory.push((time, q, vehicle, velocity));
        let p = c.kinematics().pose(ee);
        let position_error = (grasp.translation.vector - p.translation.vector).norm();
        let angle_error = (grasp.rotation * p.rotation.inverse()).angle();
        if position_error < 0.01 && angle_error < 2f64.to_radians() {
            let since = *within_since.get_or_insert(time);
            if time - since >= 1.0 {
                break;
            }
        } else {
            within_since = None;
        }
        for (qj, vj) in q.iter_mut().zip(out.y.iter()) {
            *qj += vj * dt;
        }
        let lin = Vector3::new(out.y[7], out.y[8], out.y[9]);
        let ang = Vector3::new(out.y[10], out.y[11], out.y[12]);
        vehicle.translation.vector += vehicle.rotation * (lin * dt);
        vehicle.rotation *= UnitQuaternion::from_scaled_axis(ang * dt);
        velocity.copy_from_slice(&out.y.as_slice()[7..]);
    }
    let steps = trajectory.len();
    let mut s = String::new();
    let w = &mut s;
    writeln!(
        w,
        "// @generated by crates/tpik-firmware/build.rs: {STATES} states of the kinematic TRIDENT\n\
         // mission ({steps} steps of 10 ms, {:.2} s, until the grasp pose held for 1 s): do not edit.\n",
        trajectory.last().unwrap().0
    )
    .unwrap();
    writeln!(w, "use super::State;\n").unwrap();
    writeln!(w, "/// The states the firmware steps through, in order.").unwrap();
    writeln!(w, "pub const STATES: [State; {STATES}] = [").unwrap();
    for i in 0..STATES {
        let k = i * (steps - 1) / (STATES - 1);
        let (time, q, v, vel) = &trajectory[k];
        let quat = |iso: &Isometry3<f64>| {
            let c = iso.rotation.coords; // i, j, k, w
            [c[3], c[0], c[1], c[2]]
        };
        writeln!(
            w,
            "    State {{ step: {k}, time: {}, q: {}, vehicle: ({}, {}), object: ({}, {}), vehicle_velocity: {} }},",
            lit(*time),
            lits(q),
            lits(v.translation.vector.as_slice()),
            lits(&quat(v)),
            lits(object.translation.vector.as_slice()),
            lits(&quat(&object)),
            lits(vel)
        )
        .unwrap();
    }
    writeln!(w, "];").unwrap();
    s
}
