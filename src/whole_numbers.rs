//! Whole numbers around a float, by a cast and a compare: `ceil` and `floor` are library calls on
//! baseline x86-64, and the loops that ask for them ask often (a path's subdivision counts; the
//! printed top's cells).

/// The first whole number at or after `t`, and no less than 0: `t.ceil().max(0.0)`, saturating.
pub(crate) fn first_at_or_after(t: f64) -> usize {
    if t.is_nan() || t <= 0.0 {
        return 0; // as `max` gives for NaN
    }
    let whole = t as usize;
    whole.saturating_add(usize::from((whole as f64) < t))
}

/// The first whole number after `t`, and no less than 0: `(t.floor() + 1.0).max(0.0)`.
pub(crate) fn first_after(t: f64) -> usize {
    if t >= 0.0 { (t as usize).saturating_add(1) } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_numbers_around_t_are_ceil_and_floor_by_another_way() {
        let samples =
            [-3.5, -1.0, -0.5, -0.0, 0.0, 1e-300, 0.25, 1.0, 2.0, 2.5, 1e6 + 0.5, 4503599627370497.0, 1e30, f64::NAN];
        for t in samples {
            assert_eq!(first_at_or_after(t), t.ceil().max(0.0) as usize, "{t}");
            assert_eq!(first_after(t), (t.floor() + 1.0).max(0.0) as usize, "{t}");
        }
    }
}
