//! The in-place initializers (`Controller::new_in`, and through it `Solver::init_at` and
//! `Work::init_at`) over memory filled with a non-zero pattern, not the zeroed memory a fresh
//! allocation or a firmware's .bss usually gives: every field as `new` writes it, bit for bit.
//! The comparison is of the two controllers' Debug forms, which print every field (each
//! float as its shortest round trip: exact for every value but NaN, and `new` writes none);
//! a write deleted from an initializer leaves the pattern's bytes, which print otherwise.

use core::mem::MaybeUninit;

use tpik::core::controller::Controller;
use tpik::core::model::urdf;
use tpik::core::{Params, Real};

/// Where two Debug forms first differ, with some context (they run to megabytes).
fn first_difference(a: &str, b: &str) -> Option<String> {
    let at = a
        .bytes()
        .zip(b.bytes())
        .position(|(x, y)| x != y)
        .or_else(|| (a.len() != b.len()).then(|| a.len().min(b.len())))?;
    let from = at.saturating_sub(200);
    let cut = |s: &str| {
        s.get(from..(at + 80).min(s.len()))
            .unwrap_or("")
            .to_string()
    };
    Some(format!(
        "at byte {at}:\n in place: …{}\n    new:   …{}",
        cut(a),
        cut(b)
    ))
}

fn same_in_place<T: Real, const L: usize, const R: usize>(params: Params<T>, pattern: u8) {
    let (model, _) = urdf::load::<T, 13, 32>("urdf/trident.urdf").unwrap();
    type C<T, const L: usize, const R: usize> = Controller<T, 13, 32, L, R>;
    let mut slot = Box::new(MaybeUninit::<C<T, L, R>>::uninit());
    // SAFETY: the slot is valid for writes of its size; nothing reads it before `new_in`
    unsafe {
        slot.as_mut_ptr()
            .cast::<u8>()
            .write_bytes(pattern, size_of::<C<T, L, R>>());
    }
    let in_place = C::<T, L, R>::new_in(&mut slot, model.clone(), params).unwrap();
    let new = C::<T, L, R>::new(model, params).unwrap();
    let (a, b) = (format!("{in_place:?}"), format!("{new:?}"));
    if let Some(d) = first_difference(&a, &b) {
        panic!("new_in over {pattern:#04x} is not new {d}");
    }
}

#[test]
fn built_in_place_over_a_pattern_it_is_new_field_by_field() {
    for pattern in [0xa5, 0x5a, 0xff, 0x01] {
        same_in_place::<f64, 12, 16>(Params::icat(1e-3, 1e-4, 1.0).unwrap(), pattern);
        same_in_place::<f64, 4, 32>(Params::paper(1e-3, 1e-4).unwrap(), pattern);
        same_in_place::<f32, 12, 16>(Params::icat(1e-3, 1e-4, 1.0).unwrap(), pattern);
    }
}
