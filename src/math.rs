//! The small fixed-size vector types that every module shares, and the checks on them.
//!
//! The lowest layer of the crate: it depends on nalgebra only, and `mesh`, `linalg` and the modules
//! above them take their point type from here.

/// A 3D point or vector in `f64`.
pub type Vec3 = nalgebra::Vector3<f64>;

/// The first axis (0 = x, 1 = y, 2 = z) on which `p` has a NaN or infinite coordinate.
#[inline]
pub fn non_finite_axis(p: &Vec3) -> Option<usize> {
    (0..3).find(|&axis| !p[axis].is_finite())
}

/// The first point of `points` with a NaN or infinite coordinate, as `(index, axis)` with the
/// axis of its first such coordinate (0 = x, 1 = y, 2 = z); `None` when all are finite. O(n).
pub fn first_non_finite(points: &[Vec3]) -> Option<(usize, usize)> {
    points
        .iter()
        .enumerate()
        .find_map(|(index, p)| non_finite_axis(p).map(|axis| (index, axis)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_non_finite_names_point_and_axis() {
        let ok = Vec3::new(1.0, 2.0, 3.0);
        assert_eq!(first_non_finite(&[ok, ok]), None);
        assert_eq!(first_non_finite(&[]), None);
        let bad = Vec3::new(0.0, f64::NAN, f64::INFINITY);
        assert_eq!(first_non_finite(&[ok, bad, bad]), Some((1, 1)));
        assert_eq!(
            non_finite_axis(&Vec3::new(f64::NEG_INFINITY, 0.0, 0.0)),
            Some(0)
        );
    }
}
