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
//!
//! The body contact (contact half-spaces, tunnelling tracks, the push-out after a solve, friction)
//! is in `body_contact`, the local/global solve of one substep in `substep`.

mod body_contact;
mod substep;

use std::time::Instant;

use self::body_contact::{BodyState, Plane, Track};
use super::body::CollisionBody;
use super::elements::{interior_hinges, Hinge, Link, Strain};
use super::self_contact::SelfContact;
use super::system::{Slot, System, Terms};
use super::{SimError, SimOptions};
use crate::math::{first_non_finite, Vec3};
use crate::mesh::{TriMesh, VertexId};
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
            let pair = collision.map(|c| c.0).zip(body.as_mut());
            let (iterations, energy, rose) = self.advance(pair)?;
            stats.iterations += iterations;
            stats.energy = energy;
            stats.energy_rose |= rose;
            stats.contacts = self.planes.iter().filter(|p| p.is_some()).count();
            if let Some(sc) = &mut self.self_contact {
                stats.self_contacts += sc.separate(&mut self.x, &mut self.v, &self.slot, self.h);
            }
            if let (Some((c, _, _)), Some(mut b)) = (collision, body.take()) {
                let (inside, depth) = self.finish_contacts(c, &mut b)?;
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
