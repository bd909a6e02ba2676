//! The cloth against the body: the collision body per substep, the contact half-spaces chosen from
//! the predicted positions (a vertex that crossed the surface during the substep pushed back on
//! the side it came from), the push onto the clearance surface after the solve, the tracks of the
//! tunnelling check, and Coulomb friction.
//!
//! The substeps query only the body's region near the cloth ([`CollisionBody::region`]), chosen
//! for the cloth's positions then and chosen again as soon as a query could reach past it (the
//! cloth or the body moved too far since), so every answer is the whole body's.

use super::Cloth;
use crate::math::Vec3;
use crate::mesh::{FaceId, SurfacePoint, TriMesh};
use crate::query::{Signed, SurfaceQuery};
use crate::sim::body::{CollisionBody, Region};
use crate::sim::system::Slot;
use crate::sim::SimError;

/// The region's reach beyond what the queries ask for, metres: how far the cloth and the body may
/// move before it is chosen again.
const REGION_SLACK: f64 = 0.05;

/// Vertices nearer the body than this many clearances plus [`TRACK_EXTRA`] keep a tracked body
/// point for the tunnelling check.
const TRACK_CLEARANCES: f64 = 3.0;
/// See [`TRACK_CLEARANCES`], metres.
const TRACK_EXTRA: f64 = 0.01;

/// Times a vertex pushed out of the body and still inside it is pushed again, at most.
const PUSH_PASSES: usize = 3;

/// A contact half-space of one substep: keep `n · (x - c) >= clearance`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Plane {
    pub(super) c: Vec3,
    pub(super) n: Vec3,
}

/// Where a vertex was on the body at the end of the last substep.
#[derive(Clone, Copy, Debug)]
pub(super) struct Track {
    point: SurfacePoint,
    /// Its signed distance then (metres).
    distance: f64,
}

/// The posed collision body of a substep and the one before it (every vertex, metres), and the
/// region queried.
pub(super) struct BodyState {
    pub(super) now: Vec<Vec3>,
    pub(super) before: Vec<Vec3>,
    region: Region,
    /// The body's accumulated travel when the region was chosen.
    travel_at: f64,
    /// Faces of the collision body it was made for.
    faces: usize,
}

impl Cloth {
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
    /// units), with the body of the substep before, and its region near the cloth: the last
    /// substep's region refitted to the new pose, or one chosen afresh when there is none yet.
    pub(super) fn moved_body(
        &mut self,
        collision: &CollisionBody,
        from: &[Vec3],
        to: &[Vec3],
        k: usize,
    ) -> Result<BodyState, SimError> {
        let substeps = self.opt.substeps as f64;
        let mpu = self.opt.metres_per_unit;
        let (a, b) = (collision.check(from)?, collision.check(to)?);
        let at = |alpha: f64, out: &mut Vec<Vec3>| {
            out.clear();
            out.extend(a.iter().zip(b).map(|(p, q)| (p + (q - p) * alpha) * mpu));
        };
        match self.body.take() {
            Some(mut state) if state.faces == collision.n_faces() => {
                std::mem::swap(&mut state.before, &mut state.now);
                at((k + 1) as f64 / substeps, &mut state.now);
                let moved = state
                    .now
                    .iter()
                    .zip(&state.before)
                    .map(|(p, q)| (p - q).norm())
                    .fold(0.0, f64::max);
                self.body_travel += moved;
                state.region.refit(&state.now);
                Ok(state)
            }
            _ => {
                // A new body: every vertex is queried afresh.
                self.q_dist.iter_mut().for_each(|d| *d = 0.0);
                let (mut now, mut before) = (Vec::new(), Vec::new());
                at((k + 1) as f64 / substeps, &mut now);
                at(k as f64 / substeps, &mut before);
                let region = collision.region(&now, &self.x, self.region_reach())?;
                Ok(BodyState {
                    now,
                    before,
                    region,
                    travel_at: self.body_travel,
                    faces: collision.n_faces(),
                })
            }
        }
    }

    /// How far around the cloth a region reaches: the farthest any query asks, plus the slack.
    fn region_reach(&self) -> f64 {
        let clearance = self.opt.clearance;
        (TRACK_CLEARANCES * clearance + TRACK_EXTRA).max(3.0 * clearance) + REGION_SLACK
    }

    /// The distance below which the region's answers for vertex `i` are the whole body's: every
    /// body point outside the region is farther from it (the region's reach, less how far the
    /// vertex and the body moved since it was chosen).
    fn covered(&self, body: &BodyState, i: usize) -> f64 {
        let r = &body.region;
        r.reach - (self.x[i] - r.anchor[i]).norm() - (self.body_travel - body.travel_at)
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

    /// The signed distance to the body of every vertex that can be within `reach(i)` of it (the
    /// others, farther by the bound kept in `q_dist`, are `None`, as are those the answer shows to
    /// be farther than the region covers), hinted by the tracks; records the queried vertices'
    /// bounds. The region is chosen again first when it might not cover a vertex's reach. Closest
    /// points are on body faces.
    fn query_near(
        &mut self,
        collision: &CollisionBody,
        body: &mut BodyState,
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
        if near.iter().any(|&i| reach(self, i) > self.covered(body, i)) {
            body.region = collision.region(&body.now, &self.x, self.region_reach())?;
            body.travel_at = self.body_travel;
        }
        let mut out = vec![None; n];
        let Some(query) = body.region.query() else {
            for &i in &near {
                self.note_far(i, self.covered(body, i));
            }
            return Ok(out);
        };
        let points: Vec<Vec3> = near.iter().map(|&i| self.x[i]).collect();
        let hints: Vec<Option<FaceId>> = near
            .iter()
            .map(|&i| self.track[i].and_then(|t| body.region.region_face(t.point.face)))
            .collect();
        let signed = query.signed_distances_hinted(&points, &hints)?;
        for (&i, mut sd) in near.iter().zip(signed) {
            let covered = self.covered(body, i);
            if sd.closest.distance > covered {
                self.note_far(i, covered);
                continue;
            }
            sd.closest.point.face = body.region.body_face(sd.closest.point.face);
            self.note_far(i, sd.closest.distance);
            out[i] = Some(sd);
        }
        Ok(out)
    }

    /// Records that vertex `i` is at least `distance` from the body now (the bound `q_dist`
    /// starts from).
    fn note_far(&mut self, i: usize, distance: f64) {
        self.q_pos[i] = self.x[i];
        self.q_dist[i] = distance.max(0.0);
        self.q_travel[i] = self.body_travel;
    }

    /// Chooses this substep's contact half-spaces from the predicted positions and sets their
    /// weights in the global matrix.
    pub(super) fn find_contacts(
        &mut self,
        body: Option<(&CollisionBody, &mut BodyState)>,
    ) -> Result<(), SimError> {
        let mut weights = vec![0.0; self.free.len()];
        self.planes.iter_mut().for_each(|p| *p = None);
        self.w_contact.iter_mut().for_each(|w| *w = 0.0);
        let Some((collision, state)) = body else {
            return self.system.set_contacts(&weights);
        };
        let clearance = self.opt.clearance;
        let h2 = self.h * self.h;
        // The margin below plus what the bound may be off by.
        let signed = self.query_near(collision, state, |c, i| {
            3.0 * clearance + (c.x[i] - c.x_n[i]).norm()
        })?;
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
                    let c = collision.point(&state.now, &t.point);
                    if let Some(nrm) = collision.face_normal(&state.now, t.point.face) {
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
    pub(super) fn finish_contacts(
        &mut self,
        collision: &CollisionBody,
        state: &mut BodyState,
    ) -> Result<(usize, f64), SimError> {
        let clearance = self.opt.clearance;
        let signed = self.query_near(collision, state, |_, _| {
            TRACK_CLEARANCES * clearance + TRACK_EXTRA
        })?;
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
                    let vb = (collision.point(&state.now, &at)
                        - collision.point(&state.before, &at))
                        / h;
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
            let Some(query) = state.region.query() else {
                break;
            };
            let points: Vec<Vec3> = moved.iter().map(|&i| self.x[i]).collect();
            let again = query.signed_distances(&points)?;
            let mut still = Vec::new();
            for (&i, sd) in moved.iter().zip(&again) {
                // Farther than the region covers: outside the whole body too.
                if sd.signed_distance >= 0.0 || sd.closest.distance > self.covered(state, i) {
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
