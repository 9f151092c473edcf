//! Action transitions: when the mission switches action (approach, grasp, ...), a level
//! entering the new action fades in and a level leaving it fades out, by a time ramp that
//! multiplies the level's activation (an increasing or decreasing raised-cosine bell over
//! the transition time; 0.5 s in the authors' code).

use crate::activation::{decreasing_bell, increasing_bell};
use crate::error::{Error, Result, finite_param};
use crate::scalar::Real;

/// The ramp of one level: 1 in both actions, rising if it enters, falling if it leaves, 0 in
/// neither. `elapsed` is the time since the switch (negative counts as 0), `duration > 0`.
pub fn ramp<T: Real>(in_previous: bool, in_current: bool, elapsed: T, duration: T) -> Result<T> {
    let elapsed = finite_param("elapsed", elapsed, "a finite time")?;
    Ok(ramp_unchecked(
        in_previous,
        in_current,
        elapsed,
        duration_param(duration)?,
    ))
}

fn duration_param<T: Real>(duration: T) -> Result<T> {
    let duration = finite_param("duration", duration, "a finite, positive duration")?;
    if duration > T::zero() {
        Ok(duration)
    } else {
        Err(Error::InvalidParameter {
            name: "duration",
            value: duration.to_f64(),
            expected: "a positive transition duration",
        })
    }
}

fn ramp_unchecked<T: Real>(in_previous: bool, in_current: bool, elapsed: T, duration: T) -> T {
    let elapsed = if elapsed > T::zero() {
        elapsed
    } else {
        T::zero()
    };
    match (in_previous, in_current) {
        (true, true) => T::one(),
        (false, true) => increasing_bell(elapsed, T::zero(), duration),
        (true, false) => decreasing_bell(elapsed, T::zero(), duration),
        (false, false) => T::zero(),
    }
}

/// The set of levels (indices below 64) an action contains, as a bit mask.
pub const fn levels(list: &[usize]) -> u64 {
    let mut mask = 0u64;
    let mut i = 0;
    while i < list.len() {
        if list[i] < 64 {
            mask |= 1 << list[i];
        }
        i += 1;
    }
    mask
}

/// `A` actions over up to 64 levels, the current one and the transition in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actions<T, const A: usize> {
    members: [u64; A],
    previous: Option<usize>,
    current: Option<usize>,
    switched_at: T,
    duration: T,
    smooth: bool,
}

impl<T: Real, const A: usize> Actions<T, A> {
    /// Actions given as level masks (see [`levels`]), switching over `duration > 0` seconds.
    /// No action is current until [`set`](Self::set).
    pub fn new(members: [u64; A], duration: T) -> Result<Self> {
        let duration = duration_param(duration)?;
        Ok(Self {
            members,
            previous: None,
            current: None,
            switched_at: T::zero(),
            duration,
            smooth: true,
        })
    }

    /// Switches to `action` at time `now`; with `smooth` false, levels jump to 0 or 1.
    pub fn set(&mut self, action: usize, now: T, smooth: bool) -> Result<()> {
        if action >= A {
            return Err(Error::InvalidParameter {
                name: "action",
                value: action as f64,
                expected: "an index below the number of actions",
            });
        }
        let now = finite_param("now", now, "a finite time")?;
        self.previous = self.current;
        self.current = Some(action);
        self.switched_at = now;
        self.smooth = smooth;
        Ok(())
    }

    /// The current action, if one was set.
    pub fn current(&self) -> Option<usize> {
        self.current
    }

    fn contains(&self, action: Option<usize>, level: usize) -> bool {
        action.is_some_and(|a| self.members[a] & (1 << level) != 0)
    }

    /// The ramp multiplying level `level`'s activation at time `now`.
    pub fn ramp(&self, level: usize, now: T) -> Result<T> {
        if level >= 64 {
            return Err(Error::InvalidParameter {
                name: "level",
                value: level as f64,
                expected: "a level index below 64",
            });
        }
        let now = finite_param("now", now, "a finite time")?;
        let before = self.contains(self.previous, level);
        let after = self.contains(self.current, level);
        if !self.smooth {
            return Ok(if after { T::one() } else { T::zero() });
        }
        Ok(ramp_unchecked(
            before,
            after,
            now - self.switched_at,
            self.duration,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_fade_in_and_out() {
        let mut acts = Actions::<f64, 2>::new([levels(&[0, 1]), levels(&[1, 2])], 0.5).unwrap();
        acts.set(0, 0.0, true).unwrap();
        assert_eq!(acts.ramp(0, 0.0).unwrap(), 0.0);
        assert_eq!(acts.ramp(0, 0.6).unwrap(), 1.0);
        acts.set(1, 1.0, true).unwrap();
        assert_eq!(acts.ramp(1, 1.1).unwrap(), 1.0); // in both
        assert!((acts.ramp(0, 1.25).unwrap() - 0.5).abs() < 1e-12); // leaving
        assert!((acts.ramp(2, 1.25).unwrap() - 0.5).abs() < 1e-12); // entering
        assert_eq!(acts.ramp(0, 2.0).unwrap(), 0.0);
        assert_eq!(acts.ramp(3, 2.0).unwrap(), 0.0);
        assert!(acts.set(2, 0.0, true).is_err());
        assert!(acts.ramp(0, f64::NAN).is_err());
    }
}
