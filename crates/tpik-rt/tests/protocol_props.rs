//! Property tests of the protocol: arbitrary bytes never panic and never decode to a
//! message with a non-finite number or a non-unit quaternion; valid messages round-trip;
//! any corruption of a valid message either is rejected or decodes to a valid message.

use proptest::prelude::*;
use tpik_core::coop::Message;
use tpik_rt::protocol::{
    COMMAND_HEADER, COMMAND_MAX, COORDINATION_LEN, Command, Coordination, MAX_DOF, MAX_JOINTS,
    Object, Pose, Reason, STATE_HEADER, STATE_MAX, State, UNIT_TOLERANCE, VERSION,
};

fn finite() -> impl Strategy<Value = f64> {
    -1e6f64..1e6
}

fn pose() -> impl Strategy<Value = Pose> {
    (
        prop::array::uniform3(finite()),
        prop::array::uniform4(-1.0f64..1.0),
    )
        .prop_filter_map("a quaternion away from zero", |(p, q)| {
            let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            (n > 1e-3).then(|| Pose {
                position: p,
                orientation: q.map(|v| v / n),
            })
        })
}

fn state() -> impl Strategy<Value = State> {
    (
        (1..=u32::MAX, any::<u64>()),
        finite(),
        prop::collection::vec(finite(), 0..=MAX_JOINTS),
        pose(),
        prop::option::of(prop::array::uniform6(finite())),
        prop::option::of((pose(), finite())),
    )
        .prop_map(|((session, seq), t, q, vehicle, velocity, object)| {
            let mut s = State::new(seq, t, &q, vehicle).unwrap();
            s.session = session;
            s.velocity = velocity;
            s.object = object.map(|(pose, timestamp)| Object { pose, timestamp });
            s
        })
}

fn command() -> impl Strategy<Value = Command> {
    (
        prop::collection::vec(finite(), 0..=MAX_DOF),
        any::<[u64; 3]>(),
        (finite(), finite()),
        0..Reason::ALL.len(),
        any::<(bool, bool, u32, u32)>(),
        prop::array::uniform6(finite()),
    )
        .prop_map(
            |(y, [s, a, r], (ts, t), reason, (fresh, co, ns, session), vr)| {
                let reason = Reason::ALL[reason];
                let mut c = Command::zero(y.len(), Reason::Ok).unwrap();
                c.session = session;
                c.y_mut().copy_from_slice(&y);
                c.sequence = s;
                c.answers = a;
                c.received = r;
                c.state_timestamp = ts;
                c.time = t;
                c.fresh = fresh;
                c.coordinated = co;
                c.compute_ns = ns;
                c.vehicle_reference = vr;
                if reason != Reason::Ok {
                    c.make_unsafe(reason);
                }
                c
            },
        )
}

/// A message `Message::check` accepts: `H`'s diagonal in [0, 1], the rest finite.
fn coordination() -> impl Strategy<Value = Coordination> {
    (
        (0u8..2, any::<u32>(), finite(), any::<bool>()),
        prop::array::uniform6(finite()),
        prop::collection::vec(-1.0f64..1.0, 21),
        (0.0f64..1e3, 0.0f64..=1.0),
    )
        .prop_map(|((agent, seq, time, hearing), v, h, (weight, hold))| {
            let mut packed = [0.0; 21];
            packed.copy_from_slice(&h);
            let mut feasible = Message::unpack(&packed);
            for i in 0..6 {
                feasible[(i, i)] = feasible[(i, i)].abs();
            }
            Coordination(Message {
                agent,
                seq,
                time,
                velocity: v.into(),
                feasible,
                weight,
                hold,
                hearing,
            })
        })
}

fn valid_state(s: &State) {
    assert!(s.timestamp.is_finite());
    assert!(s.q().iter().all(|v| v.is_finite()));
    let poses = std::iter::once(&s.vehicle).chain(s.object.as_ref().map(|o| &o.pose));
    for p in poses {
        assert!(
            p.position
                .iter()
                .chain(&p.orientation)
                .all(|v| v.is_finite())
        );
        let n = p.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() <= UNIT_TOLERANCE);
    }
    assert!(s.velocity.is_none_or(|v| v.iter().all(|x| x.is_finite())));
    assert!(s.object.is_none_or(|o| o.timestamp.is_finite()));
}

fn valid_command(c: &Command) {
    assert!(
        c.y()
            .iter()
            .chain(&c.vehicle_reference)
            .all(|v| v.is_finite())
    );
    assert!(c.time.is_finite() && c.state_timestamp.is_finite());
    if !c.is_ok() {
        assert!(c.y().iter().chain(&c.vehicle_reference).all(|v| *v == 0.0));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..700)) {
        if let Ok(s) = State::decode(&bytes) {
            valid_state(&s);
        }
        if let Ok(c) = Command::decode(&bytes) {
            valid_command(&c);
        }
        if let Ok(m) = Coordination::decode(&bytes) {
            prop_assert!(m.0.check().is_ok());
        }
    }

    #[test]
    fn arbitrary_bytes_behind_a_valid_header_never_panic(
        joints in 0u16..20,
        dof in 0u16..24,
        flags in any::<u16>(),
        body in prop::collection::vec(any::<u8>(), 0..400),
    ) {
        // the magic and version right, so the decoder goes past its first checks
        let mut b = Vec::from(*b"TPKS");
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&flags.to_le_bytes());
        b.extend_from_slice(&body);
        if b.len() >= 32 {
            b[24..26].copy_from_slice(&joints.to_le_bytes());
            b[26..28].fill(0);
            b[28] |= 1; // a session, not 0
        }
        if let Ok(s) = State::decode(&b) {
            valid_state(&s);
            prop_assert_eq!(b.len(), STATE_HEADER + 8 * s.joints());
        }
        b[..4].copy_from_slice(b"TPKC");
        if b.len() >= 52 {
            b[50..52].copy_from_slice(&dof.to_le_bytes());
        }
        if b.len() >= COMMAND_HEADER {
            b[COMMAND_HEADER - 4..COMMAND_HEADER].fill(0);
        }
        if let Ok(c) = Command::decode(&b) {
            valid_command(&c);
            prop_assert_eq!(b.len(), COMMAND_HEADER + 8 * c.dof());
        }
    }

    #[test]
    fn arbitrary_bytes_behind_a_coordination_header_never_panic(
        flags in 0u16..4,
        agent in 0u8..3,
        body in prop::collection::vec(any::<u8>(), 0..300),
    ) {
        let mut b = Vec::from(*b"TPKA");
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&flags.to_le_bytes());
        b.extend_from_slice(&body);
        if b.len() >= 12 {
            b[8] = agent;
            b[9..12].fill(0);
        }
        if let Ok(m) = Coordination::decode(&b) {
            prop_assert_eq!(b.len(), COORDINATION_LEN);
            prop_assert!(m.0.check().is_ok());
        }
    }

    #[test]
    fn coordination_messages_round_trip(m in coordination()) {
        let b = m.to_bytes();
        prop_assert_eq!(b.len(), COORDINATION_LEN);
        prop_assert_eq!(Coordination::decode(&b), Ok(m));
    }

    #[test]
    fn corrupted_coordination_messages_are_rejected_or_valid(
        m in coordination(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
        shorten in any::<bool>(),
    ) {
        let mut b = m.to_bytes().to_vec();
        for (i, v) in edits {
            let i = i.index(b.len());
            b[i] = v;
        }
        if shorten {
            b.truncate(cut.index(b.len()));
        }
        if let Ok(d) = Coordination::decode(&b) {
            prop_assert!(d.0.check().is_ok());
            prop_assert_eq!(Coordination::decode(&d.to_bytes()), Ok(d));
        }
    }

    #[test]
    fn states_round_trip(s in state()) {
        let b = s.to_bytes();
        prop_assert_eq!(b.len(), s.encoded_len());
        prop_assert!(b.len() <= STATE_MAX);
        prop_assert_eq!(State::decode(&b), Ok(s));
    }

    #[test]
    fn commands_round_trip(c in command()) {
        let b = c.to_bytes();
        prop_assert!(b.len() <= COMMAND_MAX);
        prop_assert_eq!(Command::decode(&b), Ok(c));
    }

    #[test]
    fn corrupted_states_are_rejected_or_valid(
        s in state(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
        shorten in any::<bool>(),
    ) {
        let mut b = s.to_bytes().to_vec();
        for (i, v) in edits {
            let i = i.index(b.len());
            b[i] = v;
        }
        if shorten {
            b.truncate(cut.index(b.len()));
        }
        if let Ok(d) = State::decode(&b) {
            valid_state(&d);
            prop_assert_eq!(State::decode(&d.to_bytes()), Ok(d));
        }
    }

    #[test]
    fn corrupted_commands_are_rejected_or_valid(
        c in command(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let mut b = c.to_bytes().to_vec();
        for (i, v) in edits {
            let i = i.index(b.len());
            b[i] = v;
        }
        if let Ok(d) = Command::decode(&b) {
            valid_command(&d);
        }
    }
}
