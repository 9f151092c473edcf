//! From a run-time size to the core's instantiation for it.

/// The largest `y` dimension the package is compiled for (arm joints + 6 for robots).
pub const MAX_DOF: usize = 20;

/// `dispatch!(n, N => expr)` evaluates `expr` with the const `N = n` for `n` in `1..=20`,
/// or gives `None`.
macro_rules! dispatch {
    ($n:expr, $N:ident => $e:expr) => {{
        macro_rules! arm {
            ($k:literal) => {{
                const $N: usize = $k;
                Some($e)
            }};
        }
        match $n {
            1 => arm!(1),
            2 => arm!(2),
            3 => arm!(3),
            4 => arm!(4),
            5 => arm!(5),
            6 => arm!(6),
            7 => arm!(7),
            8 => arm!(8),
            9 => arm!(9),
            10 => arm!(10),
            11 => arm!(11),
            12 => arm!(12),
            13 => arm!(13),
            14 => arm!(14),
            15 => arm!(15),
            16 => arm!(16),
            17 => arm!(17),
            18 => arm!(18),
            19 => arm!(19),
            20 => arm!(20),
            _ => None,
        }
    }};
}

pub(crate) use dispatch;
