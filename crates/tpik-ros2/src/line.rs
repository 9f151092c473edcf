//! A line of text of fixed capacity: written with `write!` into memory reserved once, cut
//! (at a character boundary) rather than grown, so the control step writes its diagnostics
//! without touching the allocator. Written here because `String` grows and the
//! fixed-capacity crates' strings serialize as arrays in CDR; this one is a `String` inside.

use std::fmt;

/// Text of at most `capacity` bytes.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Line {
    text: String,
}

impl Line {
    /// An empty line with room for `capacity` bytes.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            text: String::with_capacity(capacity),
        }
    }

    /// Empties it (its memory stays).
    pub fn clear(&mut self) {
        self.text.clear();
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Writes `args` into `s` without growing it (what does not fit is cut).
    pub fn write_into(s: &mut String, args: fmt::Arguments<'_>) {
        let mut w = Bounded(s);
        // a full line is cut, not an error worth reporting
        let _ = fmt::write(&mut w, args);
    }
}

impl fmt::Write for Line {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        Bounded(&mut self.text).write_str(s)
    }
}

struct Bounded<'a>(&'a mut String);

impl fmt::Write for Bounded<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = self.0.capacity() - self.0.len();
        if s.len() <= room {
            self.0.push_str(s);
            return Ok(());
        }
        let mut cut = room;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        self.0.push_str(&s[..cut]);
        Err(fmt::Error)
    }
}

#[cfg(test)]
mod tests {
    use super::Line;
    use std::fmt::Write;

    #[test]
    fn cuts_at_its_capacity_instead_of_growing() {
        let mut l = Line::with_capacity(8);
        let cap = l.text.capacity();
        write!(l, "ab").unwrap();
        // what is left after "ab", then the rest cut
        assert!(write!(l, "{}", "x".repeat(cap)).is_err());
        assert_eq!(l.as_str(), format!("ab{}", "x".repeat(cap - 2)));
        assert_eq!(l.text.capacity(), cap);
        l.clear();
        assert_eq!(l.as_str(), "");
        assert_eq!(l.text.capacity(), cap);
    }

    #[test]
    fn cuts_at_a_character_boundary() {
        // an odd room for two-byte characters: the last one does not fit and is left out
        let mut l = Line::with_capacity(8);
        let cap = l.text.capacity();
        write!(l, "a").unwrap();
        let _ = write!(l, "{}", "é".repeat(cap));
        let room = cap - 1;
        assert_eq!(l.as_str(), format!("a{}", "é".repeat(room / 2)));
        // three-byte characters two bytes short of a fit
        let mut s = String::with_capacity(8);
        let cap = s.capacity();
        Line::write_into(&mut s, format_args!("{}", "€".repeat(cap)));
        assert_eq!(s, "€".repeat(cap / 3));
        assert_eq!(s.capacity(), cap);
    }
}
