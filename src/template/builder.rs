//! Generating the 13 body feature lines and the nine templates from a [`Spec`].

use std::collections::{BTreeMap, HashMap, HashSet};

use serde::{Deserialize, Serialize};

use super::cut::{find_loop, winding_about, Placement};
use super::garment::{Seam, Template};
use super::landmarks::{Landmarks, PartLabels};
use super::quads::{edge_key, QuadMesh};
use super::seams::{bridge, plane_path, springs};
use super::spec::{SeamSpec, Spec, Surface, TemplateSpec, Waypoint};
use super::{cut, TemplateError};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::geometry::{vertex_normals, NormalWeighting};
use crate::mesh::topology::boundary_loops;
use crate::mesh::{build, BuildOptions, FaceId, Polygons, SurfacePoint, TriMesh, VertexId};
use crate::query::SurfaceQuery;

/// One of the 13 feature lines, as an edge loop of the body (or the skirt proxy).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BodyLine {
    /// What the line is.
    pub doc: String,
    /// The surface it lies on.
    pub surface: Surface,
    /// The loop: points on the surface (not offset), winding positively about the line's axis,
    /// with the surface's vertex ids.
    pub line: FeatureLine,
}

/// The 13 feature lines by name.
pub type BodyLines = BTreeMap<String, BodyLine>;

/// The generated library: the body lines and the nine templates.
#[derive(Clone, Debug)]
pub struct Library {
    /// The 13 feature lines on the body.
    pub body_lines: BodyLines,
    /// The templates, in spec order.
    pub templates: Vec<Template>,
    /// The landmarks used.
    pub landmarks: Landmarks,
    /// The body the templates were cut from (triangulated).
    pub body: TriMesh,
}

/// Everything shared by the templates of one build.
struct Inputs {
    body_quads: QuadMesh,
    body: TriMesh,
    normals: Vec<Vec3>,
    proxy: QuadMesh,
    landmarks: Landmarks,
    loops: BTreeMap<String, (Surface, Vec<u32>)>,
}

/// Builds the body lines and all templates of `spec`. Deterministic: the same spec and input files
/// give the same library, bit for bit.
///
/// # Errors
///
/// [`TemplateError::File`] when the body, parts or skirt proxy file cannot be read or parsed or
/// does not hold a valid mesh, [`TemplateError::NotQuads`] when the body or proxy has a face
/// that is not a quad, [`TemplateError::Undefined`] for a joint, part or line that the spec uses
/// but does not define, [`TemplateError::NoLoop`] when no edge loop is found for a line,
/// [`TemplateError::BadRegion`] when a template's cut region is not bounded by exactly its lines
/// or does not make a valid template, and [`TemplateError::Invalid`] for the other invalid inputs
/// (parts that do not touch, coinciding frame joints, an impossible seam path, ...).
pub fn build_library(spec: &Spec) -> Result<Library, TemplateError> {
    let raw = crate::io::read_mesh_file(&spec.body)?;
    let body = raw.to_mesh(&spec.body, BuildOptions::default())?.mesh;
    let body_quads = QuadMesh::new(raw.positions.clone(), &raw.faces, "body")?;
    let labels = PartLabels::from_file(&spec.parts, body.n_vertices())?;
    let landmarks = Landmarks::new(&body_quads, &labels, &spec.joints, &spec.left, &spec.up)?;
    let proxy_raw = crate::io::read_mesh_file(&spec.skirt_proxy)?;
    // Validate the proxy as a mesh too (manifold, oriented), then subdivide its quads.
    proxy_raw.to_mesh(&spec.skirt_proxy, BuildOptions::default())?;
    let mut proxy = QuadMesh::new(proxy_raw.positions.clone(), &proxy_raw.faces, "skirt proxy")?;
    for _ in 0..spec.proxy_subdivisions {
        proxy = proxy.subdivide();
    }
    let normals = vertex_normals(&body, NormalWeighting::Angle).into_inner();

    let mut loops = BTreeMap::new();
    let mut body_lines = BodyLines::new();
    for ls in &spec.lines {
        let from = landmarks.joint(&ls.from)?;
        let to = landmarks.joint(&ls.to)?;
        let placement = Placement {
            point: from + (to - from) * ls.at,
            axis: to - from,
        };
        let surface = match ls.surface {
            Surface::Body => &body_quads,
            Surface::SkirtProxy => &proxy,
        };
        let cycle = find_loop(surface, placement, &ls.name)?;
        let points = cycle
            .iter()
            .map(|&v| surface.positions[v as usize])
            .collect();
        let line = FeatureLine::new(ls.name.clone(), points, true)
            .and_then(|l| l.with_vertices(cycle.iter().map(|&v| VertexId(v)).collect()))
            .map_err(|e| TemplateError::Invalid(e.to_string()))?;
        body_lines.insert(
            ls.name.clone(),
            BodyLine {
                doc: ls.doc.clone(),
                surface: ls.surface,
                line,
            },
        );
        loops.insert(ls.name.clone(), (ls.surface, cycle));
    }
    let inputs = Inputs {
        body_quads,
        body,
        normals,
        proxy,
        landmarks,
        loops,
    };
    let query =
        SurfaceQuery::new(&inputs.body).map_err(|e| TemplateError::Invalid(e.to_string()))?;
    let templates = spec
        .templates
        .iter()
        .map(|ts| build_template(&inputs, &query, ts, spec.offset))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Library {
        body_lines,
        templates,
        landmarks: inputs.landmarks,
        body: inputs.body,
    })
}

/// Where a template vertex comes from.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Source {
    Body(u32),
    Proxy(u32),
}

/// Template vertices in order of addition, with the reverse map.
#[derive(Default)]
struct Vertices {
    sources: Vec<Source>,
    index: HashMap<Source, u32>,
}

impl Vertices {
    fn id(&mut self, s: Source) -> u32 {
        let next = self.sources.len() as u32;
        *self.index.entry(s).or_insert_with(|| {
            self.sources.push(s);
            next
        })
    }
    /// Adds the vertices of `region` (quads of `quads`) in source order, then its quads to
    /// `faces` in template ids.
    fn add_region(
        &mut self,
        quads: &QuadMesh,
        region: &[u32],
        source: fn(u32) -> Source,
        faces: &mut Vec<Vec<u32>>,
    ) {
        let mut used: Vec<Source> = region
            .iter()
            .flat_map(|&q| quads.quads[q as usize])
            .map(source)
            .collect();
        used.sort_unstable();
        for v in used {
            self.id(v);
        }
        for &q in region {
            let quad = quads.quads[q as usize];
            faces.push(quad.iter().map(|&v| self.id(source(v))).collect());
        }
    }
}

fn build_template(
    inputs: &Inputs,
    query: &SurfaceQuery,
    ts: &TemplateSpec,
    offset: f64,
) -> Result<Template, TemplateError> {
    let name = ts.category.name();
    let bad = |detail: String| TemplateError::BadRegion {
        template: name.to_string(),
        detail,
    };
    let loop_of = |line: &str, want: Surface| -> Result<&Vec<u32>, TemplateError> {
        match inputs.loops.get(line) {
            Some((s, c)) if *s == want => Ok(c),
            Some(_) => Err(bad(format!("line {line:?} is not on the {want:?} surface"))),
            None => Err(TemplateError::Undefined {
                kind: "line",
                name: line.to_string(),
            }),
        }
    };
    let mut verts = Vertices::default();
    let mut faces: Vec<Vec<u32>> = Vec::new();
    // Directed boundary edges of the body part, in body ids.
    let mut body_boundary: HashSet<(u32, u32)> = HashSet::new();

    if !ts.body_cuts.is_empty() {
        let mut cuts = HashSet::new();
        let mut cut_len = 0usize;
        for l in &ts.body_cuts {
            let c = loop_of(l, Surface::Body)?;
            cut_len += c.len();
            for k in 0..c.len() {
                cuts.insert(edge_key(c[k], c[(k + 1) % c.len()]));
            }
        }
        let seed_joint = ts
            .seed
            .as_deref()
            .ok_or_else(|| bad("a body part needs a seed joint".into()))?;
        let seed_point = inputs.landmarks.joint(seed_joint)?;
        let seed_vertex = nearest(&inputs.body_quads.positions, seed_point);
        let seed_quad = inputs
            .body_quads
            .quad_of_vertex(seed_vertex)
            .ok_or_else(|| bad("the seed vertex is in no quad".into()))?;
        let region = inputs.body_quads.region(seed_quad, &cuts);
        let boundary = inputs.body_quads.boundary_edges(&region);
        if boundary.len() != cut_len
            || boundary
                .iter()
                .any(|&(a, b)| !cuts.contains(&edge_key(a, b)))
        {
            return Err(bad(format!(
                "the body region from joint {seed_joint:?} has {} boundary edges, the cuts {:?} have {cut_len}: the cuts do not enclose it",
                boundary.len(),
                ts.body_cuts
            )));
        }
        body_boundary.extend(boundary);
        verts.add_region(&inputs.body_quads, &region, Source::Body, &mut faces);
    }
    // The skirt's bridge (waist loop, proxy top loop), joined once all vertices are known.
    let mut bridge_loops: Option<(Vec<u32>, Vec<u32>)> = None;

    if let Some(skirt) = &ts.skirt {
        let waist = loop_of(&skirt.waist, Surface::Body)?.clone();
        let hem = loop_of(&skirt.hem, Surface::SkirtProxy)?;
        let hem_cuts: HashSet<(u32, u32)> = (0..hem.len())
            .map(|k| edge_key(hem[k], hem[(k + 1) % hem.len()]))
            .collect();
        // The proxy's top: its boundary loop nearest the waist line.
        let waist_centre = centroid(
            waist
                .iter()
                .map(|&v| inputs.body_quads.positions[v as usize]),
        );
        let proxy_all: Vec<u32> = (0..inputs.proxy.quads.len() as u32).collect();
        let proxy_loops = directed_cycles(&inputs.proxy.boundary_edges(&proxy_all));
        let top = proxy_loops
            .iter()
            .min_by(|a, b| {
                let da = (centroid(a.iter().map(|&v| inputs.proxy.positions[v as usize]))
                    - waist_centre)
                    .norm();
                let db = (centroid(b.iter().map(|&v| inputs.proxy.positions[v as usize]))
                    - waist_centre)
                    .norm();
                da.total_cmp(&db)
            })
            .ok_or_else(|| bad("the skirt proxy has no boundary".into()))?
            .clone();
        let seed = inputs
            .proxy
            .quad_of_vertex(top[0])
            .ok_or_else(|| bad("the proxy's top loop is in no quad".into()))?;
        let region = inputs.proxy.region(seed, &hem_cuts);
        let boundary = inputs.proxy.boundary_edges(&region);
        if boundary.len() != top.len() + hem.len() {
            return Err(bad(format!(
                "the skirt region has {} boundary edges, expected {} (top) + {} (hem)",
                boundary.len(),
                top.len(),
                hem.len()
            )));
        }
        // The waist ring joins the template if the body part did not bring it.
        for &v in &waist {
            verts.id(Source::Body(v));
        }
        verts.add_region(&inputs.proxy, &region, Source::Proxy, &mut faces);
        // Bridge: the proxy top loop runs against its boundary direction; the waist runs the same
        // way around the body (and then along the body part's boundary, if there is one).
        let b: Vec<u32> = top
            .iter()
            .rev()
            .map(|&v| verts.id(Source::Proxy(v)))
            .collect();
        let up = inputs.landmarks.up;
        let (e1, e2) = cut::plane_basis(up);
        let b_points: Vec<Vec3> = top
            .iter()
            .rev()
            .map(|&v| inputs.proxy.positions[v as usize])
            .collect();
        let a_points: Vec<Vec3> = waist
            .iter()
            .map(|&v| inputs.body_quads.positions[v as usize])
            .collect();
        let mut a_body = waist.clone();
        if winding_about(&a_points, waist_centre, e1, e2)
            != winding_about(&b_points, waist_centre, e1, e2)
        {
            a_body.reverse();
        }
        if !body_boundary.is_empty() && !body_boundary.contains(&(a_body[0], a_body[1])) {
            return Err(bad(
                "the body part and the skirt proxy are oriented inconsistently".into(),
            ));
        }
        let a: Vec<u32> = a_body.iter().map(|&v| verts.id(Source::Body(v))).collect();
        bridge_loops = Some((a, b));
    }

    let positions = positions_of(inputs, &verts.sources, offset);
    if let Some((a, b)) = &bridge_loops {
        faces.extend(bridge(a, b, &positions).iter().map(|t| t.to_vec()));
    }
    let mut polygons = Polygons::with_capacity(faces.len(), 4 * faces.len());
    for f in &faces {
        polygons.push(f);
    }
    let mesh = build(positions, &polygons, BuildOptions::default())
        .map_err(|e| bad(format!("the cut surface is not a valid mesh: {e}")))?
        .mesh;

    // Feature lines: each named loop, in template ids, in boundary direction.
    let boundary = boundary_loops(&mesh.connectivity);
    let mut lines = Vec::new();
    for line in &ts.lines {
        let (surface, cycle) = inputs
            .loops
            .get(line)
            .ok_or_else(|| TemplateError::Undefined {
                kind: "line",
                name: line.clone(),
            })?;
        let ids: HashSet<VertexId> = cycle
            .iter()
            .filter_map(|&v| verts.index.get(&source(*surface, v)).map(|&i| VertexId(i)))
            .collect();
        let found = boundary
            .iter()
            .find(|l| l.len() == cycle.len() && l.iter().all(|v| ids.contains(v)))
            .ok_or_else(|| {
                bad(format!(
                    "line {line:?} is not a boundary loop of the template"
                ))
            })?;
        let points = found.iter().map(|&v| mesh.position(v)).collect();
        lines.push(
            FeatureLine::new(line.clone(), points, true)
                .and_then(|l| l.with_vertices(found.clone()))
                .map_err(|e| TemplateError::Invalid(e.to_string()))?,
        );
    }
    if boundary.len() != lines.len() {
        return Err(bad(format!(
            "{} boundary loops, but the spec names {} lines {:?}",
            boundary.len(),
            lines.len(),
            ts.lines
        )));
    }

    let body_map = body_map(inputs, query, &verts.sources, &mesh)?;
    let seams = ts
        .seams
        .iter()
        .map(|s| build_seam(inputs, &verts, &mesh, &lines, s))
        .collect::<Result<Vec<_>, _>>()?;
    let springs = springs(&mesh, &seams, &lines);
    let template = Template {
        category: ts.category,
        polygons,
        mesh,
        lines,
        seams,
        springs,
        body_map,
        offset,
    };
    template.validate().map_err(bad)?;
    Ok(template)
}

fn source(surface: Surface, v: u32) -> Source {
    match surface {
        Surface::Body => Source::Body(v),
        Surface::SkirtProxy => Source::Proxy(v),
    }
}

fn positions_of(inputs: &Inputs, sources: &[Source], offset: f64) -> Vec<Vec3> {
    sources
        .iter()
        .map(|s| match *s {
            Source::Body(v) => {
                inputs.body_quads.positions[v as usize] + inputs.normals[v as usize] * offset
            }
            Source::Proxy(v) => inputs.proxy.positions[v as usize],
        })
        .collect()
}

/// Body vertices map to themselves (a face around them, one-hot weights); proxy vertices to their
/// closest body point.
fn body_map(
    inputs: &Inputs,
    query: &SurfaceQuery,
    sources: &[Source],
    mesh: &TriMesh,
) -> Result<Vec<SurfacePoint>, TemplateError> {
    let c = &inputs.body.connectivity;
    sources
        .iter()
        .enumerate()
        .map(|(i, s)| match *s {
            Source::Body(v) => {
                let v = VertexId(v);
                let face: FaceId = c.vertex_faces(v).min().ok_or_else(|| {
                    TemplateError::Invalid(format!("body vertex {v} has no face"))
                })?;
                let mut bary = [0.0; 3];
                let k = c
                    .face_vertices(face)
                    .iter()
                    .position(|&w| w == v)
                    .ok_or_else(|| {
                        TemplateError::Invalid("face around a vertex lacks it".into())
                    })?;
                bary[k] = 1.0;
                Ok(SurfacePoint { face, bary })
            }
            Source::Proxy(_) => query
                .closest_point(mesh.position(VertexId(i as u32)))
                .map(|c| c.point)
                .map_err(|e| TemplateError::Invalid(e.to_string())),
        })
        .collect()
}

fn build_seam(
    inputs: &Inputs,
    verts: &Vertices,
    mesh: &TriMesh,
    lines: &[FeatureLine],
    spec: &SeamSpec,
) -> Result<Seam, TemplateError> {
    // The template vertex ids of a line: a template line, or a body line the template holds.
    let line_ids = |name: &str| -> Result<Vec<VertexId>, TemplateError> {
        if let Some(l) = lines.iter().find(|l| l.name == name) {
            return Ok(l.vertices.clone().unwrap_or_default());
        }
        let (surface, cycle) = inputs
            .loops
            .get(name)
            .ok_or_else(|| TemplateError::Undefined {
                kind: "line",
                name: name.to_string(),
            })?;
        cycle
            .iter()
            .map(|&v| {
                verts
                    .index
                    .get(&source(*surface, v))
                    .map(|&i| VertexId(i))
                    .ok_or_else(|| {
                        TemplateError::Invalid(format!(
                            "seam {:?}: line {name:?} is not on the template",
                            spec.name
                        ))
                    })
            })
            .collect()
    };
    if let Some(along) = &spec.along {
        return Ok(Seam {
            name: spec.name.clone(),
            vertices: line_ids(along)?,
            closed: true,
        });
    }
    let lm = &inputs.landmarks;
    let mut points = Vec::new();
    for w in &spec.through {
        let v = match w {
            Waypoint::Extreme { line, direction } => {
                let d = lm.direction(*direction);
                line_ids(line)?
                    .into_iter()
                    .max_by(|&a, &b| {
                        d.dot(&mesh.position(a))
                            .total_cmp(&d.dot(&mesh.position(b)))
                    })
                    .ok_or_else(|| TemplateError::Invalid(format!("line {line:?} is empty")))?
            }
            Waypoint::Crotch { joint } => {
                let c = lm.joint(joint)?;
                let band = 0.05 * mesh_scale(mesh);
                mesh.connectivity
                    .vertices()
                    .filter(|&v| lm.left.dot(&(mesh.position(v) - c)).abs() < band)
                    .min_by(|&a, &b| {
                        lm.up
                            .dot(&mesh.position(a))
                            .total_cmp(&lm.up.dot(&mesh.position(b)))
                    })
                    .ok_or_else(|| {
                        TemplateError::Invalid(format!(
                            "seam {:?}: no template vertex between the legs",
                            spec.name
                        ))
                    })?
            }
        };
        points.push(v);
    }
    if points.len() < 2 {
        return Err(TemplateError::Invalid(format!(
            "seam {:?} needs at least two waypoints",
            spec.name
        )));
    }
    let mut path = vec![points[0]];
    for pair in points.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let t = (mesh.position(b) - mesh.position(a))
            .try_normalize(1e-12)
            .unwrap_or(lm.up);
        let normal = (lm.forward - t * t.dot(&lm.forward))
            .try_normalize(1e-9)
            .unwrap_or(lm.left);
        let seg = plane_path(mesh, a, b, normal)?;
        path.extend_from_slice(&seg[1..]);
    }
    Ok(Seam {
        name: spec.name.clone(),
        vertices: path,
        closed: false,
    })
}

/// The bounding-box diagonal of a mesh.
fn mesh_scale(mesh: &TriMesh) -> f64 {
    crate::mesh::geometry::bounding_box(mesh).diagonal()
}

fn nearest(points: &[Vec3], p: Vec3) -> u32 {
    (0..points.len())
        .min_by(|&a, &b| (points[a] - p).norm().total_cmp(&(points[b] - p).norm()))
        .unwrap_or(0) as u32
}

fn centroid(points: impl Iterator<Item = Vec3>) -> Vec3 {
    let (sum, n) = points.fold((Vec3::zeros(), 0usize), |(s, n), p| (s + p, n + 1));
    sum / n.max(1) as f64
}

/// Chains directed edges into cycles (each vertex with one outgoing edge), each starting at its
/// smallest vertex, ordered by that vertex.
fn directed_cycles(edges: &[(u32, u32)]) -> Vec<Vec<u32>> {
    let next: BTreeMap<u32, u32> = edges.iter().copied().collect();
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for &start in next.keys() {
        if seen.contains(&start) {
            continue;
        }
        let mut cycle = vec![start];
        seen.insert(start);
        let mut v = next[&start];
        while v != start && seen.insert(v) {
            cycle.push(v);
            match next.get(&v) {
                Some(&w) => v = w,
                None => break,
            }
        }
        out.push(cycle);
    }
    out
}

impl Library {
    /// Writes every template (`<category>.obj` + `.json`) and `body_lines.json` (the 13 lines, in
    /// name order, with their documentation and surface vertex ids) into `dir`, all of them or none.
    ///
    /// # Errors
    ///
    /// [`TemplateError::File`] when `dir` cannot be created or a file cannot be written.
    pub fn save(&self, dir: &std::path::Path) -> Result<(), TemplateError> {
        let mut tx = crate::io::atomic::Transaction::new();
        for t in &self.templates {
            t.stage(&mut tx, dir)?;
        }
        super::garment::stage_json(&mut tx, &dir.join("body_lines.json"), &self.body_lines)?;
        Ok(tx.commit()?)
    }
}

/// Reads the body lines written by [`Library::save`].
///
/// # Errors
///
/// [`TemplateError::File`] when `body_lines.json` cannot be read or parsed.
pub fn load_body_lines(dir: &std::path::Path) -> Result<BodyLines, TemplateError> {
    let path = dir.join("body_lines.json");
    let text = std::fs::read_to_string(&path).map_err(|e| crate::io::FileError::io(&path, e))?;
    Ok(serde_json::from_str(&text)
        .map_err(|e| crate::io::FileError::parse(&path, e.line(), e.to_string()))?)
}
