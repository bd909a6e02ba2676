//! The cloth: its elements, its factored system and its state, stepped by implicit Euler solved
//! with projective dynamics (one local/global minimization per substep).
//!
//! One substep of length `h` from positions `x_n` and velocities `v_n` minimizes
//!
//! ```text
//! E(x) = 1/(2 h²) |x - s|²_M + sum_c w_c/2 |S_c x - P_c(S_c x)|² + damping/(2h) sum_t w_t |F_t(x - x_n)|²
//!        + sum_contacts k/2 max(0, clearance - n·(x - c))²,      s = x_n + h v_n + h² g
//! ```
//!
//! over the free vertices (pinned vertices sit at their targets). The local step projects every
//! element (strain limits, bending, springs, contact half-spaces); the global step solves the
//! constant matrix `M/h² + sum_c w_c S_c^T S_c (+ contacts)` for the three coordinates at once.
//! Each iteration lowers `E` (the projections are exact, the global step minimizes the quadratic
//! exactly); Anderson acceleration (Peng et al. 2018) extrapolates and keeps an extrapolation only
//! when `E` does not rise.

use std::time::Instant;

use rayon::prelude::*;

use super::body::CollisionBody;
use super::elements::{interior_hinges, project_strain, Hinge, Link, Strain};
use super::self_contact::SelfContact;
use super::system::{Slot, System, Terms};
use super::{SimError, SimOptions};
use crate::arap::Anderson;
use crate::linalg::symmetric_lower_mul_points;
use crate::math::{first_non_finite, Vec3};
use crate::mesh::{FaceId, SurfacePoint, TriMesh, VertexId};
use crate::query::{Signed, SurfaceQuery};
use crate::template::Spring;

/// What a cloth is made of, positions in body units.
#[derive(Clone, Copy, Debug)]
pub struct ClothSpec<'a> {
    /// Rest positions (the garment as cut).
    pub rest: &'a [Vec3],
    /// Triangles (indices into `rest`, counter-clockwise seen from outside).
    pub triangles: &'a [[u32; 3]],
    /// Springs with their rest lengths (body units).
    pub springs: &'a [Spring],
    /// Pinned vertices: they follow the targets given per frame.
    pub pinned: &'a [VertexId],
}

impl<'a> ClothSpec<'a> {
    /// The spec of a garment mesh with `springs` and `pinned`.
    pub fn of(
        mesh: &'a TriMesh,
        triangles: &'a [[u32; 3]],
        springs: &'a [Spring],
        pinned: &'a [VertexId],
    ) -> Self {
        Self {
            rest: mesh.positions.as_slice(),
            triangles,
            springs,
            pinned,
        }
    }
}

/// Elements per task of the local step's parallel passes.
const ELEMENT_CHUNK: usize = 1024;

/// Vertices nearer the body than this many clearances plus [`TRACK_EXTRA`] keep a tracked body
/// point for the tunnelling check.
const TRACK_CLEARANCES: f64 = 3.0;
/// See [`TRACK_CLEARANCES`], metres.
const TRACK_EXTRA: f64 = 0.01;

/// Times a vertex pushed out of the body and still inside it is pushed again, at most.
const PUSH_PASSES: usize = 3;

/// A contact half-space of one substep: keep `n · (x - c) >= clearance`.
#[derive(Clone, Copy, Debug)]
struct Plane {
    c: Vec3,
    n: Vec3,
}

/// Where a vertex was on the body at the end of the last substep.
#[derive(Clone, Copy, Debug)]
struct Track {
    point: SurfacePoint,
    /// Its signed distance then (metres).
    distance: f64,
}

/// The posed collision body of a substep, the one before it, and its query.
struct BodyState {
    mesh: TriMesh,
    prev: TriMesh,
    query: SurfaceQuery,
    /// Faces of the collision body it was made for.
    faces: usize,
}

/// What one frame's substeps did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Local/global iterations over the frame's substeps.
    pub iterations: usize,
    /// The last substep's energy at its solution, J.
    pub energy: f64,
    /// Whether any substep's energy rose within its iterations (never, by construction; checked).
    pub energy_rose: bool,
    /// Largest edge length over rest length at the frame's end, over the edges with a free end
    /// (an edge between two pinned vertices follows the pins' driver).
    pub worst_stretch: f64,
    /// Garment vertices inside the body at the frame's end.
    pub inside: usize,
    /// Deepest of them, metres (0 when none).
    pub max_depth: f64,
    /// Free vertices the solve left inside the body in any substep, put back on the clearance
    /// surface (the contact constraints are penalties: this counts what they let through).
    pub pushed: usize,
    /// The deepest of those before the push, metres.
    pub pushed_depth: f64,
    /// Vertices in contact with the body at the frame's last substep.
    pub contacts: usize,
    /// Pairs of garment vertices pushed apart by the self-collision pass.
    pub self_contacts: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// A garment being simulated.
pub struct Cloth {
    opt: SimOptions,
    /// Substep length, seconds.
    h: f64,
    slot: Vec<Slot>,
    free: Vec<u32>,
    pinned: Vec<u32>,
    /// kg per vertex.
    mass: Vec<f64>,
    strains: Vec<Strain>,
    hinges: Vec<Hinge>,
    links: Vec<Link>,
    /// Unique edges and their rest lengths (metres), for the stretch figure.
    edges: Vec<(u32, u32, f64)>,
    system: System,
    self_contact: Option<SelfContact>,
    // Projections of the last local step.
    t_strain: Vec<[Vec3; 2]>,
    f_prev: Vec<[Vec3; 2]>,
    p_hinge: Vec<Vec3>,
    p_link: Vec<Vec3>,
    planes: Vec<Option<Plane>>,
    p_contact: Vec<Vec3>,
    /// Contact weight per vertex (0: none).
    w_contact: Vec<f64>,
    // State, metres and m/s.
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    track: Vec<Option<Track>>,
    /// Free vertices the last substep left inside the body (pushed out), and the deepest (m).
    pushed: (usize, f64),
    /// The collision body of the last substep, kept for the next one's refit.
    body: Option<BodyState>,
    /// Per vertex, where it was and how far from the body (unsigned, m) at its last body query,
    /// and the body's accumulated travel then: `dist - |x - pos| - (travel - then)` bounds its
    /// distance now from below, so far vertices are not queried.
    q_pos: Vec<Vec3>,
    q_dist: Vec<f64>,
    q_travel: Vec<f64>,
    /// The body's accumulated largest vertex displacement over the substeps, m.
    body_travel: f64,
    // Scratch.
    b: Vec<Vec3>,
    s: Vec<Vec3>,
    x_n: Vec<Vec3>,
}

impl Cloth {
    /// Sets up the cloth of `spec` stepped `frame_time / options.substeps` seconds at a time, at
    /// rest in its rest shape: elements, masses (a third of each triangle's area times the density
    /// per corner), and the factored global matrix.
    ///
    /// # Errors
    /// [`SimError::InvalidOption`] for options out of range or a non-positive frame time,
    /// [`SimError::VertexOutOfRange`] for a pinned vertex or spring end beyond the mesh,
    /// [`SimError::DegenerateTriangle`] for a rest triangle without area, [`SimError::NotFinite`]
    /// for a non-finite rest position, [`SimError::Factor`] when the matrix cannot be factored
    /// (every vertex pinned).
    pub fn new(
        spec: ClothSpec<'_>,
        frame_time: f64,
        options: &SimOptions,
    ) -> Result<Self, SimError> {
        options.check()?;
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(SimError::InvalidOption(format!(
                "the frame time must be finite and > 0 s, got {frame_time}"
            )));
        }
        let mpu = options.metres_per_unit;
        let n = spec.rest.len();
        if let Some((index, _)) = first_non_finite(spec.rest) {
            return Err(SimError::NotFinite {
                what: "rest positions",
                index,
            });
        }
        let rest: Vec<Vec3> = spec.rest.iter().map(|p| p * mpu).collect();
        let check = |what: &'static str, index: usize| {
            if index < n {
                Ok(())
            } else {
                Err(SimError::VertexOutOfRange {
                    what,
                    index,
                    n_vertices: n,
                })
            }
        };
        for t in spec.triangles {
            for &v in t {
                check("triangle corner", v as usize)?;
            }
        }
        let mut slot = vec![Slot::Free(0); n];
        let mut pinned = Vec::with_capacity(spec.pinned.len());
        for &p in spec.pinned {
            check("pinned vertex", p.idx())?;
            pinned.push(p.0);
        }
        pinned.sort_unstable();
        pinned.dedup();
        for (j, &p) in pinned.iter().enumerate() {
            slot[p as usize] = Slot::Pinned(j as u32);
        }
        let mut free = Vec::with_capacity(n);
        for (i, s) in slot.iter_mut().enumerate() {
            if let Slot::Free(_) = s {
                *s = Slot::Free(free.len() as u32);
                free.push(i as u32);
            }
        }
        if free.is_empty() {
            return Err(SimError::InvalidOption(
                "every garment vertex is pinned: nothing to simulate".into(),
            ));
        }
        let m = &options.material;
        let h = frame_time / options.substeps as f64;
        let mut mass = vec![0.0; n];
        let mut strains = Vec::with_capacity(spec.triangles.len());
        for (t, tri) in spec.triangles.iter().enumerate() {
            let p = tri.map(|v| rest[v as usize]);
            let e =
                Strain::new(*tri, p, m.stretch_stiffness).ok_or(SimError::DegenerateTriangle(t))?;
            let area = e.weight / m.stretch_stiffness;
            for &v in tri {
                mass[v as usize] += m.density * area / 3.0;
            }
            strains.push(e);
        }
        // A vertex on no triangle still has inertia (a tiny mass), so the matrix stays definite.
        let min_mass = mass
            .iter()
            .copied()
            .filter(|&x| x > 0.0)
            .fold(f64::INFINITY, f64::min);
        let min_mass = if min_mass.is_finite() { min_mass } else { 1e-6 };
        for w in &mut mass {
            if *w <= 0.0 {
                *w = min_mass;
            }
        }
        let hinges: Vec<Hinge> = if m.bending_stiffness > 0.0 {
            interior_hinges(spec.triangles)
                .into_iter()
                .filter_map(|v| Hinge::new(v, &rest, m.bending_stiffness))
                .collect()
        } else {
            Vec::new()
        };
        let mut links = Vec::new();
        if m.spring_stiffness > 0.0 {
            for s in spec.springs {
                check("spring end", s.a.idx())?;
                check("spring end", s.b.idx())?;
                if s.a == s.b || !(s.rest_length.is_finite() && s.rest_length >= 0.0) {
                    continue;
                }
                links.push(Link {
                    a: s.a.0,
                    b: s.b.0,
                    rest: s.rest_length * mpu,
                    weight: m.spring_stiffness,
                });
            }
        }
        let mut edges: Vec<(u32, u32, f64)> = spec
            .triangles
            .iter()
            .flat_map(|t| (0..3).map(move |c| (t[c].min(t[(c + 1) % 3]), t[c].max(t[(c + 1) % 3]))))
            .map(|(a, b)| (a, b, 0.0))
            .collect();
        edges.sort_by_key(|&(a, b, _)| (a, b));
        edges.dedup_by_key(|e| (e.0, e.1));
        // An edge between two pinned vertices follows the pins' driver: not the cloth's stretch.
        edges.retain(|&(a, b, _)| {
            matches!(slot[a as usize], Slot::Free(_)) || matches!(slot[b as usize], Slot::Free(_))
        });
        for e in &mut edges {
            e.2 = (rest[e.0 as usize] - rest[e.1 as usize]).norm();
        }
        // Pinned vertices are not unknowns: no inertia row.
        let inertia_all: Vec<f64> = mass
            .iter()
            .zip(&slot)
            .map(|(m, s)| {
                if let Slot::Free(_) = s {
                    m / (h * h)
                } else {
                    0.0
                }
            })
            .collect();
        let system = System::new(
            &slot,
            free.len(),
            &Terms {
                inertia: &inertia_all,
                strains: &strains,
                strain_scale: 1.0 + m.damping / h,
                hinges: &hinges,
                links: &links,
            },
        )?;
        let self_contact =
            (options.thickness > 0.0).then(|| SelfContact::new(&rest, options.thickness));
        Ok(Self {
            h,
            t_strain: vec![[Vec3::zeros(); 2]; strains.len()],
            f_prev: vec![[Vec3::zeros(); 2]; strains.len()],
            p_hinge: vec![Vec3::zeros(); hinges.len()],
            p_link: vec![Vec3::zeros(); links.len()],
            planes: vec![None; n],
            p_contact: vec![Vec3::zeros(); n],
            w_contact: vec![0.0; n],
            x: rest.clone(),
            v: vec![Vec3::zeros(); n],
            track: vec![None; n],
            pushed: (0, 0.0),
            body: None,
            q_pos: vec![Vec3::zeros(); n],
            q_dist: vec![0.0; n],
            q_travel: vec![0.0; n],
            body_travel: 0.0,
            b: vec![Vec3::zeros(); n],
            s: rest,
            x_n: vec![Vec3::zeros(); n],
            slot,
            free,
            pinned,
            mass,
            strains,
            hinges,
            links,
            edges,
            system,
            self_contact,
            opt: options.clone(),
        })
    }

    /// Vertices.
    pub fn n_vertices(&self) -> usize {
        self.x.len()
    }

    /// The pinned vertices, in the order [`Cloth::step_frame`] takes their targets (increasing
    /// vertex id).
    pub fn pinned(&self) -> impl ExactSizeIterator<Item = VertexId> + '_ {
        self.pinned.iter().map(|&v| VertexId(v))
    }

    /// The substep length, seconds.
    pub fn substep(&self) -> f64 {
        self.h
    }

    /// Total mass, kg.
    pub fn mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Refactorizations of the global matrix since it was set up (a contact released).
    pub fn refactorizations(&self) -> usize {
        self.system.refactors
    }

    /// The current positions, body units.
    pub fn positions(&self) -> Vec<Vec3> {
        let k = 1.0 / self.opt.metres_per_unit;
        self.x.iter().map(|p| p * k).collect()
    }

    /// The current velocities, body units per second.
    pub fn velocities(&self) -> Vec<Vec3> {
        let k = 1.0 / self.opt.metres_per_unit;
        self.v.iter().map(|p| p * k).collect()
    }

    /// Sets every velocity to zero (after a settling pass).
    pub fn stop(&mut self) {
        self.v.iter_mut().for_each(|v| *v = Vec3::zeros());
    }

    /// Sets positions (body units) and zero velocities.
    ///
    /// # Errors
    /// [`SimError::LengthMismatch`] for a wrong count, [`SimError::NotFinite`] for a bad position.
    pub fn set_positions(&mut self, positions: &[Vec3]) -> Result<(), SimError> {
        check_points("cloth positions", positions, self.x.len())?;
        let mpu = self.opt.metres_per_unit;
        for (x, p) in self.x.iter_mut().zip(positions) {
            *x = p * mpu;
        }
        self.v.iter_mut().for_each(|v| *v = Vec3::zeros());
        self.track.iter_mut().for_each(|t| *t = None);
        Ok(())
    }

    /// Pushes every vertex closer than the clearance to `body` (posed body positions, body
    /// units) out to it, along the closest point's normal; returns how many moved. For a start
    /// from a garment that skinning left inside the body.
    ///
    /// # Errors
    /// [`SimError::LengthMismatch`] or [`SimError::Body`] for a body that does not fit
    /// `collision`, [`SimError::Query`] when a query fails.
    pub fn push_out(
        &mut self,
        collision: &CollisionBody,
        body: &[Vec3],
    ) -> Result<usize, SimError> {
        let (_, query) = self.body_query(collision, body)?;
        let signed = query.signed_distances(&self.x)?;
        let mut moved = 0;
        for (i, sd) in signed.iter().enumerate() {
            if matches!(self.slot[i], Slot::Free(_)) && sd.signed_distance < self.opt.clearance {
                self.x[i] = self.on_clearance(sd);
                moved += 1;
            }
        }
        Ok(moved)
    }

    /// The collision body at `pose` (body units), in metres, and its query.
    fn body_query(
        &self,
        collision: &CollisionBody,
        pose: &[Vec3],
    ) -> Result<(TriMesh, SurfaceQuery), SimError> {
        let mpu = self.opt.metres_per_unit;
        collision.posed(collision.check(pose)?.iter().map(|p| p * mpu).collect())
    }

    /// The collision body at substep `k` of the frame from `from` to `to` (all body vertices, body
    /// units), with the body of the substep before: the last substep's body, refitted to the new
    /// pose (one tree built per cloth, not per substep), or built when there is none yet.
    fn moved_body(
        &mut self,
        collision: &CollisionBody,
        from: &[Vec3],
        to: &[Vec3],
        k: usize,
    ) -> Result<BodyState, SimError> {
        let substeps = self.opt.substeps as f64;
        let mpu = self.opt.metres_per_unit;
        let (a, b) = (collision.check(from)?, collision.check(to)?);
        let at = |alpha: f64| -> Vec<Vec3> {
            a.iter()
                .zip(b)
                .map(|(p, q)| (p + (q - p) * alpha) * mpu)
                .collect()
        };
        let positions = at((k + 1) as f64 / substeps);
        match self.body.take() {
            Some(mut state) if state.faces == collision.n_faces() => {
                std::mem::swap(&mut state.prev, &mut state.mesh);
                let moved = positions
                    .iter()
                    .zip(state.prev.positions.as_slice())
                    .map(|(p, q)| (p - q).norm())
                    .fold(0.0, f64::max);
                self.body_travel += moved;
                state.mesh.positions = crate::mesh::VertexData::new(positions);
                state.query.refit(&state.mesh)?;
                Ok(state)
            }
            _ => {
                // A new body: every vertex is queried afresh.
                self.q_dist.iter_mut().for_each(|d| *d = 0.0);
                let (mesh, query) = collision.posed(positions)?;
                let (prev, _) = collision.posed(at(k as f64 / substeps))?;
                Ok(BodyState {
                    mesh,
                    prev,
                    query,
                    faces: collision.n_faces(),
                })
            }
        }
    }

    /// Steps one frame: `substeps` implicit Euler steps with the pinned vertices moving linearly
    /// from where they are to `pins_to` (in [`Cloth::pinned`] order, body units) and the body from
    /// `body_from` to `body_to` (all its vertices, body units; `collision` gives its triangles).
    ///
    /// # Errors
    /// [`SimError::LengthMismatch`] / [`SimError::NotFinite`] for pins or bodies that do not fit,
    /// [`SimError::Query`] / [`SimError::Body`] for a body that cannot be queried,
    /// [`SimError::Factor`] when a refactorization fails, [`SimError::NotFinite`] ("cloth
    /// positions") if the solve produced a non-finite position.
    pub fn step_frame(
        &mut self,
        collision: Option<(&CollisionBody, &[Vec3], &[Vec3])>,
        pins_to: &[Vec3],
    ) -> Result<FrameStats, SimError> {
        let clock = Instant::now();
        check_points("pin targets", pins_to, self.pinned.len())?;
        let mpu = self.opt.metres_per_unit;
        let pins_from: Vec<Vec3> = self.pinned.iter().map(|&p| self.x[p as usize]).collect();
        let pins_to: Vec<Vec3> = pins_to.iter().map(|p| p * mpu).collect();
        let substeps = self.opt.substeps;
        let mut stats = FrameStats::default();
        for k in 0..substeps {
            let alpha = (k + 1) as f64 / substeps as f64;
            for (j, &p) in self.pinned.iter().enumerate() {
                self.x[p as usize] = pins_from[j] + (pins_to[j] - pins_from[j]) * alpha;
            }
            let mut body = match collision {
                Some((c, from, to)) => Some(self.moved_body(c, from, to, k)?),
                None => {
                    self.body = None;
                    None
                }
            };
            let pair = body.as_ref().map(|b| (&b.mesh, &b.query));
            let (iterations, energy, rose) = self.advance(pair)?;
            stats.iterations += iterations;
            stats.energy = energy;
            stats.energy_rose |= rose;
            stats.contacts = self.planes.iter().filter(|p| p.is_some()).count();
            if let Some(sc) = &mut self.self_contact {
                stats.self_contacts += sc.separate(&mut self.x, &mut self.v, &self.slot, self.h);
            }
            if let Some(b) = body.take() {
                let (inside, depth) = self.finish_contacts(&b.query, &b.prev, &b.mesh)?;
                stats.inside = inside;
                stats.max_depth = depth;
                stats.pushed += self.pushed.0;
                stats.pushed_depth = stats.pushed_depth.max(self.pushed.1);
                self.body = Some(b);
            }
            if let Some((index, _)) = first_non_finite(&self.x) {
                return Err(SimError::NotFinite {
                    what: "cloth positions",
                    index,
                });
            }
        }
        stats.worst_stretch = self.worst_stretch();
        stats.seconds = clock.elapsed().as_secs_f64();
        Ok(stats)
    }

    /// Largest edge length over rest length, over the edges with a free end.
    pub fn worst_stretch(&self) -> f64 {
        self.edges
            .iter()
            .filter(|e| e.2 > 0.0)
            .map(|&(a, b, r)| (self.x[a as usize] - self.x[b as usize]).norm() / r)
            .fold(0.0, f64::max)
    }

    /// One substep: prediction, contacts, local/global iterations, velocities. Returns the
    /// iterations, the final energy and whether the energy ever rose.
    fn advance(
        &mut self,
        body: Option<(&TriMesh, &SurfaceQuery)>,
    ) -> Result<(usize, f64, bool), SimError> {
        let h = self.h;
        let g = self.opt.gravity;
        self.x_n.copy_from_slice(&self.x);
        // x holds the pins at their new targets; x_n their old ones are irrelevant (pins are not
        // unknowns); predict the free vertices.
        for &i in &self.free {
            let i = i as usize;
            self.s[i] = self.x[i] + self.v[i] * h + g * (h * h);
        }
        for &p in &self.pinned {
            self.s[p as usize] = self.x[p as usize];
        }
        // Strain rates are damped against the step's start.
        for (e, f) in self.strains.iter().zip(self.f_prev.iter_mut()) {
            *f = e.gradient(&self.x_n);
        }
        // Initial guess: the prediction.
        for &i in &self.free {
            self.x[i as usize] = self.s[i as usize];
        }
        self.find_contacts(body)?;
        let nu = self.free.len();
        let mut xf: Vec<Vec3> = self.free.iter().map(|&i| self.x[i as usize]).collect();
        let mut gf = vec![Vec3::zeros(); nu];
        let mut anderson = self.opt.anderson_window.map(|m| Anderson::new(m, nu));
        let mut spill = Vec::new();
        let mut e = self.local();
        let e_start = e;
        let mut rose = false;
        let mut iterations = 0;
        while iterations < self.opt.max_iterations {
            iterations += 1;
            self.global(&mut gf);
            let e_new = match anderson.as_mut() {
                Some(aa) => {
                    let lower = &self.system.lower;
                    aa.step(&mut xf, &gf, |v, av| {
                        symmetric_lower_mul_points(lower, v, av, &mut spill)
                    });
                    self.scatter(&xf);
                    let mut e_try = self.local();
                    let accepted = e_try <= e;
                    aa.outcome(accepted);
                    if !accepted {
                        xf.copy_from_slice(&gf);
                        self.scatter(&xf);
                        e_try = self.local();
                    }
                    e_try
                }
                None => {
                    xf.copy_from_slice(&gf);
                    self.scatter(&xf);
                    self.local()
                }
            };
            // Round-off allowance: a plain local/global step cannot raise the energy.
            if e_new - e > 1e-12 * e.abs().max(e_start.abs()) + 1e-18 {
                rose = true;
            }
            let decrease = e - e_new;
            e = e_new;
            if self.opt.tolerance > 0.0 && decrease <= self.opt.tolerance * e.abs() {
                break;
            }
        }
        // Velocities.
        let inv_h = 1.0 / h;
        for i in 0..self.x.len() {
            self.v[i] = (self.x[i] - self.x_n[i]) * inv_h;
        }
        Ok((iterations, e, rose))
    }

    /// The point at the clearance outside the body above `sd`'s closest point.
    fn on_clearance(&self, sd: &Signed) -> Vec3 {
        sd.closest.position + sd.normal * self.opt.clearance
    }

    /// Moves vertex `i` to `p` after a substep, its velocity changed by the move over the substep.
    fn push_to(&mut self, i: usize, p: Vec3) {
        self.v[i] += (p - self.x[i]) / self.h;
        self.x[i] = p;
    }

    /// Writes the free unknowns `xf` into the positions.
    fn scatter(&mut self, xf: &[Vec3]) {
        for (&i, p) in self.free.iter().zip(xf) {
            self.x[i as usize] = *p;
        }
    }

    /// The local step at the current positions: every projection, and the step's energy.
    fn local(&mut self) -> f64 {
        let x = &self.x;
        let h = self.h;
        let m = &self.opt.material;
        let mut e = 0.0;
        for &i in &self.free {
            let i = i as usize;
            e += 0.5 * self.mass[i] / (h * h) * (x[i] - self.s[i]).norm_squared();
        }
        let damp = m.damping / h;
        let (lo, hi) = (m.min_strain, m.max_strain);
        // Elements in fixed chunks on the thread pool; the chunks' energies are added in chunk
        // order, so the sum does not depend on the scheduling.
        let strain_energy: Vec<f64> = self
            .strains
            .par_chunks(ELEMENT_CHUNK)
            .zip(self.t_strain.par_chunks_mut(ELEMENT_CHUNK))
            .zip(self.f_prev.par_chunks(ELEMENT_CHUNK))
            .map(|((els, ts), fps)| {
                let mut e = 0.0;
                for ((el, t), fp) in els.iter().zip(ts).zip(fps) {
                    let f = el.gradient(x);
                    let (proj, d2) = project_strain(f, lo, hi);
                    *t = proj;
                    e += 0.5 * el.weight * d2;
                    if damp > 0.0 {
                        e += 0.5
                            * damp
                            * el.weight
                            * ((f[0] - fp[0]).norm_squared() + (f[1] - fp[1]).norm_squared());
                    }
                }
                e
            })
            .collect();
        e += strain_energy.iter().sum::<f64>();
        let bending_energy: Vec<f64> = self
            .hinges
            .par_chunks(ELEMENT_CHUNK)
            .zip(self.p_hinge.par_chunks_mut(ELEMENT_CHUNK))
            .map(|(hs, ps)| {
                let mut e = 0.0;
                for (hg, p) in hs.iter().zip(ps) {
                    let (proj, d2) = hg.project(hg.apply(x));
                    *p = proj;
                    e += 0.5 * hg.weight * d2;
                }
                e
            })
            .collect();
        e += bending_energy.iter().sum::<f64>();
        for (l, p) in self.links.iter().zip(self.p_link.iter_mut()) {
            let (proj, d2) = l.project(x[l.a as usize] - x[l.b as usize]);
            *p = proj;
            e += 0.5 * l.weight * d2;
        }
        let clearance = self.opt.clearance;
        for (i, plane) in self.planes.iter().enumerate() {
            let Some(pl) = plane else { continue };
            let gap = clearance - pl.n.dot(&(x[i] - pl.c));
            if gap > 0.0 {
                self.p_contact[i] = x[i] + pl.n * gap;
                e += 0.5 * self.w_contact[i] * gap * gap;
            } else {
                self.p_contact[i] = x[i];
            }
        }
        e
    }

    /// The global step: solves for the free unknowns given the projections (into `out`).
    fn global(&mut self, out: &mut [Vec3]) {
        let h2 = self.h * self.h;
        let damp = self.opt.material.damping / self.h;
        let b = &mut self.b;
        b.iter_mut().for_each(|v| *v = Vec3::zeros());
        for (el, (t, fp)) in self
            .strains
            .iter()
            .zip(self.t_strain.iter().zip(&self.f_prev))
        {
            let target = [t[0] + fp[0] * damp, t[1] + fp[1] * damp];
            for (j, &v) in el.v.iter().enumerate() {
                b[v as usize] +=
                    (target[0] * el.coef[j][0] + target[1] * el.coef[j][1]) * el.weight;
            }
        }
        for (hg, p) in self.hinges.iter().zip(&self.p_hinge) {
            for t in 0..4 {
                b[hg.v[t] as usize] += p * (hg.weight * hg.k[t]);
            }
        }
        for (l, p) in self.links.iter().zip(&self.p_link) {
            b[l.a as usize] += p * l.weight;
            b[l.b as usize] -= p * l.weight;
        }
        for (i, plane) in self.planes.iter().enumerate() {
            if plane.is_some() {
                b[i] += self.p_contact[i] * self.w_contact[i];
            }
        }
        for (k, &i) in self.free.iter().enumerate() {
            let i = i as usize;
            out[k] = b[i] + self.s[i] * (self.mass[i] / h2);
        }
        for &(f, p, a) in &self.system.coupling {
            out[f as usize] -= self.x[self.pinned[p as usize] as usize] * a;
        }
        self.system.factor.solve_points(out);
    }

    /// The signed distance to the body of every vertex that can be within `reach(i)` of it (the
    /// others, farther by the bound kept in `q_dist`, are `None`), hinted by the tracks; records
    /// the queried vertices' bounds.
    fn query_near(
        &mut self,
        query: &SurfaceQuery,
        reach: impl Fn(&Self, usize) -> f64,
    ) -> Result<Vec<Option<Signed>>, SimError> {
        let n = self.x.len();
        let near: Vec<usize> = (0..n)
            .filter(|&i| {
                let bound = self.q_dist[i]
                    - (self.x[i] - self.q_pos[i]).norm()
                    - (self.body_travel - self.q_travel[i]);
                bound <= reach(self, i)
            })
            .collect();
        let points: Vec<Vec3> = near.iter().map(|&i| self.x[i]).collect();
        let hints: Vec<Option<FaceId>> = near
            .iter()
            .map(|&i| self.track[i].map(|t| t.point.face))
            .collect();
        let signed = query.signed_distances_hinted(&points, &hints)?;
        let mut out = vec![None; n];
        for (&i, sd) in near.iter().zip(signed) {
            self.q_pos[i] = self.x[i];
            self.q_dist[i] = sd.signed_distance.abs();
            self.q_travel[i] = self.body_travel;
            out[i] = Some(sd);
        }
        Ok(out)
    }

    /// Chooses this substep's contact half-spaces from the predicted positions and sets their
    /// weights in the global matrix.
    fn find_contacts(&mut self, body: Option<(&TriMesh, &SurfaceQuery)>) -> Result<(), SimError> {
        let mut weights = vec![0.0; self.free.len()];
        self.planes.iter_mut().for_each(|p| *p = None);
        self.w_contact.iter_mut().for_each(|w| *w = 0.0);
        let Some((mesh, query)) = body else {
            return self.system.set_contacts(&weights);
        };
        let clearance = self.opt.clearance;
        let h2 = self.h * self.h;
        // The margin below plus what the bound may be off by.
        let signed = self.query_near(query, |c, i| 3.0 * clearance + (c.x[i] - c.x_n[i]).norm())?;
        for (i, sd) in signed.iter().enumerate() {
            let (Slot::Free(k), Some(sd)) = (self.slot[i], sd) else {
                continue;
            };
            let travel = (self.x[i] - self.x_n[i]).norm();
            let margin = clearance + travel.max(clearance);
            let mut plane = None;
            // A vertex that was outside and is now inside crossed the surface during the substep:
            // it is pushed back out on the side it came from, the tracked surface point carried by
            // the body's motion, so a fast limb does not drag it through.
            if let Some(t) = self.track[i] {
                if t.distance >= 0.0 && sd.signed_distance < 0.0 {
                    let c = t.point.position(mesh);
                    if let Some(nrm) = query.face_normal(t.point.face) {
                        if nrm.dot(&(self.x[i] - c)) < clearance {
                            plane = Some(Plane { c, n: nrm });
                        }
                    }
                }
            }
            if plane.is_none() && sd.signed_distance < margin {
                plane = Some(Plane {
                    c: sd.closest.position,
                    n: sd.normal,
                });
            }
            if let Some(pl) = plane {
                self.planes[i] = Some(pl);
                let w = self.opt.contact_stiffness * self.mass[i] / h2;
                self.w_contact[i] = w;
                weights[k as usize] = w;
                // Start the iterations from the prediction pushed onto its half-space.
                let gap = clearance - pl.n.dot(&(self.x[i] - pl.c));
                if gap > 0.0 {
                    self.x[i] += pl.n * gap;
                }
            }
        }
        self.system.set_contacts(&weights)
    }

    /// After a substep: positions still inside the body are pushed out to the clearance, tracks
    /// are updated, and friction filters the velocities of vertices in contact. Returns the count
    /// of vertices inside after the push (pinned ones: they follow their driver) and the deepest
    /// (metres); the free vertices pushed, and how deep they were, are kept in `pushed`.
    fn finish_contacts(
        &mut self,
        query: &SurfaceQuery,
        prev_body: &TriMesh,
        mesh: &TriMesh,
    ) -> Result<(usize, f64), SimError> {
        let clearance = self.opt.clearance;
        let signed = self.query_near(query, |_, _| TRACK_CLEARANCES * clearance + TRACK_EXTRA)?;
        let mu = self.opt.material.friction;
        let h = self.h;
        let (mut inside, mut depth) = (0, 0.0f64);
        let (mut pushed, mut pushed_depth) = (0, 0.0f64);
        let mut moved = Vec::new();
        for (i, sd) in signed.iter().enumerate() {
            let Some(sd) = sd else {
                // Farther than the tracking range: no contact, no track.
                self.track[i] = None;
                continue;
            };
            let free = matches!(self.slot[i], Slot::Free(_));
            let mut d = sd.signed_distance;
            if free && d < 0.0 {
                self.push_to(i, self.on_clearance(sd));
                pushed += 1;
                pushed_depth = pushed_depth.max(-d);
                moved.push(i);
                d = clearance;
            }
            if d < 0.0 {
                inside += 1;
                depth = depth.max(-d);
            }
            self.track[i] = (d < TRACK_CLEARANCES * clearance + TRACK_EXTRA).then_some(Track {
                point: sd.closest.point,
                distance: d,
            });
            // Friction: the tangential velocity relative to the body loses what the normal
            // impulse allows (Coulomb), for vertices touching their contact plane.
            if let (true, Some(pl)) = (free, self.planes[i]) {
                if pl.n.dot(&(self.x[i] - pl.c)) <= clearance * 1.5 {
                    let at = sd.closest.point;
                    let vb = (at.position(mesh) - at.position(prev_body)) / h;
                    let rel = self.v[i] - vb;
                    let vn = pl.n.dot(&rel);
                    let vt = rel - pl.n * vn;
                    let normal_dv = pl.n.dot(&(self.x[i] - self.s[i])).max(0.0) / h;
                    let t = vt.norm();
                    let keep = if t > 0.0 {
                        (1.0 - mu * normal_dv / t).max(0.0)
                    } else {
                        0.0
                    };
                    self.v[i] = vb + pl.n * vn.max(0.0) + vt * keep;
                }
            }
        }
        // A vertex pushed out of one part of the body can land in another (between a hand and a
        // hip): the pushed vertices are asked again, pushed again along their new normal, and
        // what no push frees is counted inside.
        for pass in 0..=PUSH_PASSES {
            if moved.is_empty() {
                break;
            }
            let points: Vec<Vec3> = moved.iter().map(|&i| self.x[i]).collect();
            let again = query.signed_distances(&points)?;
            let mut still = Vec::new();
            for (&i, sd) in moved.iter().zip(&again) {
                if sd.signed_distance >= 0.0 {
                    continue;
                }
                if pass == PUSH_PASSES {
                    inside += 1;
                    depth = depth.max(-sd.signed_distance);
                } else {
                    self.push_to(i, self.on_clearance(sd));
                    still.push(i);
                }
            }
            moved = still;
        }
        self.pushed = (pushed, pushed_depth);
        Ok((inside, depth))
    }
}

/// Checks a list of `expected` finite points.
fn check_points(what: &'static str, p: &[Vec3], expected: usize) -> Result<(), SimError> {
    if p.len() != expected {
        return Err(SimError::LengthMismatch {
            what,
            expected,
            got: p.len(),
        });
    }
    if let Some((index, _)) = first_non_finite(p) {
        return Err(SimError::NotFinite { what, index });
    }
    Ok(())
}
