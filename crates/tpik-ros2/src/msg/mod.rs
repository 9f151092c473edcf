//! The ROS 2 messages tpik speaks, as serde types whose CDR encoding is the ROS one (field
//! for field the `.msg` definitions of the standard packages, Kilted). Each module is one
//! package; each type names itself with [`Typed::TYPE`] (`package`, `Name`), which
//! ros2-client turns into the DDS type name (`sensor_msgs::msg::dds_::JointState_`).
//!
//! Times on the wire are `builtin_interfaces/Time` (`sec`, `nanosec`); tpik's clock is
//! seconds as f64, converted by [`Time::seconds`] and [`Time::from_seconds`].

pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;

use serde::{Deserialize, Serialize};

/// A message type: its ROS package and name.
pub trait Typed {
    /// (`package`, `Name`), e.g. (`sensor_msgs`, `JointState`).
    const TYPE: (&'static str, &'static str);
}

/// `builtin_interfaces/Time`: seconds and nanoseconds since the clock's epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, below 10⁹.
    pub nanosec: u32,
}

impl Time {
    /// Seconds as tpik's clock counts them: `sec + nanosec · 10⁻⁹` (two roundings, in this
    /// order: what a Python client computes as `sec + nanosec * 1e-9`).
    pub fn seconds(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    /// The time of `t` seconds, to the nearest nanosecond (saturating at the wire's range;
    /// a non-finite `t` gives zero).
    pub fn from_seconds(t: f64) -> Self {
        if !t.is_finite() {
            return Self::default();
        }
        // the range in integers: its top, 2^31 s less a nanosecond, is no f64 (it rounds up
        // to 2^31 s, which wraps); `as` saturates at i64's range first
        const MIN: i64 = i32::MIN as i64 * 1_000_000_000;
        const MAX: i64 = i32::MAX as i64 * 1_000_000_000 + 999_999_999;
        let ns = ((t * 1e9).round() as i64).clamp(MIN, MAX);
        Self {
            sec: ns.div_euclid(1_000_000_000) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Whether `nanosec` is below 10⁹ (a well-formed stamp).
    pub fn valid(self) -> bool {
        self.nanosec < 1_000_000_000
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}

/// CDR arrays of fixed length above serde's 32: `float64[36]` (a covariance).
pub(crate) mod fixed36 {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64; 36], s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for x in v {
            t.serialize_element(x)?;
        }
        t.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 36], D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = [f64; 36];
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; 36], A::Error> {
                let mut out = [0.0; 36];
                for (i, x) in out.iter_mut().enumerate() {
                    *x = seq
                        .next_element()?
                        .ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(out)
            }
        }
        d.deserialize_tuple(36, V)
    }
}

#[cfg(test)]
mod tests {
    use super::Time;

    #[test]
    fn seconds_and_back() {
        for t in [0.0, 1.5, 12.345_678_9, 1.7e9 + 0.25] {
            let s = Time::from_seconds(t);
            assert!(s.valid());
            assert!((s.seconds() - t).abs() <= 1e-9 + t * f64::EPSILON, "{t}");
        }
        assert_eq!(
            Time::from_seconds(-0.5),
            Time {
                sec: -1,
                nanosec: 500_000_000
            }
        );
        assert_eq!(Time::from_seconds(f64::NAN), Time::default());
        assert_eq!(Time { sec: 3, nanosec: 7 }.seconds(), 3.0 + 7.0 * 1e-9);
    }

    #[test]
    fn seconds_beyond_the_wire_saturate() {
        let top = Time {
            sec: i32::MAX,
            nanosec: 999_999_999,
        };
        assert_eq!(Time::from_seconds(1e12), top);
        assert_eq!(
            Time::from_seconds(f64::from(i32::MAX) + 0.5),
            Time {
                sec: i32::MAX,
                nanosec: 500_000_000
            }
        );
        assert_eq!(
            Time::from_seconds(-1e12),
            Time {
                sec: i32::MIN,
                nanosec: 0
            }
        );
        assert_eq!(
            Time::from_seconds(-3.25),
            Time {
                sec: -4,
                nanosec: 750_000_000
            }
        );
        assert_eq!(Time::from_seconds(f64::INFINITY), Time::default());
        assert!(
            top.valid()
                && !Time {
                    sec: 0,
                    nanosec: 1_000_000_000
                }
                .valid()
        );
    }

    // the covariance's 36 float64, through CDR as RustDDS encodes it
    #[test]
    fn a_covariance_goes_through_cdr() {
        use super::nav_msgs::Odometry;
        let mut m = Odometry::default();
        for (i, c) in m.pose.covariance.iter_mut().enumerate() {
            *c = i as f64 + 0.5;
        }
        m.twist.covariance[35] = -2.0;
        m.child_frame_id = "vehicle".into();
        let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&m).unwrap();
        let (back, _) =
            cdr_encoding::from_bytes::<Odometry, byteorder::LittleEndian>(&bytes).unwrap();
        assert_eq!(back, m);
        // 35 values where 36 are due: an error, not zeros
        let short = &bytes[..bytes.len() - 8];
        assert!(cdr_encoding::from_bytes::<Odometry, byteorder::LittleEndian>(short).is_err());
    }
}
