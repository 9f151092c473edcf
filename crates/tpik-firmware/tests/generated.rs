//! The generated code (build.rs) against tpik-core's own loaders, on the host: the model of
//! `urdf/trident.urdf` frame by frame, the controller of `config/trident.toml` task by task,
//! and `y`, the task states and the solver's reports over the firmware's states, in f32 and
//! f64, all bit for bit. The same for the dual-arm transport stack (a second stack through
//! the generator: the closure, two arms, 20 DOF).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector6};
use tpik_core::Real;
use tpik_core::config;
use tpik_core::controller::{Controller, Input};
use tpik_core::model::urdf;
use tpik_firmware::{Measured, PASSES, states, trident, trident_dual};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The exact bits of a scalar.
trait Bits {
    fn bits(self) -> u64;
}
impl Bits for f32 {
    fn bits(self) -> u64 {
        u64::from(self.to_bits())
    }
}
impl Bits for f64 {
    fn bits(self) -> u64 {
        self.to_bits()
    }
}

fn bits<T: Real + Bits>(v: impl IntoIterator<Item = T>) -> Vec<u64> {
    v.into_iter().map(Bits::bits).collect()
}

/// The loaders' model and controller for `urdf_file` + `toml_file`.
fn loaded<T: Real, const N: usize, const F: usize, const L: usize, const R: usize>(
    urdf_file: &str,
    toml_file: &str,
) -> (Controller<T, N, F, L, R>, urdf::Names, config::StackConfig) {
    let (model, names) = urdf::load::<T, N, F>(root().join(urdf_file))
        .unwrap_or_else(|e| panic!("loading {urdf_file}: {e}"));
    let cfg = config::load(root().join(toml_file)).unwrap_or_else(|e| panic!("{e}"));
    let c = cfg
        .build::<T, N, F, L, R>(model, &names, toml_file)
        .unwrap_or_else(|e| panic!("{e}"));
    (c, names, cfg)
}

/// Every frame, joint and limit of two models equal (bit for bit: `PartialEq` on `f32`/`f64`
/// fields, none of them NaN).
fn same_model<T: Real + Bits, const N: usize, const F: usize>(
    generated: &tpik_core::model::Model<T, N, F>,
    loaded: &tpik_core::model::Model<T, N, F>,
) {
    assert_eq!(generated.frame_count(), loaded.frame_count(), "frame count");
    assert_eq!(
        generated.frame_count(),
        F,
        "the generated model holds exactly its frames"
    );
    for f in 0..loaded.frame_count() {
        assert_eq!(generated.frame(f), loaded.frame(f), "frame {f}");
    }
    assert_eq!(generated.joint_count(), loaded.joint_count());
    for j in 0..loaded.joint_count() {
        assert_eq!(generated.joint_frame(j), loaded.joint_frame(j), "joint {j}");
        let (g, l) = (generated.limits(j).unwrap(), loaded.limits(j).unwrap());
        assert_eq!(
            bits([g.lower, g.upper, g.velocity]),
            bits([l.lower, l.upper, l.velocity]),
            "limits of joint {j}"
        );
    }
}

/// Both controllers step through the same inputs: the same `y`, vehicle reference, task
/// states and reports, bit for bit.
fn same_steps<
    T,
    const N: usize,
    const F: usize,
    const L: usize,
    const R: usize,
    const S: usize,
    const S2: usize,
>(
    generated: &mut Controller<T, N, F, L, R, S>,
    loaded: &mut Controller<T, N, F, L, R, S2>,
    inputs: &[Input<'_, T>],
    what: &str,
) where
    T: Real + Bits,
{
    assert_eq!(
        generated.task_count(),
        loaded.task_count(),
        "{what}: task count"
    );
    for i in 0..loaded.task_count() {
        assert_eq!(
            generated.task_level(i),
            loaded.task_level(i),
            "{what}: task {i} level"
        );
        assert_eq!(
            generated.task_mut(i).copied(),
            loaded.task_mut(i).copied(),
            "{what}: task {i}"
        );
    }
    for (k, input) in inputs.iter().enumerate() {
        let g = *generated
            .step(input)
            .unwrap_or_else(|e| panic!("{what} {k}: {e}"));
        let l = *loaded
            .step(input)
            .unwrap_or_else(|e| panic!("{what} {k}: {e}"));
        assert_eq!(
            bits(g.y.iter().copied()),
            bits(l.y.iter().copied()),
            "{what} {k}: y"
        );
        assert_eq!(
            bits(g.vehicle_reference.iter().copied()),
            bits(l.vehicle_reference.iter().copied()),
            "{what} {k}: vehicle reference"
        );
        assert_eq!(g.coordinated, l.coordinated);
        for i in 0..loaded.task_count() {
            assert_eq!(
                generated.task_state(i),
                loaded.task_state(i),
                "{what} {k}: task {i}"
            );
        }
        assert_eq!(generated.reports(), loaded.reports(), "{what} {k}: reports");
    }
}

fn trident_matches<T: Real + Bits>() {
    let (mut loaded, names, cfg) =
        loaded::<T, { trident::N }, { trident::F }, { trident::L }, { trident::R }>(
            "urdf/trident.urdf",
            "config/trident.toml",
        );
    assert_eq!(trident::FRAME_NAMES.as_slice(), names.frames.as_slice());
    assert_eq!(trident::JOINT_NAMES.as_slice(), names.joints.as_slice());
    assert_eq!(trident::TASK_NAMES.as_slice(), cfg.task_names().as_slice());
    let model = trident::model::<T>().unwrap();
    same_model(&model, loaded.model());
    let mut generated = trident::controller::<T>().unwrap();
    same_model(generated.model(), loaded.model());
    let measured: Vec<Measured<T>> = states::STATES.iter().map(Measured::new).collect();
    let inputs: Vec<Input<'_, T>> = PASSES
        .iter()
        .flat_map(|pass| measured.iter().map(|m| m.input(*pass)))
        .collect();
    same_steps(&mut generated, &mut loaded, &inputs, "trident");
}

#[test]
fn trident_f32_equals_the_loaders() {
    trident_matches::<f32>();
}

#[test]
fn trident_f64_equals_the_loaders() {
    trident_matches::<f64>();
}

/// The firmware's in-place construction (`params`, `Controller::new_in` into a slot,
/// `configure`) is the generated `controller()`, and so is `Controller::new`'s.
#[test]
fn in_place_construction_is_the_same() {
    let model = trident::model::<f32>().unwrap();
    let mut slot = Box::new(core::mem::MaybeUninit::<trident::Stack<f32>>::uninit());
    // not the zeroed memory of a fresh allocation or the firmware's .bss: a write the
    // construction skipped leaves these bytes, which no field of `new` holds
    // SAFETY: the slot is valid for writes of its size; nothing reads it before `new_in`
    unsafe {
        slot.as_mut_ptr()
            .cast::<u8>()
            .write_bytes(0xa5, size_of::<trident::Stack<f32>>());
    }
    let a = trident::Stack::new_in(&mut slot, model.clone(), trident::params().unwrap()).unwrap();
    trident::configure(a, &model).unwrap();
    let mut by_value = trident::Stack::new(model.clone(), trident::params().unwrap()).unwrap();
    trident::configure(&mut by_value, &model).unwrap();
    let mut b = trident::controller::<f32>().unwrap();
    let m: Vec<Measured<f32>> = states::STATES.iter().map(Measured::new).collect();
    let inputs: Vec<Input<'_, f32>> = PASSES
        .iter()
        .flat_map(|pass| m.iter().map(|m| m.input(*pass)))
        .collect();
    same_steps(a, &mut b, &inputs, "in place");
    let mut b = trident::controller::<f32>().unwrap();
    same_steps(&mut by_value, &mut b, &inputs, "by value");
}

fn dual_matches<T: Real + Bits>() {
    const N: usize = trident_dual::N;
    let (mut loaded, names, cfg) =
        loaded::<T, N, { trident_dual::F }, { trident_dual::L }, { trident_dual::R }>(
            "urdf/trident_dual.urdf",
            "config/trident_dual.toml",
        );
    assert_eq!(
        trident_dual::FRAME_NAMES.as_slice(),
        names.frames.as_slice()
    );
    assert_eq!(
        trident_dual::TASK_NAMES.as_slice(),
        cfg.task_names().as_slice()
    );
    let mut generated = trident_dual::controller::<T>().unwrap();
    same_model(generated.model(), loaded.model());
    // both arms in the posture of the single-arm states, the vehicle and the object there
    let lit = |x: f64| T::lit(x);
    let qs: Vec<[T; N - 6]> = states::STATES
        .iter()
        .map(|s| core::array::from_fn(|j| lit(s.q[j % 7] * if j < 7 { 1.0 } else { -1.0 })))
        .collect();
    let pose = |p: &tpik_firmware::Pose| {
        let (t, r) = p;
        Isometry3::from_parts(
            Translation3::new(lit(t[0]), lit(t[1]), lit(t[2])),
            UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
                lit(r[0]),
                lit(r[1]),
                lit(r[2]),
                lit(r[3]),
            )),
        )
    };
    let inputs: Vec<Input<'_, T>> = states::STATES
        .iter()
        .zip(&qs)
        .enumerate()
        .map(|(k, (s, q))| Input {
            q,
            vehicle: pose(&s.vehicle),
            object: pose(&s.object),
            vehicle_velocity: (k % 2 == 1)
                .then(|| Vector6::from_fn(|i, _| lit(s.vehicle_velocity[i]))),
            time: lit(s.time),
        })
        .collect();
    same_steps(&mut generated, &mut loaded, &inputs, "trident_dual");
}

#[test]
fn trident_dual_f32_equals_the_loaders() {
    dual_matches::<f32>();
}

#[test]
fn trident_dual_f64_equals_the_loaders() {
    dual_matches::<f64>();
}

/// The embedded states are the mission's: time increasing, quaternions of unit norm, every
/// number finite.
#[test]
fn states_are_sane() {
    let s = &states::STATES;
    assert!(s.windows(2).all(|w| w[0].time < w[1].time));
    for st in s {
        for (_, r) in [st.vehicle, st.object] {
            let n: f64 = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-12);
        }
        assert!(
            st.q.iter()
                .chain(&st.vehicle_velocity)
                .all(|x| x.is_finite())
        );
    }
}
