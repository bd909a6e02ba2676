//! [`FeatureLine`]: a named open polyline or closed loop of 3D points, optionally tied to template
//! vertices, with its basic measures.

use serde::{Deserialize, Serialize};

use super::error::{check_points, LinesError};
use crate::math::Vec3;
use crate::mesh::VertexId;

/// A feature line: a named open polyline or closed loop (edge loop) of 3D points.
///
/// Points are in the caller's units. A closed line has the implicit closing segment from the last
/// point back to the first; the first point is *not* repeated at the end. `vertices`, when present,
/// names the template vertex of each point (same length as `points`).
///
/// Invariants, established by [`FeatureLine::new`] and checked again by [`FeatureLine::validate`]
/// and on deserialization: at least 2 points (3 when closed), all coordinates finite, `vertices`
/// (if any) as long as `points`. The fields are public for convenience; after editing them call
/// [`FeatureLine::validate`], since the measuring methods assume the invariants.
///
/// Serialized (serde) as `{ name, points: [[x, y, z], ...], closed, vertices: [ids] | null }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "FeatureLineData", try_from = "FeatureLineData")]
pub struct FeatureLine {
    /// Name used in error messages and files (e.g. `"hem"`, `"left cuff"`).
    pub name: String,
    /// The points, in the caller's units.
    pub points: Vec<Vec3>,
    /// A loop (the last point connects to the first) or an open polyline.
    pub closed: bool,
    /// Optional template vertex ids, one per point.
    pub vertices: Option<Vec<VertexId>>,
}

/// The serialized form of a [`FeatureLine`] (nalgebra vectors as `[x, y, z]` arrays).
#[derive(Clone, Serialize, Deserialize)]
struct FeatureLineData {
    name: String,
    points: Vec<[f64; 3]>,
    closed: bool,
    #[serde(default)]
    vertices: Option<Vec<VertexId>>,
}

impl From<FeatureLine> for FeatureLineData {
    fn from(line: FeatureLine) -> Self {
        Self {
            name: line.name,
            points: line.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
            closed: line.closed,
            vertices: line.vertices,
        }
    }
}

impl TryFrom<FeatureLineData> for FeatureLine {
    type Error = LinesError;
    fn try_from(data: FeatureLineData) -> Result<Self, LinesError> {
        let line = Self {
            name: data.name,
            points: data.points.into_iter().map(Vec3::from).collect(),
            closed: data.closed,
            vertices: data.vertices,
        };
        line.validate()?;
        Ok(line)
    }
}

/// The fewest points a line may have: 3 for a loop, 2 for an open polyline.
pub(crate) const fn min_points(closed: bool) -> usize {
    if closed {
        3
    } else {
        2
    }
}

impl FeatureLine {
    /// A line named `name` through `points`, closed (a loop) or open.
    ///
    /// O(n).
    ///
    /// # Errors
    ///
    /// [`LinesError::TooFewPoints`] below 2 points (3 when closed), [`LinesError::NonFinite`] on a
    /// NaN or infinite coordinate.
    pub fn new(
        name: impl Into<String>,
        points: Vec<Vec3>,
        closed: bool,
    ) -> Result<Self, LinesError> {
        let line = Self {
            name: name.into(),
            points,
            closed,
            vertices: None,
        };
        line.validate()?;
        Ok(line)
    }

    /// The same line with template vertex ids, one per point.
    ///
    /// # Errors
    ///
    /// [`LinesError::LengthMismatch`] unless there is one id per point.
    pub fn with_vertices(mut self, ids: Vec<VertexId>) -> Result<Self, LinesError> {
        if ids.len() != self.points.len() {
            return Err(LinesError::LengthMismatch {
                name: self.name,
                what: "vertex ids",
                got: ids.len(),
                expected: self.points.len(),
            });
        }
        self.vertices = Some(ids);
        Ok(self)
    }

    /// Checks the invariants listed on [`FeatureLine`]. O(n).
    ///
    /// # Errors
    ///
    /// [`LinesError::TooFewPoints`] below 2 points (3 when closed), [`LinesError::NonFinite`] on a
    /// NaN or infinite coordinate, [`LinesError::LengthMismatch`] when vertex ids are present but
    /// not one per point.
    pub fn validate(&self) -> Result<(), LinesError> {
        check_points(&self.name, &self.points, min_points(self.closed))?;
        match &self.vertices {
            Some(ids) if ids.len() != self.points.len() => Err(LinesError::LengthMismatch {
                name: self.name.clone(),
                what: "vertex ids",
                got: ids.len(),
                expected: self.points.len(),
            }),
            _ => Ok(()),
        }
    }

    /// Number of points.
    pub fn n_points(&self) -> usize {
        self.points.len()
    }

    /// Number of segments: `n` for a loop (including the closing one), `n - 1` for an open line.
    pub fn segment_count(&self) -> usize {
        if self.closed {
            self.points.len()
        } else {
            self.points.len().saturating_sub(1)
        }
    }

    /// The segments as `(start, end)` point pairs, in order (a loop ends with the closing one).
    pub fn segments(&self) -> impl ExactSizeIterator<Item = (Vec3, Vec3)> + '_ {
        let n = self.points.len();
        (0..self.segment_count()).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// Total length of the segments, in the caller's units. O(n).
    pub fn arc_length(&self) -> f64 {
        self.segments().map(|(a, b)| (b - a).norm()).sum()
    }

    /// The mean of the points (the vertex centroid, not arc-length weighted). O(n).
    pub fn centroid(&self) -> Vec3 {
        let sum: Vec3 = self.points.iter().sum();
        sum / self.points.len() as f64
    }

    /// The same line traversed backwards: points (and vertex ids) in reverse order. For a loop the
    /// new first point is the old last one.
    pub fn reversed(&self) -> FeatureLine {
        let mut points = self.points.clone();
        points.reverse();
        let vertices = self.vertices.clone().map(|mut ids| {
            ids.reverse();
            ids
        });
        FeatureLine {
            name: self.name.clone(),
            points,
            closed: self.closed,
            vertices,
        }
    }
}
