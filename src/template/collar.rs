//! A collar: a strip of quads grown from a template's `neck` line (the DARTs paper, Fig. 8).
//!
//! **Construction.** Let `v_0 .. v_{n-1}` be the neck loop (in boundary direction, as every
//! feature line: `v_k -> v_{k+1}` is an edge of a template face) and `c` its centroid. Row
//! `r = 1 ..= rows` holds one new vertex per neck vertex,
//! `u^r_k = v_k + (r / rows) * height * (Y + flare * o_k)`, where `Y` is the body's up (+Y) and `o_k`
//! the unit horizontal direction from `c` to `v_k` (zero when `v_k` is straight above or below
//! `c`). Rows are joined by the quads `(u^{r-1}_{k+1}, u^{r-1}_k, u^r_k, u^r_{k+1})` with `u^0 = v`,
//! which keeps the template consistently oriented.
//!
//! **Result.** The top row becomes the template's new `neck` line (same name, same place in
//! [`Template::lines`]), so the boundary is still exactly the named lines; the old neck loop becomes
//! the closed seam `collar`. Springs: the old neck's along-line springs become along-seam springs of
//! `collar` (their rest lengths kept), across-seam springs over `collar` and along-line springs of
//! the new neck are added, measured on the result. New vertices map to the body point of the neck
//! vertex they grow from. Heights are in template units (decimetres for the bundled library).

use std::collections::HashSet;

use super::garment::{Seam, SpringKind, Template};
use super::seams::springs;
use super::TemplateError;
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::{build, BuildOptions, VertexId};

/// The name of the line a collar grows from (and of the line it ends in).
pub const NECK_LINE: &str = "neck";
/// The name of the seam a collar is sewn on with.
pub const COLLAR_SEAM: &str = "collar";

/// Options of [`add_collar`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollarOptions {
    /// Rise of the top loop above the neck loop along +Y, template units (dm); finite and > 0.
    pub height: f64,
    /// Rows of quads (at least 1).
    pub rows: usize,
    /// Outward lean: horizontal offset at the top per unit of rise (0: straight up); finite, >= 0.
    pub flare: f64,
}

impl Default for CollarOptions {
    fn default() -> Self {
        Self {
            height: 0.3,
            rows: 3,
            flare: 0.15,
        }
    }
}

/// The template with a collar grown from its `neck` line (see the module docs). The input is left
/// unchanged; the result is validated ([`Template::validate`]).
///
/// O(V + F).
///
/// # Errors
///
/// [`TemplateError::Invalid`] for a height that is not finite and positive, a negative or
/// non-finite flare, zero rows, no `neck` line (the message lists the template's lines), a `neck`
/// line without vertex ids, a seam already named `collar`, or a result that fails validation;
/// [`TemplateError::Mesh`] when the strip cannot be built (e.g. a height so small that its quads
/// are degenerate).
pub fn add_collar(template: &Template, options: &CollarOptions) -> Result<Template, TemplateError> {
    let invalid = TemplateError::Invalid;
    if !(options.height.is_finite() && options.height > 0.0) {
        return Err(invalid(format!(
            "collar height must be finite and > 0, got {}",
            options.height
        )));
    }
    if !(options.flare.is_finite() && options.flare >= 0.0) {
        return Err(invalid(format!(
            "collar flare must be finite and >= 0, got {}",
            options.flare
        )));
    }
    if options.rows == 0 {
        return Err(invalid("a collar needs at least one row".into()));
    }
    let index = template
        .lines
        .iter()
        .position(|l| l.name == NECK_LINE)
        .ok_or_else(|| {
            invalid(format!(
                "the {} template has no {NECK_LINE:?} line to attach a collar to (its lines: {})",
                template.category,
                template.line_names().join(", ")
            ))
        })?;
    if template.seams.iter().any(|s| s.name == COLLAR_SEAM) {
        return Err(invalid(format!(
            "the {} template already has a {COLLAR_SEAM:?} seam",
            template.category
        )));
    }
    let neck: Vec<VertexId> = template.lines[index]
        .vertices
        .clone()
        .ok_or_else(|| invalid(format!("the {NECK_LINE:?} line has no vertex ids")))?;
    let n = neck.len();
    let mesh = &template.mesh;
    let mut positions: Vec<Vec3> = mesh.positions.as_slice().to_vec();
    let mut body_map = template.body_map.clone();
    let centroid = neck.iter().map(|&v| mesh.position(v)).sum::<Vec3>() / n as f64;
    let up = Vec3::y();
    let mut polygons = template.polygons.clone();
    let mut previous: Vec<u32> = neck.iter().map(|v| v.0).collect();
    for r in 1..=options.rows {
        let s = r as f64 / options.rows as f64;
        let mut row = Vec::with_capacity(n);
        for &v in &neck {
            let p = mesh.position(v);
            let d = p - centroid;
            let horizontal = d - up * up.dot(&d);
            let out = horizontal.try_normalize(1e-12).unwrap_or_else(Vec3::zeros);
            row.push(positions.len() as u32);
            positions.push(p + (up + out * options.flare) * (s * options.height));
            body_map.push(body_map[v.idx()]);
        }
        for k in 0..n {
            let k1 = (k + 1) % n;
            polygons.push(&[previous[k1], previous[k], row[k], row[k1]]);
        }
        previous = row;
    }
    let new_mesh = build(positions, &polygons, BuildOptions::default())?.mesh;
    let top: Vec<VertexId> = previous.iter().map(|&v| VertexId(v)).collect();
    let top_line = FeatureLine::new(
        NECK_LINE,
        top.iter().map(|&v| new_mesh.position(v)).collect(),
        true,
    )
    .and_then(|l| l.with_vertices(top))
    .map_err(|e| invalid(e.to_string()))?;
    let seam = Seam {
        name: COLLAR_SEAM.into(),
        vertices: neck.clone(),
        closed: true,
    };

    // The old neck's along-line springs, by vertex pair: they become along-seam springs.
    let on_neck: HashSet<VertexId> = neck.iter().copied().collect();
    let is_old_neck_spring = |a: VertexId, b: VertexId, kind: SpringKind| {
        kind == SpringKind::AlongLine && on_neck.contains(&a) && on_neck.contains(&b)
    };
    let mut kept: Vec<_> = template
        .springs
        .iter()
        .filter(|s| !is_old_neck_spring(s.a, s.b, s.kind))
        .copied()
        .collect();
    let old_lengths: Vec<_> = template
        .springs
        .iter()
        .filter(|s| is_old_neck_spring(s.a, s.b, s.kind))
        .map(|s| ((s.a, s.b), s.rest_length))
        .collect();
    let mut seen: HashSet<(VertexId, VertexId, SpringKind)> =
        kept.iter().map(|s| (s.a, s.b, s.kind)).collect();
    for mut s in springs(
        &new_mesh,
        std::slice::from_ref(&seam),
        std::slice::from_ref(&top_line),
    ) {
        if s.kind == SpringKind::AlongSeam {
            if let Some(&(_, len)) = old_lengths.iter().find(|(pair, _)| *pair == (s.a, s.b)) {
                s.rest_length = len;
            }
        }
        if seen.insert((s.a, s.b, s.kind)) {
            kept.push(s);
        }
    }

    let mut lines = template.lines.clone();
    lines[index] = top_line;
    let mut seams = template.seams.clone();
    seams.push(seam);
    let result = Template {
        category: template.category,
        polygons,
        mesh: new_mesh,
        lines,
        seams,
        springs: kept,
        body_map,
        offset: template.offset,
    };
    result.validate().map_err(|detail| {
        invalid(format!(
            "the {} template with a collar is invalid: {detail}",
            template.category
        ))
    })?;
    Ok(result)
}
