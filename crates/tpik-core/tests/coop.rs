//! The cooperation policy of two agents carrying one object (tpik-core's `coop`), against
//! references computed here with nalgebra's SVD (no code shared with the core, which uses its
//! own Jacobi and QL eigensolvers); the numpy reference is tests/python/test_coop.py.

use std::path::PathBuf;

use nalgebra::{DMatrix, Isometry3, Matrix6, SMatrix, Translation3, UnitQuaternion, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik_core::controller::{Controller, Input};
use tpik_core::coop::{self, Cooperation, Local, Message, Policy};
use tpik_core::model::urdf;
use tpik_core::{Error, Regularization, config};

/// A file of the repository (the tests run in this crate's directory).
fn workspace(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

const N: usize = 13;
const F: usize = 32;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// An orthogonal projector of rank `r` onto a random subspace of R⁶.
fn projector(rng: &mut ChaCha8Rng, r: usize) -> Matrix6<f64> {
    if r == 0 {
        return Matrix6::zeros();
    }
    let a = DMatrix::from_fn(6, r, |_, _| rng.random_range(-1.0..1.0));
    let q = a.qr().q();
    let q = q.columns(0, r);
    Matrix6::from_fn(|i, j| (0..r).map(|k| q[(i, k)] * q[(j, k)]).sum())
}

fn random6(rng: &mut ChaCha8Rng) -> Vector6<f64> {
    Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

/// `blkdiag(H_a, H_b)(I − C^#C)[x̂; x̂]` with the null-space projector of `C` (6×12) from
/// faer's full SVD, and whether every singular value is clear of the regularization (above
/// 1e-3 or below 1e-9).
fn reference(
    h_a: &Matrix6<f64>,
    h_b: &Matrix6<f64>,
    x: &Vector6<f64>,
) -> (Vector6<f64>, Vector6<f64>, bool) {
    let c = faer::Mat::<f64>::from_fn(
        6,
        12,
        |i, j| {
            if j < 6 { h_a[(i, j)] } else { -h_b[(i, j - 6)] }
        },
    );
    let svd = c.svd().expect("svd");
    let (s, v) = (svd.S().column_vector(), svd.V());
    let mut u: Vec<f64> = (0..12).map(|i| x[i % 6]).collect();
    let mut clear = true;
    for k in 0..6 {
        clear &= s[k] > 1e-3 || s[k] < 1e-9;
        if s[k] > 1e-6 {
            let d: f64 = (0..12).map(|i| v[(i, k)] * x[i % 6]).sum();
            for (i, ui) in u.iter_mut().enumerate() {
                *ui -= d * v[(i, k)];
            }
        }
    }
    let va = Vector6::from_fn(|i, _| u[i]);
    let vb = Vector6::from_fn(|i, _| u[6 + i]);
    (h_a * va, h_b * vb, clear)
}

/// No regularization beyond the dropped directions: the exact projection.
fn exact() -> Regularization<f64> {
    Regularization::new(0.0, 1e-9).unwrap()
}

#[test]
fn projection_matches_the_svd_reference_for_every_pair_of_ranks() {
    let mut r = rng(1);
    let mut checked = 0;
    for ra in 0..=6 {
        for rb in 0..=6 {
            for _ in 0..6 {
                let (h_a, h_b) = (projector(&mut r, ra), projector(&mut r, rb));
                let x = random6(&mut r);
                let (ea, eb, clear) = reference(&h_a, &h_b, &x);
                if !clear {
                    continue;
                }
                let (a, b) = coop::project(&h_a, &h_b, &x, &exact()).unwrap();
                assert!((a - ea).norm() < 1e-9, "ranks {ra}, {rb}: x̃_a {a} vs {ea}");
                assert!((b - eb).norm() < 1e-9, "ranks {ra}, {rb}: x̃_b {b} vs {eb}");
                // both feasible, and the same velocity (a rigid grasp)
                assert!((h_a * a - a).norm() < 1e-9, "H_a x̃_a = x̃_a");
                assert!((h_b * b - b).norm() < 1e-9, "H_b x̃_b = x̃_b");
                assert!((a - b).norm() < 1e-9, "x̃_a = x̃_b");
                checked += 1;
            }
        }
    }
    assert!(checked > 250, "{checked} cases clear of the bell");
}

#[test]
fn equal_unconstrained_agents_get_the_desired_velocity() {
    let mut r = rng(2);
    for _ in 0..50 {
        let desired = random6(&mut r) * 0.2;
        let mu = coop::weight(0.1, &desired, &desired);
        assert_eq!(mu, 0.1);
        let x_hat = coop::blend(&desired, mu, &desired, mu).unwrap();
        let (a, b) =
            coop::project(&Matrix6::identity(), &Matrix6::identity(), &x_hat, &exact()).unwrap();
        assert!((a - desired).norm() < 1e-12 && (b - desired).norm() < 1e-12);
    }
}

#[test]
fn the_held_back_agent_weighs_more() {
    let desired = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
    let free = desired;
    let held = Vector6::zeros();
    let (mu_free, mu_held) = (
        coop::weight(0.01, &desired, &free),
        coop::weight(0.01, &desired, &held),
    );
    assert!(mu_held > 10.0 * mu_free);
    let x_hat = coop::blend(&free, mu_free, &held, mu_held).unwrap();
    // the blend leans to the agent that cannot follow
    assert!(x_hat[0] < 0.01 && x_hat[0] > 0.0, "{x_hat}");
    assert!(coop::blend(&free, 0.0, &held, 0.0).is_err());
    assert!(coop::blend(&free, -1.0, &held, 2.0).is_err());
}

/// `H = U diag(σ⁴/(σ⁴ + p(σ²))) Uᵀ` from faer's SVD of `J_o Q`, `p` the bell.
fn feasible_reference(x: &SMatrix<f64, 6, N>, lambda: f64, threshold: f64) -> Matrix6<f64> {
    let m = faer::Mat::<f64>::from_fn(6, N, |i, j| x[(i, j)]);
    let svd = m.svd().expect("svd");
    let (s, u) = (svd.S().column_vector(), svd.U());
    let mut h = Matrix6::zeros();
    for k in 0..6 {
        let e = s[k] * s[k];
        let p = if e <= threshold {
            lambda * (0.5 * (e / threshold * std::f64::consts::PI).cos() + 0.5)
        } else {
            0.0
        };
        if e > 1e-8 {
            let g = e * e / (e * e + p);
            for i in 0..6 {
                for j in 0..6 {
                    h[(i, j)] += g * u[(i, k)] * u[(j, k)];
                }
            }
        }
    }
    h
}

#[test]
fn feasible_projector_matches_the_svd_reference() {
    let mut r = rng(3);
    let reg = Regularization::new(1e-4, 1e-2).unwrap();
    for case in 0..200 {
        let j = SMatrix::<f64, 6, N>::from_fn(|_, _| r.random_range(-1.0..1.0));
        // Q: a projector of random rank, some directions scaled into the bell
        let rank = r.random_range(0..=N);
        let a = DMatrix::from_fn(N, N, |_, _| r.random_range(-1.0..1.0));
        let basis = a.qr().q();
        let mut q = SMatrix::<f64, N, N>::zeros();
        for k in 0..rank {
            let w = if case % 3 == 0 {
                r.random_range(0.0..0.2)
            } else {
                1.0
            };
            for i in 0..N {
                for l in 0..N {
                    q[(i, l)] += w * basis[(i, k)] * basis[(l, k)];
                }
            }
        }
        let h = coop::feasible(&j, &q, &reg).unwrap();
        let e = feasible_reference(&(j * q), 1e-4, 1e-2);
        assert!(
            (h - e).norm() < 1e-9,
            "case {case}: ‖H − ref‖ = {:e}",
            (h - e).norm()
        );
        assert_eq!(h, h.transpose(), "symmetric");
    }
    // no constraint: J_o J_o^#, the identity for a full-rank J_o
    let j = SMatrix::<f64, 6, N>::from_fn(|i, c| if i == c { 1.0 } else { 0.1 * (i + c) as f64 });
    let h = coop::feasible(&j, &SMatrix::identity(), &reg).unwrap();
    assert!((h - Matrix6::identity()).norm() < 1e-9);
    let mut bad = j;
    bad[(2, 3)] = f64::NAN;
    assert!(matches!(
        coop::feasible(&bad, &SMatrix::identity(), &reg),
        Err(Error::NonFinite { row: 2, col: 3, .. })
    ));
}

fn policy() -> Policy<f64> {
    Policy::new(0.01, exact(), 1.0, 2.0, 0.0).unwrap()
}

fn local(v: f64) -> Local<f64> {
    Local {
        desired: Vector6::new(v, 0.0, 0.0, 0.0, 0.0, 0.0),
        velocity: Vector6::new(v, 0.0, 0.0, 0.0, 0.0, 0.0),
        feasible: Matrix6::identity(),
    }
}

#[test]
fn a_silent_peer_makes_the_agent_hold_without_a_jump() {
    let (mut a, mut b) = (
        Cooperation::new(policy(), 0).unwrap(),
        Cooperation::new(policy(), 1).unwrap(),
    );
    let dt = 0.01;
    let mut last = Vector6::zeros();
    let mut largest_step: f64 = 0.0;
    let mut held_at = None;
    for k in 0..2000 {
        let t = k as f64 * dt;
        let (la, lb) = (local(0.1), local(0.1));
        // a message each 0.1 s, each way, until the link dies at 8 s
        if k % 10 == 0 {
            let (ma, mb) = (a.message(&la, t), b.message(&lb, t));
            if t < 8.0 {
                assert!(a.receive(&mb).unwrap() && b.receive(&ma).unwrap());
            }
        }
        let d = a.velocity(&la, t).unwrap();
        largest_step = largest_step.max((d.velocity - last).norm());
        last = d.velocity;
        if t > 5.0 && t < 8.0 {
            assert!(d.paired, "the pair of the same time");
            assert!(
                (d.velocity[0] - 0.1).abs() < 1e-12,
                "moving at {t}: {}",
                d.velocity
            );
        }
        if d.hold == 0.0 && t > 8.0 && held_at.is_none() {
            held_at = Some(t);
        }
        b.velocity(&lb, t).unwrap();
    }
    // stale after 1 s (the last message at 7.9 s), then a 2 s ramp to zero
    let held_at = held_at.expect("the agent holds");
    assert!((held_at - 10.9).abs() < 0.02, "held at {held_at}");
    assert_eq!(last, Vector6::zeros());
    // the largest change per step is the ramp's: 0.1 m/s over 2 s, 5e-4 per 10 ms
    assert!(
        largest_step <= 0.1 * dt / 2.0 + 1e-12,
        "largest step {largest_step}"
    );
}

#[test]
fn a_one_way_outage_stops_both() {
    let (mut a, mut b) = (
        Cooperation::new(policy(), 0).unwrap(),
        Cooperation::new(policy(), 1).unwrap(),
    );
    let mut last_b = 1.0;
    for k in 0..1500 {
        let t = k as f64 * 0.01;
        let (la, lb) = (local(0.1), local(0.1));
        if k % 10 == 0 {
            let (ma, mb) = (a.message(&la, t), b.message(&lb, t));
            // b always hears a; a stops hearing b at 5 s
            assert!(b.receive(&ma).unwrap());
            if t < 5.0 {
                a.receive(&mb).unwrap();
            }
        }
        a.velocity(&la, t).unwrap();
        last_b = b.velocity(&lb, t).unwrap().hold;
    }
    assert_eq!(last_b, 0.0, "b follows a's hold");
}

/// The parameter a refused message is refused for (`None`: taken, or refused otherwise).
fn refused(a: &mut Cooperation<f64>, m: &Message<f64>) -> Option<&'static str> {
    match a.receive(m) {
        Err(Error::InvalidParameter { name, .. }) => Some(name),
        _ => None,
    }
}

#[test]
fn bad_messages_are_refused_with_the_field_named() {
    let mut a = Cooperation::new(policy(), 0).unwrap();
    let good = Message {
        agent: 1,
        seq: 0,
        time: 1.0,
        velocity: Vector6::zeros(),
        feasible: Matrix6::identity(),
        weight: 0.1,
        hold: 1.0,
        hearing: true,
    };
    assert!(a.receive(&good).unwrap());
    let late = Message { time: 0.5, ..good };
    assert!(!a.receive(&late).unwrap(), "a late arrival is ignored");
    let own = Message {
        agent: 0,
        time: 2.0,
        ..good
    };
    assert_eq!(refused(&mut a, &own), Some("agent"));
    let mut h = Matrix6::identity();
    h[(0, 1)] = 0.3;
    let asym = Message {
        feasible: h,
        time: 2.0,
        ..good
    };
    assert_eq!(refused(&mut a, &asym), Some("feasible"));
    let mut v = Vector6::zeros();
    v[4] = f64::NAN;
    let nan = Message {
        velocity: v,
        time: 2.0,
        ..good
    };
    assert!(matches!(
        a.receive(&nan),
        Err(Error::NonFinite { row: 4, .. })
    ));
    let hold = Message {
        hold: 1.5,
        time: 2.0,
        ..good
    };
    assert_eq!(refused(&mut a, &hold), Some("hold"));
    // a kept message's time again is late too; the kept one is the peer's newest
    assert!(!a.receive(&Message { seq: 1, ..good }).unwrap());
    assert_eq!(a.peer(), Some(&good));
    // weights: finite and non-negative; the projector's diagonal within [0, 1] (a zero
    // projector is one: an agent that can move the object in no direction)
    for weight in [-0.1, f64::INFINITY] {
        let w = Message {
            weight,
            time: 2.0,
            ..good
        };
        assert_eq!(refused(&mut a, &w), Some("weight"), "weight {weight}");
    }
    let zero = Message {
        feasible: Matrix6::zeros(),
        time: 2.0,
        ..good
    };
    assert!(a.receive(&zero).unwrap());
    for d in [1.5, -0.5] {
        let m = Message {
            feasible: Matrix6::identity() * d,
            time: 3.0,
            ..good
        };
        assert_eq!(refused(&mut a, &m), Some("feasible"), "diagonal {d}");
    }
    assert!(Cooperation::new(policy(), 2).is_err());
    assert!(Policy::new(0.0, exact(), 1.0, 1.0, 0.0).is_err());
    assert!(Policy::new(0.1, exact(), f64::NAN, 1.0, 0.0).is_err());
    // the wire's 21 numbers give the matrix back
    let h = projector(&mut rng(9), 4);
    let h = (h + h.transpose()) / 2.0;
    assert_eq!(
        Message::unpack(
            &Message {
                feasible: h,
                ..good
            }
            .packed()
        ),
        h
    );
}

fn controller() -> (Controller<f64, N, F, 12, 16>, usize) {
    let (model, names) = urdf::load::<f64, N, F>(workspace("urdf/trident.urdf")).unwrap();
    let stack = config::load(workspace("config/trident_coop.toml")).unwrap();
    let object = stack
        .levels
        .iter()
        .position(|l| l.name.as_deref() == Some("object"))
        .unwrap();
    (
        stack.build(model, &names, "trident_coop.toml").unwrap(),
        object,
    )
}

fn state(r: &mut ChaCha8Rng) -> ([f64; 7], Isometry3<f64>, Isometry3<f64>) {
    let q = [
        r.random_range(-0.5..0.5),
        r.random_range(0.2..1.0),
        r.random_range(-0.5..0.5),
        r.random_range(0.6..1.6),
        r.random_range(-0.5..0.5),
        r.random_range(-1.0..0.0),
        r.random_range(-0.5..0.5),
    ];
    let vehicle = Isometry3::from_parts(
        Translation3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), 3.0),
        UnitQuaternion::from_euler_angles(
            r.random_range(-0.1..0.1),
            r.random_range(-0.1..0.1),
            r.random_range(-3.0..3.0),
        ),
    );
    let goal = Isometry3::from_parts(
        Translation3::new(r.random_range(-3.0..3.0), r.random_range(-3.0..3.0), 2.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, r.random_range(-1.0..1.0)),
    );
    (q, vehicle, goal)
}

#[test]
fn the_cooperative_solve_holds_the_velocity_as_its_first_constraint() {
    let (mut c, object) = controller();
    let mut r = rng(4);
    let mut worst: f64 = 0.0;
    // the stack's levels' rows, the object's left out, from a plain step
    let others: Vec<usize> = {
        let (q, vehicle, goal) = state(&mut rng(5));
        let input = Input {
            q: &q,
            vehicle,
            object: goal,
            vehicle_velocity: None,
            time: 0.0,
        };
        c.step(&input).unwrap();
        let reports = c.reports();
        assert!(reports.len() > 2, "a stack of several levels");
        (0..reports.len())
            .filter(|l| *l != object)
            .map(|l| reports[l].rows)
            .collect()
    };
    for _ in 0..100 {
        let (q, vehicle, goal) = state(&mut r);
        let input = Input {
            q: &q,
            vehicle,
            object: goal,
            vehicle_velocity: None,
            time: 0.0,
        };
        let local = c.local(&input, object).unwrap();
        // the local solve's output: its y, the vehicle's part of it to track
        let out = c.output();
        assert_eq!(out.vehicle_reference.as_slice(), &out.y.as_slice()[N - 6..]);
        // ẋ̄ is the object level's reference, rotated into the object's frame (its norm kept)
        let requested = c.reports()[object].requested;
        assert!(
            (local.desired.norm() - requested).abs() < 1e-12 * (1.0 + requested),
            "‖ẋ̄‖ {} against the level's requested {requested}",
            local.desired.norm()
        );
        // a cooperative velocity the agent can produce: H x for some x
        let x = local.feasible * Vector6::from_fn(|_, _| r.random_range(-0.05..0.05));
        let measured = Vector6::from_fn(|_, _| r.random_range(-0.05..0.05));
        let y = c.constrained(&x, None).unwrap().y;
        // the constraint first, then every other level of the stack in its order
        let rows: Vec<usize> = c.reports().iter().map(|r| r.rows).collect();
        assert_eq!(rows[0], 6);
        assert_eq!(rows[1..], others[..], "the levels after the constraint");
        // the object's twist y makes, by finite differences
        let achieved = object_twist(&q, &vehicle, &y);
        worst = worst.max((achieved - x).norm());
        // with the arm-vehicle coordination the arm's part follows the measured vehicle
        c.local(&input, object).unwrap();
        let out = c.constrained(&x, Some(measured)).unwrap();
        assert!(out.coordinated);
    }
    assert!(worst < 1e-6, "‖J_o y − x̃‖ up to {worst:e}");
    // the order of the two calls is checked
    assert!(matches!(
        c.constrained(&Vector6::zeros(), None),
        Err(Error::InvalidParameter {
            name: "object_level",
            ..
        })
    ));
    let (q, vehicle, goal) = state(&mut r);
    let input = Input {
        q: &q,
        vehicle,
        object: goal,
        vehicle_velocity: None,
        time: 0.0,
    };
    assert!(matches!(
        c.local(&input, 0),
        Err(Error::InvalidParameter {
            name: "object_level",
            ..
        })
    ));
    assert!(matches!(
        c.local(&input, 9),
        Err(Error::InvalidParameter {
            name: "object_level",
            ..
        })
    ));
}

/// The object's twist (at its origin, on its own axes) that `y` gives, by finite differences
/// of the object's pose along `y` (the end-effector's pose times the stack's grasp).
fn object_twist(
    q: &[f64; 7],
    vehicle: &Isometry3<f64>,
    y: &nalgebra::SVector<f64, N>,
) -> Vector6<f64> {
    let (model, names) = urdf::load::<f64, N, F>(workspace("urdf/trident.urdf")).unwrap();
    let ee = names.frame("end_effector").unwrap();
    let grasp = Isometry3::translation(0.0, 0.0, 0.1);
    let pose = |h: f64| {
        let mut qh = *q;
        for i in 0..7 {
            qh[i] += h * y[i];
        }
        // the vehicle's twist is in its own frame
        let v = nalgebra::Vector3::new(y[7], y[8], y[9]) * h;
        let w = nalgebra::Vector3::new(y[10], y[11], y[12]) * h;
        let vh = vehicle
            * Isometry3::from_parts(Translation3::from(v), UnitQuaternion::from_scaled_axis(w));
        let mut k = tpik_core::model::Kinematics::<f64, N, F>::new();
        k.update(&model, &qh, &vh).unwrap();
        k.pose(ee) * grasp
    };
    let h = 1e-6;
    let (p, m) = (pose(h), pose(-h));
    let v = (p.translation.vector - m.translation.vector) / (2.0 * h);
    let w = (p.rotation * m.rotation.inverse()).scaled_axis() / (2.0 * h);
    // on the object's own axes, as the cooperation exchanges it
    let r = pose(0.0).rotation.inverse();
    let (v, w) = (r * v, r * w);
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// Full strength after the first step with a `dt`, and the smoothing `smoothing`.
fn at_once(smoothing: f64) -> Policy<f64> {
    Policy::new(0.01, exact(), 10.0, 1e-6, smoothing).unwrap()
}

#[test]
fn the_decision_pairs_the_peer_s_message_with_its_own_of_that_time_in_agent_order() {
    let mut r = rng(11);
    for agent in [0u8, 1] {
        let mut me = Cooperation::new(at_once(0.0), agent).unwrap();
        let (h_me, h_peer) = (projector(&mut r, 4), projector(&mut r, 5));
        // 40 messages of its own (more than it keeps), each of another velocity
        let locals: Vec<Local<f64>> = (0..40)
            .map(|_| Local {
                desired: random6(&mut r),
                velocity: random6(&mut r),
                feasible: h_me,
            })
            .collect();
        let sent: Vec<Message<f64>> = (0..40)
            .map(|k| me.message(&locals[k], 0.1 * k as f64))
            .collect();
        // the peer's, of the time of its 38th
        let peer = Message {
            agent: 1 - agent,
            seq: 7,
            time: sent[37].time,
            velocity: random6(&mut r),
            feasible: h_peer,
            weight: 0.3,
            hold: 1.0,
            hearing: true,
        };
        assert!(me.receive(&peer).unwrap());
        me.velocity(&locals[39], 4.0).unwrap();
        let d = me.velocity(&locals[39], 4.5).unwrap();
        assert!(d.paired && d.hold == 1.0, "{d:?}");
        // agent 0's message first, whichever agent decides
        let mine = sent[37];
        let (a, b) = if agent == 0 {
            (&mine, &peer)
        } else {
            (&peer, &mine)
        };
        let x_hat = (a.velocity * a.weight + b.velocity * b.weight) / (a.weight + b.weight);
        let (ea, eb, clear) = reference(&a.feasible, &b.feasible, &x_hat);
        assert!(clear);
        let expected = if agent == 0 { ea } else { eb };
        assert!(
            (d.velocity - expected).norm() < 1e-9,
            "agent {agent}: {} vs {expected}",
            d.velocity
        );
        // and to the bit the agent's own part of the pair (the public functions: a
        // comparison of the policy with its parts, for the order of the arithmetic)
        let blended = coop::blend(&a.velocity, a.weight, &b.velocity, b.weight).unwrap();
        let (xa, xb) = coop::project(&a.feasible, &b.feasible, &blended, &exact()).unwrap();
        assert_eq!(
            d.velocity,
            if agent == 0 { xa } else { xb },
            "agent {agent}"
        );
    }
}

#[test]
fn the_decision_is_smoothed_at_the_policy_s_time_constant_and_time_only_goes_forward() {
    let s = 0.5;
    let mut me = Cooperation::new(at_once(s), 0).unwrap();
    let l = local(0.1);
    let mine = me.message(&l, 0.0);
    let peer = Message {
        agent: 1,
        seq: 0,
        hearing: true,
        ..mine
    };
    assert!(me.receive(&peer).unwrap());
    // the target: both agents alike, 0.1 along x
    for k in 0..=20 {
        let t = 0.1 * f64::from(k);
        let d = me.velocity(&l, t).unwrap();
        let expected = 0.1 * (1.0 - (-t / s).exp());
        assert!(
            (d.velocity[0] - expected).abs() < 1e-12,
            "at {t}: {} vs {expected}",
            d.velocity[0]
        );
    }
    assert!(matches!(
        me.velocity(&l, 1.0),
        Err(Error::InvalidParameter { name: "now", .. })
    ));
}
