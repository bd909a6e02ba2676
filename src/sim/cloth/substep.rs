//! One substep of the cloth: the prediction, the contacts, local/global iterations with Anderson
//! acceleration under an energy safeguard, and the velocities.

use rayon::prelude::*;

use super::body_contact::BodyState;
use super::Cloth;
use crate::arap::Anderson;
use crate::linalg::symmetric_lower_mul_points;
use crate::math::Vec3;
use crate::sim::body::CollisionBody;
use crate::sim::elements::project_strain;
use crate::sim::SimError;

/// Elements per task of the local step's parallel passes.
const ELEMENT_CHUNK: usize = 1024;

impl Cloth {
    /// One substep: prediction, contacts, local/global iterations, velocities. Returns the
    /// iterations, the final energy and whether the energy ever rose.
    pub(super) fn advance(
        &mut self,
        body: Option<(&CollisionBody, &mut BodyState)>,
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
}
