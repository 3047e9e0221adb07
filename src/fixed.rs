//! Numbers with fixed decimals, as everything this tool writes has them: G-code's X/Y/Z (3) and
//! E (5), and the CSV of projected points (6).

/// Fixed decimals, and never `-0.000`: std's exact formatting, the reference for [`push_fixed`].
fn fixed(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    if text.starts_with('-') && text[1..].bytes().all(|b| b == b'0' || b == b'.') {
        text[1..].to_string()
    } else {
        text
    }
}

const MOST_DECIMALS: usize = 6;

/// Appends what [`fixed`] gives, for up to 6 decimals, from integers: std's exact formatting was
/// most of the writing. The digits are the value scaled and
/// rounded to an integer. That is the exact value's rounding: below 2^52 every half is a double,
/// and rounding the product to a double never carries it across one, only onto it; a product
/// that lands on a half, and values too large for this, are left to std.
pub fn push_fixed(out: &mut String, value: f64, decimals: usize) {
    const SCALE: [f64; MOST_DECIMALS + 1] = [1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6];
    const UNIT: [u64; MOST_DECIMALS + 1] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000];
    let scaled = value * SCALE[decimals];
    if scaled.abs() < 1e15 {
        let whole = scaled as i64; // toward zero
        let fraction = (scaled - whole as f64).abs(); // exact at these magnitudes
        if fraction != 0.5 {
            let magnitude = whole.unsigned_abs() + u64::from(fraction > 0.5);
            if magnitude > 0 && scaled < 0.0 {
                out.push('-');
            }
            let unit = UNIT[decimals];
            let mut digits = itoa::Buffer::new();
            out.push_str(digits.format(magnitude / unit));
            if decimals > 0 {
                let part = digits.format(magnitude % unit);
                out.push('.');
                out.extend(std::iter::repeat_n('0', decimals - part.len()));
                out.push_str(part);
            }
            return;
        }
    }
    out.push_str(&fixed(value, decimals));
}

#[cfg(test)]
mod tests {
    use super::*;

    use proptest::prelude::*;

    fn pushed(value: f64, decimals: usize) -> String {
        let mut out = String::new();
        push_fixed(&mut out, value, decimals);
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        /// The integer way writes what std's exact formatting writes: on any value, and on the
        /// values nearest the halves where rounding turns (k + ½ units, a few ulps either side).
        #[test]
        fn fixed_decimals_from_integers_are_std_s(value in prop_oneof![any::<f64>(), -1e7f64..1e7, -2.0f64..2.0], k in -10_000_000i64..10_000_000, ulps in -3i64..=3, decimals in 0usize..=MOST_DECIMALS) {
            prop_assert_eq!(pushed(value, decimals), fixed(value, decimals));
            let half = (k as f64 + 0.5) / 10f64.powi(decimals as i32);
            let near = f64::from_bits((half.to_bits() as i64 + ulps) as u64);
            prop_assert_eq!(pushed(near, decimals), fixed(near, decimals), "{:e}", near);
        }
    }

    #[test]
    fn numbers_have_fixed_decimals_and_no_negative_zero() {
        assert_eq!(fixed(1.0, 3), "1.000");
        assert_eq!(fixed(-0.0001, 3), "0.000");
        assert_eq!(fixed(-1.23456789, 5), "-1.23457");
        assert_eq!(fixed(1500.0, 0), "1500");
        assert_eq!(pushed(-0.000_000_4, 6), "0.000000");
        assert_eq!(pushed(0.000_001_2, 6), "0.000001");
    }
}
