//! Points bucketed in cubic cells and sorted by cell, for the neighbours of a point within one
//! cell's size (self-collision pairs, the body region near the cloth). Deterministic: the candidates
//! come in sorted cell order, ties by point index.

use crate::math::Vec3;

/// Points sorted by the cell of side `cell` they fall in.
pub(crate) struct CellGrid {
    cell: f64,
    /// `(cell, point index)`, sorted.
    sorted: Vec<([i64; 3], u32)>,
}

impl CellGrid {
    /// The grid of `points` with cells of side `cell` (> 0, finite; points finite).
    pub fn new(points: &[Vec3], cell: f64) -> Self {
        let mut sorted: Vec<([i64; 3], u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (cell_of(p, cell), i as u32))
            .collect();
        sorted.sort_unstable();
        Self { cell, sorted }
    }

    /// Calls `visit(j)` for every point `j` in the 27 cells around `p`'s (every point within one
    /// cell side of `p`, and some farther); stops early when `visit` returns `true`, and says
    /// whether it did.
    pub fn any_near(&self, p: &Vec3, mut visit: impl FnMut(usize) -> bool) -> bool {
        let [cx, cy, cz] = cell_of(p, self.cell);
        for dx in -1..=1 {
            for dy in -1..=1 {
                // The three cells of one (x, y) column next to each other in z are one run.
                let (a, b) = ([cx + dx, cy + dy, cz - 1], [cx + dx, cy + dy, cz + 1]);
                let from = self.sorted.partition_point(|(c, _)| *c < a);
                let to = from + self.sorted[from..].partition_point(|(c, _)| *c <= b);
                for &(_, j) in &self.sorted[from..to] {
                    if visit(j as usize) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// The cell of `p`.
fn cell_of(p: &Vec3, cell: f64) -> [i64; 3] {
    [
        (p.x / cell).floor() as i64,
        (p.y / cell).floor() as i64,
        (p.z / cell).floor() as i64,
    ]
}
