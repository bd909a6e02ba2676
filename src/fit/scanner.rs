//! A virtual range scanner, for benchmarks with a realistic scan prior: orthographic range images
//! of a scene taken from several directions around the vertical axis, with Gaussian depth noise,
//! each triangulated as a grid (neighbouring samples joined unless their depths jump). What a
//! scanner misses (occluded folds, the inside of sleeves, grazing surfaces) is missing here too.

use rayon::prelude::*;

use crate::math::Vec3;
use crate::mesh::Polygons;
use crate::mesh::{build, geometry, BuildOptions, TriMesh};
use crate::query::SurfaceQuery;
use crate::rng::SplitMix64;

use super::FitError;

/// How the scene is scanned.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanOptions {
    /// Range images per ring, at equal angles around `up` (at least 1).
    pub views: usize,
    /// Elevations of the rings, in degrees above the horizontal (each in (-90, 90); at least one):
    /// cameras above and below see the surfaces that face up and down.
    pub elevations: Vec<f64>,
    /// Sample spacing on the image plane, in scene units (> 0).
    pub pitch: f64,
    /// Standard deviation of the depth noise along the ray, in scene units (>= 0).
    pub noise: f64,
    /// Neighbouring samples whose depths differ by more than this are not joined (> 0).
    pub max_jump: f64,
    /// The scene's vertical direction (the views turn about it).
    pub up: Vec3,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for ScanOptions {
    /// Six level views, 0.05 units pitch, 0.01 noise, 0.2 jump, `y` up (for scenes in
    /// decimetres: 5 mm samples with 1 mm noise, like a structured-light body scanner).
    fn default() -> Self {
        Self {
            views: 6,
            elevations: vec![0.0],
            pitch: 0.05,
            noise: 0.01,
            max_jump: 0.2,
            up: Vec3::y(),
            seed: 1,
        }
    }
}

fn bad(name: &'static str, value: f64, why: &'static str) -> FitError {
    FitError::BadOption { name, value, why }
}

/// Scans `visible` among `occluders` and returns the scan: one grid patch per view, every patch
/// its own set of vertices (overlapping views are not merged, as raw scans are not). Rays that
/// first hit an occluder give no sample: a segmented scan, e.g. of the garment with the skin
/// removed (the body still hides what is behind it). The image of a view covers the bounding box
/// of everything; rays run from outside it toward its centre.
///
/// O(views x samples x log F).
///
/// # Errors
///
/// [`FitError::BadOption`] for no view, no elevation or one outside (-90, 90) degrees, a pitch,
/// noise or jump out of range, an `up` of (near) zero length, a pitch giving over 20 000 samples
/// per image side, or a scan that hits nothing visible; [`FitError::Query`] with
/// [`crate::query::QueryError::EmptyMesh`] when `visible` has no face; [`FitError::Mesh`] when
/// the scene or the scan does not build as a mesh.
pub fn range_scan(
    visible: &[&TriMesh],
    occluders: &[&TriMesh],
    options: &ScanOptions,
) -> Result<TriMesh, FitError> {
    let o = options;
    if o.views == 0 {
        return Err(bad("views", 0.0, "at least one view is needed"));
    }
    if o.elevations.is_empty() {
        return Err(bad("elevations", 0.0, "at least one ring is needed"));
    }
    if let Some(&e) = o.elevations.iter().find(|e| e.is_nan() || e.abs() >= 90.0) {
        return Err(bad("elevations", e, "each must be in (-90, 90) degrees"));
    }
    for (name, v, ok) in [
        ("pitch", o.pitch, o.pitch > 0.0),
        ("noise", o.noise, o.noise >= 0.0),
        ("max_jump", o.max_jump, o.max_jump > 0.0),
    ] {
        if !(v.is_finite() && ok) {
            return Err(bad(name, v, "must be finite and positive (noise may be 0)"));
        }
    }
    let up = o.up.try_normalize(1e-12).ok_or(bad(
        "up",
        o.up.norm(),
        "must be a finite, non-zero vector",
    ))?;
    let visible_faces: usize = visible.iter().map(|m| m.n_faces()).sum();
    if visible_faces == 0 {
        return Err(FitError::Query(crate::query::QueryError::EmptyMesh));
    }
    let scene: Vec<&TriMesh> = visible.iter().chain(occluders).copied().collect();
    let union = union_mesh(&scene)?;
    let query = SurfaceQuery::new(&union)?;
    let bbox = geometry::bounding_box(&union);
    let centre = bbox.center();
    let radius = 0.5 * bbox.diagonal() + o.pitch;
    // A horizontal unit vector, then the view directions turned about `up`.
    let side = if up.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::z()
    };
    let h0 = (side - up * up.dot(&side)).normalize();
    let h1 = up.cross(&h0);
    let cells = (2.0 * radius / o.pitch).ceil() as usize + 1;
    if cells > 20_000 {
        return Err(bad(
            "pitch",
            o.pitch,
            "too fine for the scene: over 20000 samples per image side",
        ));
    }
    let mut positions = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let images = (0..o.elevations.len()).flat_map(|ring| (0..o.views).map(move |v| (ring, v)));
    for (ring, view) in images {
        let angle = std::f64::consts::TAU * view as f64 / o.views as f64;
        let elevation = o.elevations[ring].to_radians();
        // From a camera above (elevation > 0) the rays point down.
        let dir = -(h0 * angle.cos() + h1 * angle.sin()) * elevation.cos() - up * elevation.sin();
        let right = up.cross(&dir).normalize();
        let image_up = dir.cross(&right);
        let corner = centre - dir * (2.0 * radius) - right * radius - image_up * radius;
        let view = ring * o.views + view;
        // Row r, column c: the first hit (point, depth) of the ray through that sample.
        let rows: Vec<Vec<Option<(Vec3, f64)>>> = (0..cells)
            .into_par_iter()
            .map(|r| {
                let mut rng = SplitMix64::new(
                    o.seed ^ ((view as u64) << 40) ^ (r as u64).wrapping_mul(0x9e37_79b9),
                );
                (0..cells)
                    .map(|c| {
                        let origin =
                            corner + right * (c as f64 * o.pitch) + up * (r as f64 * o.pitch);
                        let hit = query.cast_ray(origin, dir, 4.0 * radius).ok().flatten()?;
                        // Faces keep their order in the union: visible meshes come first.
                        if hit.face.is_none_or(|f| f.idx() >= visible_faces) {
                            return None;
                        }
                        let t = hit.t + o.noise * rng.gaussian();
                        Some((origin + dir * t, t))
                    })
                    .collect()
            })
            .collect();
        grid_patch(&rows, o.max_jump, &mut positions, &mut triangles);
    }
    if triangles.is_empty() {
        return Err(bad(
            "views",
            o.views as f64,
            "the scan hit nothing (empty scene or pitch larger than it)",
        ));
    }
    let built = build(
        positions,
        &Polygons::from_triangles(&triangles),
        BuildOptions::lenient(),
    )?;
    Ok(built.mesh)
}

/// The meshes of `scene` as one mesh (disjoint components), faces in order: mesh after mesh.
fn union_mesh(scene: &[&TriMesh]) -> Result<TriMesh, FitError> {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for m in scene {
        let base = positions.len() as u32;
        positions.extend_from_slice(m.positions.as_slice());
        triangles.extend(
            m.triangle_indices()
                .into_iter()
                .map(|t| t.map(|v| v + base)),
        );
    }
    // Valid meshes side by side make a valid mesh: the strict build drops nothing, so face k of
    // the union is the k-th triangle given.
    Ok(TriMesh::from_triangles(positions, &triangles)?)
}

/// Triangulates one range image: each grid square whose four samples exist and whose depths
/// differ by at most `max_jump` becomes two triangles (counter-clockwise seen from the scanner).
/// A sample shared by exactly two diagonally opposite squares gets a second vertex, so the patch
/// stays manifold.
fn grid_patch(
    rows: &[Vec<Option<(Vec3, f64)>>],
    max_jump: f64,
    positions: &mut Vec<Vec3>,
    triangles: &mut Vec<[u32; 3]>,
) {
    let nr = rows.len();
    let nc = rows.first().map_or(0, Vec::len);
    if nr < 2 || nc < 2 {
        return;
    }
    let sample = |r: usize, c: usize| rows[r][c];
    let square = |r: usize, c: usize| -> bool {
        let corners = [
            sample(r, c),
            sample(r, c + 1),
            sample(r + 1, c + 1),
            sample(r + 1, c),
        ];
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for s in corners {
            match s {
                Some((_, t)) => {
                    lo = lo.min(t);
                    hi = hi.max(t);
                }
                None => return false,
            }
        }
        hi - lo <= max_jump
    };
    let (sr, sc) = (nr - 1, nc - 1);
    let on: Vec<bool> = (0..sr * sc).map(|k| square(k / sc, k % sc)).collect();
    let is_on = |r: isize, c: isize| {
        r >= 0
            && c >= 0
            && (r as usize) < sr
            && (c as usize) < sc
            && on[r as usize * sc + c as usize]
    };
    // Vertex ids per sample (u32::MAX: not yet made), and the second copy for bow-ties.
    let mut id = vec![u32::MAX; nr * nc];
    let mut second = vec![u32::MAX; nr * nc];
    let mut vertex = |r: usize, c: usize, copy: bool, positions: &mut Vec<Vec3>| -> u32 {
        let slot = if copy { &mut second } else { &mut id };
        let k = r * nc + c;
        if slot[k] == u32::MAX {
            slot[k] = positions.len() as u32;
            // Only corners of squares that are on are asked for, and those all exist.
            positions.push(sample(r, c).map_or(Vec3::zeros(), |s| s.0));
        }
        slot[k]
    };
    for r in 0..sr {
        for c in 0..sc {
            if !is_on(r as isize, c as isize) {
                continue;
            }
            // Corner (rr, cc) = (r + dr, c + dc) of this square. Of the sample's four squares,
            // the diagonal opposite of this one is (r + 2dr - 1, c + 2dc - 1) and the two that
            // share an edge with both are (r + 2dr - 1, c) and (r, c + 2dc - 1): with those two
            // off and the opposite on, the sample is a bow-tie.
            let mut corner = |rr: usize, cc: usize, positions: &mut Vec<Vec3>| -> u32 {
                let (dr, dc) = (rr as isize - r as isize, cc as isize - c as isize);
                let (or, oc) = (r as isize + 2 * dr - 1, c as isize + 2 * dc - 1);
                let bowtie = is_on(or, oc) && !is_on(or, c as isize) && !is_on(r as isize, oc);
                // Of the two diagonal squares, the later one (in scan order) takes the copy.
                let later = (or, oc) < (r as isize, c as isize);
                vertex(rr, cc, bowtie && later, positions)
            };
            let a = corner(r, c, positions);
            let b = corner(r, c + 1, positions);
            let d = corner(r + 1, c + 1, positions);
            let e = corner(r + 1, c, positions);
            // Rows run along `image_up`, columns along `right`, with `image_up x right = -dir`:
            // counter-clockwise seen from the scanner, so normals face it (outward).
            triangles.push([a, e, d]);
            triangles.push([a, d, b]);
        }
    }
}
