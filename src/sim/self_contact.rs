//! Self-collision of the garment's vertices: after each substep, two vertices closer than the
//! cloth's thickness that are not near each other on the rest garment are pushed apart to the
//! thickness (a grid of sorted cells finds the pairs). This keeps layers of one garment (a sleeve against
//! the torso, the two sides of a skirt between the legs) from meeting vertex to vertex; it does not
//! test edges against edges or vertices against triangle interiors, so a layer can still slip
//! through another between vertices when they are farther apart than the thickness.

use super::grid::CellGrid;
use super::system::Slot;
use crate::math::Vec3;

/// Pairs closer than this many thicknesses on the rest garment are neighbours, never separated.
const NEIGHBOUR_THICKNESSES: f64 = 3.0;

/// The rest shape and thickness of a garment's self-collision pass.
pub(crate) struct SelfContact {
    rest: Vec<Vec3>,
    thickness: f64,
}

impl SelfContact {
    /// For a garment with `rest` positions (metres) and `thickness` (metres, > 0).
    pub fn new(rest: &[Vec3], thickness: f64) -> Self {
        Self {
            rest: rest.to_vec(),
            thickness,
        }
    }

    /// Pushes apart the pairs of `x` closer than the thickness that are not rest neighbours, in
    /// vertex order (deterministic), and adds the moves divided by `h` to the velocities `v`.
    /// Pinned vertices do not move. Returns the pairs moved.
    pub fn separate(&self, x: &mut [Vec3], v: &mut [Vec3], slot: &[Slot], h: f64) -> usize {
        let r = self.thickness;
        let grid = CellGrid::new(x, r);
        let neighbour2 = (NEIGHBOUR_THICKNESSES * r).powi(2);
        let mut pairs = Vec::new();
        for (i, p) in x.iter().enumerate() {
            grid.any_near(p, |j| {
                if j > i
                    && (x[j] - p).norm_squared() < r * r
                    && (self.rest[j] - self.rest[i]).norm_squared() > neighbour2
                {
                    pairs.push((i, j));
                }
                false
            });
        }
        pairs.sort_unstable();
        let mut moved = 0;
        for (i, j) in pairs {
            let d = x[j] - x[i];
            let len = d.norm();
            if len >= r {
                continue;
            }
            let dir = if len > 1e-12 { d / len } else { Vec3::y() };
            let (fi, fj) = (
                matches!(slot[i], Slot::Free(_)),
                matches!(slot[j], Slot::Free(_)),
            );
            let gap = r - len;
            let (si, sj) = match (fi, fj) {
                (true, true) => (0.5 * gap, 0.5 * gap),
                (true, false) => (gap, 0.0),
                (false, true) => (0.0, gap),
                (false, false) => continue,
            };
            x[i] -= dir * si;
            x[j] += dir * sj;
            v[i] -= dir * (si / h);
            v[j] += dir * (sj / h);
            moved += 1;
        }
        moved
    }
}
