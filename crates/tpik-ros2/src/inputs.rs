//! The gate between the bus and the controller: every message is checked before anything
//! of it is kept, and the newest message of each input decides. A valid one replaces the
//! input's state (converted to tpik's frames); an invalid one is counted, kept out, and
//! makes the input bad until a valid one comes (the robot's newest word about itself was
//! unusable: the node does not fall back on an older one). Nothing here allocates once
//! built.
//!
//! What is refused, by input (each a [`Fault`], counted and named in the diagnostics):
//! - joint states: a stamp going backwards or malformed; names and positions (and, when
//!   given, velocities and efforts) of different lengths; a model joint missing, none of
//!   the model's joints at all, a name twice; a NaN or infinite position of a model joint.
//!   Joints the model does not have are ignored (counted);
//! - odometry: a stamp going backwards or malformed; a frame other than the world's, a
//!   child frame other than the vehicle's; a NaN or infinity in the pose or the twist; a
//!   quaternion whose norm is not 1 within 10⁻⁶;
//! - the object's pose: the same, in the world frame.

use std::time::Instant;

use nalgebra::Isometry3;

use crate::frames::Frames;
use crate::line::Line;
use crate::msg::geometry_msgs::{Pose, PoseStamped};
use crate::msg::nav_msgs::Odometry;
use crate::msg::sensor_msgs::JointState;
use crate::msg::{Header, Time};

/// How far from unit a quaternion may be (tpik-rt's bound).
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// One of the node's inputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Input {
    /// `sensor_msgs/JointState`.
    JointStates = 0,
    /// `nav_msgs/Odometry`.
    Odometry = 1,
    /// `geometry_msgs/PoseStamped` of the object.
    ObjectPose = 2,
}

impl Input {
    /// Every input.
    pub const ALL: [Input; 3] = [Input::JointStates, Input::Odometry, Input::ObjectPose];

    /// Its name (the default topic's).
    pub fn name(self) -> &'static str {
        match self {
            Input::JointStates => "joint_states",
            Input::Odometry => "odometry",
            Input::ObjectPose => "object_pose",
        }
    }
}

/// What was wrong with a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Fault {
    /// Its stamp is before the last accepted one of the same input.
    StampBackwards = 0,
    /// Its stamp's nanoseconds are not below 10⁹.
    BadStamp = 1,
    /// A NaN or an infinity in a value the controller would use.
    NonFinite = 2,
    /// Arrays of different lengths (a joint state's names, positions, velocities, efforts).
    Length = 3,
    /// A joint of the model is not in the joint state.
    MissingJoint = 4,
    /// The joint state has none of the model's joints.
    UnknownJoints = 5,
    /// A joint name twice.
    DuplicateJoint = 6,
    /// Not in the frame expected (the world's; the vehicle's for an odometry's child).
    WrongFrame = 7,
    /// A quaternion whose norm is not 1 within [`UNIT_TOLERANCE`].
    NotUnit = 8,
}

impl Fault {
    /// Every fault.
    pub const ALL: [Fault; 9] = [
        Fault::StampBackwards,
        Fault::BadStamp,
        Fault::NonFinite,
        Fault::Length,
        Fault::MissingJoint,
        Fault::UnknownJoints,
        Fault::DuplicateJoint,
        Fault::WrongFrame,
        Fault::NotUnit,
    ];

    /// Its name in the diagnostics (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Fault::StampBackwards => "stamp_backwards",
            Fault::BadStamp => "bad_stamp",
            Fault::NonFinite => "non_finite",
            Fault::Length => "length",
            Fault::MissingJoint => "missing_joint",
            Fault::UnknownJoints => "unknown_joints",
            Fault::DuplicateJoint => "duplicate_joint",
            Fault::WrongFrame => "wrong_frame",
            Fault::NotUnit => "not_unit",
        }
    }
}

/// A refused message: which input, and what was wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rejection {
    /// The input.
    pub input: Input,
    /// What was wrong.
    pub fault: Fault,
}

/// Per input: messages received, accepted, and refused by fault.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InputCounters {
    /// Messages received.
    pub received: u64,
    /// Messages accepted.
    pub accepted: u64,
    /// Messages refused, by [`Fault`] (its discriminant).
    pub rejected: [u64; Fault::ALL.len()],
    /// Accepted joint states that also named joints the model does not have.
    pub extra_joints: u64,
}

impl InputCounters {
    /// Every refused message.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// The newest message of an input: its stamp, when it came, whether it was refused.
#[derive(Clone, Copy, Debug, Default)]
pub struct Slot {
    /// The last accepted message's stamp.
    pub stamp: Option<Time>,
    /// When the last accepted message came (the node's clock).
    pub arrived: Option<Instant>,
    /// Set when the newest message was refused; cleared by the next accepted one.
    pub refused: Option<Fault>,
    /// Messages accepted since the last [`Book::take_news`].
    pub news: bool,
}

/// Every input's newest message and counts, and the last refusal in words.
#[derive(Clone, Debug)]
pub struct Book {
    /// Each input's newest message, by [`Input`] (its discriminant).
    pub slots: [Slot; 3],
    /// Each input's counts, by [`Input`].
    pub counters: [InputCounters; 3],
    /// What the last refused message had wrong, in words.
    pub detail: Line,
}

impl Book {
    fn new() -> Self {
        Self {
            slots: [Slot::default(); 3],
            counters: [InputCounters::default(); 3],
            detail: Line::with_capacity(256),
        }
    }

    /// The slot of `input`.
    pub fn slot(&self, input: Input) -> &Slot {
        &self.slots[input as usize]
    }

    /// The counts of `input`.
    pub fn counters(&self, input: Input) -> &InputCounters {
        &self.counters[input as usize]
    }

    /// Whether any input was accepted since the last call, and clears it.
    pub fn take_news(&mut self) -> bool {
        let news = self.slots.iter().any(|s| s.news);
        for s in &mut self.slots {
            s.news = false;
        }
        news
    }

    /// The first input whose newest message was refused, and its fault.
    pub fn refused(&self) -> Option<Rejection> {
        Input::ALL.iter().find_map(|&input| {
            self.slots[input as usize]
                .refused
                .map(|fault| Rejection { input, fault })
        })
    }

    fn receive(&mut self, input: Input, stamp: Time) -> Result<(), Rejection> {
        self.counters[input as usize].received += 1;
        if !stamp.valid() {
            return Err(self.refuse(
                input,
                Fault::BadStamp,
                format_args!(
                    "stamp {}.{} has nanoseconds above 10^9",
                    stamp.sec, stamp.nanosec
                ),
            ));
        }
        if let Some(last) = self.slots[input as usize].stamp
            && stamp < last
        {
            return Err(self.refuse(
                input,
                Fault::StampBackwards,
                format_args!(
                    "stamp {}.{:09} is before the last accepted one, {}.{:09}",
                    stamp.sec, stamp.nanosec, last.sec, last.nanosec
                ),
            ));
        }
        Ok(())
    }

    fn refuse(&mut self, input: Input, fault: Fault, args: std::fmt::Arguments<'_>) -> Rejection {
        use std::fmt::Write;
        let i = input as usize;
        self.counters[i].rejected[fault as usize] += 1;
        self.slots[i].refused = Some(fault);
        self.detail.clear();
        let _ = write!(self.detail, "{}: ", input.name());
        let _ = self.detail.write_fmt(args);
        Rejection { input, fault }
    }

    fn frame(&mut self, input: Input, what: &str, got: &str, want: &str) -> Result<(), Rejection> {
        if got == want {
            return Ok(());
        }
        Err(self.refuse(
            input,
            Fault::WrongFrame,
            format_args!("{what} is {got:?}, expected {want:?}"),
        ))
    }

    fn finite(&mut self, input: Input, arrays: &[(&str, &[f64])]) -> Result<(), Rejection> {
        for (what, a) in arrays {
            if let Some(i) = a.iter().position(|x| !x.is_finite()) {
                return Err(self.refuse(
                    input,
                    Fault::NonFinite,
                    format_args!("{what}[{i}] is {}", a[i]),
                ));
            }
        }
        Ok(())
    }

    fn unit(&mut self, input: Input, q: [f64; 4]) -> Result<(), Rejection> {
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > UNIT_TOLERANCE {
            return Err(self.refuse(
                input,
                Fault::NotUnit,
                format_args!("the orientation's norm is {norm}, not 1"),
            ));
        }
        Ok(())
    }

    fn accept(&mut self, input: Input, stamp: Time, now: Instant) {
        let i = input as usize;
        self.counters[i].accepted += 1;
        self.slots[i] = Slot {
            stamp: Some(stamp),
            arrived: Some(now),
            refused: None,
            news: true,
        };
    }
}

/// The inputs as the controller will see them (tpik's frames), and their checks.
#[derive(Clone, Debug)]
pub struct Gate {
    frames: Frames,
    world_frame: String,
    vehicle_frame: String,
    joints: Vec<String>,
    /// Arm joint positions, model order.
    pub q: Vec<f64>,
    incoming: Vec<f64>,
    seen: Vec<bool>,
    /// The vehicle's pose (world, ENU/FLU).
    pub vehicle: Isometry3<f64>,
    /// The vehicle's body twist (FLU, linear then angular).
    pub vehicle_velocity: [f64; 6],
    /// The object's pose (world, ENU).
    pub object: Isometry3<f64>,
    /// The inputs' newest messages and counts.
    pub book: Book,
}

impl Gate {
    /// A gate for the model's arm joints (`joints`, in `q` order), the bus's frame
    /// convention, its world frame and the vehicle's (body) frame names.
    pub fn new(joints: &[String], frames: Frames, world_frame: &str, vehicle_frame: &str) -> Self {
        Self {
            frames,
            world_frame: world_frame.to_owned(),
            vehicle_frame: vehicle_frame.to_owned(),
            joints: joints.to_vec(),
            q: vec![0.0; joints.len()],
            incoming: vec![0.0; joints.len()],
            seen: vec![false; joints.len()],
            vehicle: Isometry3::identity(),
            vehicle_velocity: [0.0; 6],
            object: Isometry3::identity(),
            book: Book::new(),
        }
    }

    /// The frame convention.
    pub fn frames(&self) -> Frames {
        self.frames
    }

    /// A joint state: the model's joints by name, in any order, others ignored.
    pub fn joint_state(&mut self, m: &JointState, now: Instant) -> Result<(), Rejection> {
        let input = Input::JointStates;
        let book = &mut self.book;
        book.receive(input, m.header.stamp)?;
        let n = m.name.len();
        for (what, len, optional) in [
            ("position", m.position.len(), false),
            ("velocity", m.velocity.len(), true),
            ("effort", m.effort.len(), true),
        ] {
            if len != n && !(optional && len == 0) {
                return Err(book.refuse(
                    input,
                    Fault::Length,
                    format_args!("{n} names but {len} entries in {what}"),
                ));
            }
        }
        self.seen.fill(false);
        let mut extra = false;
        for (k, name) in m.name.iter().enumerate() {
            if m.name[..k].contains(name) {
                return Err(book.refuse(
                    input,
                    Fault::DuplicateJoint,
                    format_args!("joint {name:?} given twice"),
                ));
            }
            let Some(j) = self.joints.iter().position(|x| x == name) else {
                extra = true;
                continue;
            };
            let p = m.position[k];
            if !p.is_finite() {
                return Err(book.refuse(
                    input,
                    Fault::NonFinite,
                    format_args!("joint {name:?}'s position is {p}"),
                ));
            }
            self.incoming[j] = p;
            self.seen[j] = true;
        }
        if !self.joints.is_empty() && !self.seen.contains(&true) {
            return Err(book.refuse(
                input,
                Fault::UnknownJoints,
                format_args!("none of the model's joints among its {n} names"),
            ));
        }
        if let Some(j) = self.seen.iter().position(|s| !s) {
            return Err(book.refuse(
                input,
                Fault::MissingJoint,
                format_args!("the model's joint {:?} is missing", self.joints[j]),
            ));
        }
        self.q.copy_from_slice(&self.incoming);
        if extra {
            book.counters[input as usize].extra_joints += 1;
        }
        book.accept(input, m.header.stamp, now);
        Ok(())
    }

    /// The vehicle's odometry: its pose in the world frame, its twist in its own.
    pub fn odometry(&mut self, m: &Odometry, now: Instant) -> Result<(), Rejection> {
        let input = Input::Odometry;
        let v = m.twist.twist.to_array();
        let (p, q) = self.world_pose(input, &m.header, &m.pose.pose, ("twist", &v))?;
        self.book.frame(
            input,
            "child_frame_id",
            &m.child_frame_id,
            &self.vehicle_frame,
        )?;
        let f = self.frames;
        self.vehicle = tpik_core::model::pose_xyzw(f.position(p), f.vehicle_quaternion(q));
        self.vehicle_velocity = f.twist(v);
        self.book.accept(input, m.header.stamp, now);
        Ok(())
    }

    /// The object's pose in the world frame.
    pub fn object_pose(&mut self, m: &PoseStamped, now: Instant) -> Result<(), Rejection> {
        let input = Input::ObjectPose;
        let (p, q) = self.world_pose(input, &m.header, &m.pose, ("", &[]))?;
        let f = self.frames;
        self.object = tpik_core::model::pose_xyzw(f.position(p), f.world_quaternion(q));
        self.book.accept(input, m.header.stamp, now);
        Ok(())
    }

    /// What every pose in the world frame is checked for: its stamp, its frame, a NaN or an
    /// infinity in it (or in `also`, another of the message's arrays), a non-unit
    /// quaternion. Returns its position and quaternion as sent.
    fn world_pose(
        &mut self,
        input: Input,
        header: &Header,
        pose: &Pose,
        also: (&str, &[f64]),
    ) -> Result<([f64; 3], [f64; 4]), Rejection> {
        let book = &mut self.book;
        book.receive(input, header.stamp)?;
        book.frame(
            input,
            "header.frame_id",
            &header.frame_id,
            &self.world_frame,
        )?;
        let p = pose.position.to_array();
        let q = pose.orientation.to_xyzw();
        book.finite(input, &[("position", &p), ("orientation", &q), also])?;
        book.unit(input, q)?;
        Ok((p, q))
    }
}
