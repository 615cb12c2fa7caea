//! The median of a benchmark's rounds or runs.

/// The median of sorted values: the middle one, or the mean of the middle two for an even
/// count; NaN for none.
pub fn median(sorted: &[f64]) -> f64 {
    let middle = sorted.len() / 2;
    match sorted.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => sorted[middle],
        _ => (sorted[middle - 1] + sorted[middle]) / 2.0,
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two() {
        assert_eq!(median(&[0.7, 0.8, 0.9]), 0.8);
        assert_eq!(median(&[0.6, 0.7, 0.9, 1.0]), 0.8);
        assert!(median(&[]).is_nan());
    }
}
