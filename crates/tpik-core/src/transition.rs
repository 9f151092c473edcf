//! Action transitions: when the mission switches action (approach, grasp, ...), a level
//! entering the new action fades in and a level leaving it fades out, by a time ramp that
//! multiplies the level's activation (an increasing or decreasing raised-cosine bell over
//! the transition time; 0.5 s in the authors' code).
//!
//! The levels that belong to every action, the safety ones (joint limits, manipulability,
//! ...), are never faded: not at a switch, and not when the first action starts, so the
//! priority among them is strict from the first step. They are the levels no action names
//! and, with two actions or more, those every action names. Only an action's own levels fade
//! in when it starts.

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

/// Up to `A` actions over up to 64 levels, the current one and the transition in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actions<T, const A: usize> {
    members: [u64; A],
    count: usize,
    safety: u64,
    previous: Option<usize>,
    current: Option<usize>,
    switched_at: T,
    duration: T,
    smooth: bool,
}

impl<T: Real, const A: usize> Actions<T, A> {
    /// Actions given as level masks (see [`levels`]; one to `A` of them), switching over
    /// `duration > 0` seconds. No action is current until [`set`](Self::set).
    pub fn new(members: &[u64], duration: T) -> Result<Self> {
        let duration = duration_param(duration)?;
        if members.is_empty() || members.len() > A {
            return Err(Error::InvalidParameter {
                name: "actions",
                value: members.len() as f64,
                expected: "between one action and the capacity",
            });
        }
        let mut all = [0u64; A];
        all[..members.len()].copy_from_slice(members);
        let named = members.iter().fold(0, |m, a| m | a);
        let everywhere = members.iter().fold(u64::MAX, |m, a| m & a);
        let safety = !named | if members.len() > 1 { everywhere } else { 0 };
        Ok(Self {
            members: all,
            count: members.len(),
            safety,
            previous: None,
            current: None,
            switched_at: T::zero(),
            duration,
            smooth: true,
        })
    }

    /// Switches to `action` at time `now`; with `smooth` false, levels jump to 0 or 1.
    pub fn set(&mut self, action: usize, now: T, smooth: bool) -> Result<()> {
        if action >= self.count {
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

    /// The levels of every action (a bit mask): never faded.
    pub fn safety(&self) -> u64 {
        self.safety
    }

    /// Whether `level` is active in `action` (before the first action: the safety levels).
    fn contains(&self, action: Option<usize>, level: usize) -> bool {
        let mask = action.map_or(0, |a| self.members[a]) | self.safety;
        mask & (1 << level) != 0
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
    fn level_masks_hold_levels_below_64_only() {
        assert_eq!(levels(&[]), 0);
        assert_eq!(levels(&[0, 3, 63]), 1 | 1 << 3 | 1 << 63);
        // 64 and beyond have no bit: ignored, never wrapped onto level 0
        assert_eq!(levels(&[64, 65, 200]), 0);
        assert_eq!(levels(&[5, 64]), 1 << 5);
    }

    #[test]
    fn levels_fade_in_and_out() {
        // level 3 is in no action, level 1 in both: safety levels, never faded
        let mut acts = Actions::<f64, 4>::new(&[levels(&[0, 1]), levels(&[1, 2])], 0.5).unwrap();
        assert_eq!(acts.safety() & 0b1111, 0b1010);
        acts.set(0, 0.0, true).unwrap();
        assert_eq!(acts.ramp(0, 0.0).unwrap(), 0.0);
        assert!((acts.ramp(0, 0.25).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(acts.ramp(0, 0.6).unwrap(), 1.0);
        assert_eq!(acts.ramp(2, 0.25).unwrap(), 0.0);
        for level in [1, 3] {
            assert_eq!(acts.ramp(level, 0.0).unwrap(), 1.0, "level {level}");
        }
        acts.set(1, 1.0, true).unwrap();
        assert_eq!(acts.ramp(1, 1.1).unwrap(), 1.0); // in both
        assert!((acts.ramp(0, 1.25).unwrap() - 0.5).abs() < 1e-12); // leaving
        assert!((acts.ramp(2, 1.25).unwrap() - 0.5).abs() < 1e-12); // entering
        assert_eq!(acts.ramp(0, 2.0).unwrap(), 0.0);
        assert_eq!(acts.ramp(3, 1.25).unwrap(), 1.0);
        // two actions defined: a third is no action, whatever the capacity
        assert!(acts.set(2, 0.0, true).is_err());
        assert!(acts.ramp(0, f64::NAN).is_err());
        assert!(acts.ramp(64, 0.0).is_err());
    }

    #[test]
    fn a_single_action_fades_its_own_levels_in_and_none_other() {
        let mut acts = Actions::<f64, 8>::new(&[levels(&[2])], 2.0).unwrap();
        acts.set(0, 1.0, true).unwrap();
        assert!((acts.ramp(2, 2.0).unwrap() - 0.5).abs() < 1e-12);
        for level in [0, 1, 3] {
            assert_eq!(acts.ramp(level, 1.0).unwrap(), 1.0, "level {level}");
        }
        // chosen without a transition: on at once
        acts.set(0, 5.0, false).unwrap();
        assert_eq!(acts.ramp(2, 5.0).unwrap(), 1.0);
    }

    #[test]
    fn action_counts_outside_one_to_the_capacity_are_errors() {
        assert!(Actions::<f64, 2>::new(&[], 1.0).is_err());
        assert!(Actions::<f64, 2>::new(&[1, 2, 4], 1.0).is_err());
        assert!(Actions::<f64, 2>::new(&[1], 0.0).is_err());
        assert!(Actions::<f64, 2>::new(&[1], f64::NAN).is_err());
    }
}
