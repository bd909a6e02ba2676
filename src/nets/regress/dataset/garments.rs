//! The dataset's ground-truth garments: seeded non-ARAP warps of the library templates
//! ([`warped_garment`]) dressed on the rigged body and posed ([`Garments`]).

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;

use super::poses::resolve_poses;
use super::store::WarpRecord;
use super::RegressDataOptions;
use crate::anim::root_bone;
use crate::anim::TransferOptions;
use crate::anim::{load_rigged_body, pose_frame, transfer_weights, Dressed, Pose, SkinWeights};
use crate::fit::synthetic::{push_outside, warp, Warp};
use crate::fit::{ground_truth_warps, FitOptions};
use crate::io::bundled::{BODY_PATH, LIBRARY_PATH, RIG_PATH, WEIGHTS_PATH};
use crate::lines::FeatureLine;
use crate::math::Vec3;
use crate::mesh::TriMesh;
use crate::nets::shared::Split;
use crate::nets::NetsError;
use crate::query::SurfaceQuery;
use crate::rng::SplitMix64;
use crate::template::{Category, Template};

/// The range of the random factor applied to each warp amount of
/// [`crate::fit::ground_truth_warps`].
pub const WARP_FACTOR_RANGE: [f64; 2] = [0.2, 1.8];

/// The template `t` warped as the fitting benchmark warps it ([`ground_truth_warps`] with `seed`)
/// but with the flare, lengthening and RBF amplitude each scaled by a factor drawn from
/// [`WARP_FACTOR_RANGE`] (seeded), then pushed outside the body `query` to `clearance`. Returns the
/// warped template (lines follow their vertices) and the three factors.
///
/// # Errors
/// A [`crate::query::QueryError`] for a non-finite warped position, a
/// [`crate::template::TemplateError`] when the positions do not fit the template.
pub fn warped_garment(
    t: &Template,
    query: &SurfaceQuery,
    clearance: f64,
    seed: u64,
) -> crate::Result<(Template, [f64; 3])> {
    let mut rng = SplitMix64::new(seed);
    let [lo, hi] = WARP_FACTOR_RANGE;
    let factors = [rng.range(lo, hi), rng.range(lo, hi), rng.range(lo, hi)];
    let warps: Vec<Warp> = ground_truth_warps(t.category, seed)
        .into_iter()
        .map(|w| match w {
            Warp::Flare { amount } => Warp::Flare {
                amount: amount * factors[0],
            },
            Warp::Lengthen { amount } => Warp::Lengthen {
                amount: amount * factors[1],
            },
            Warp::Rbf {
                amplitude,
                sigma,
                count,
                seed,
            } => Warp::Rbf {
                amplitude: amplitude * factors[2],
                sigma,
                count,
                seed,
            },
        })
        .collect();
    let mut positions = warp(t.mesh.positions.as_slice(), Vec3::y(), &warps);
    push_outside(&mut positions, query, clearance)?;
    Ok((t.with_positions(positions)?, factors))
}

/// A posed ground-truth garment in the dataset's world frame (module docs of
/// [`super`]).
#[derive(Clone, Debug)]
pub struct PosedGarment {
    /// The garment's triangles.
    pub mesh: TriMesh,
    /// Its feature lines (template vertex ids kept).
    pub lines: Vec<FeatureLine>,
}

/// Everything the samples are made of: the rigged body, each category's warps and the poses.
pub struct Garments {
    /// The body, rig and weights, with the garment being posed.
    dressed: Dressed,
    /// Each category's template skin weights.
    weights: Vec<SkinWeights>,
    /// Each category's warps, in the rest pose.
    warps: Vec<Vec<Template>>,
    /// What each warp is, category-major.
    pub records: Vec<WarpRecord>,
    /// The named poses.
    pub poses: Vec<(String, Pose)>,
    /// The root bone's rest head, subtracted from every position.
    pub origin: Vec3,
}

/// The seed of warp `w` of the `c`-th category of a dataset of seed `seed`.
fn warp_seed(seed: u64, c: usize, w: usize) -> u64 {
    SplitMix64::new(seed ^ ((c as u64) << 32 | w as u64).wrapping_mul(0xa076_1d64_78bd_642f))
        .next_u64()
}

impl Garments {
    /// Loads the bundled body, rig, weights, templates and poses from under `root` and makes
    /// every category's warps (in parallel).
    ///
    /// # Errors
    /// The errors of [`load_rigged_body`], [`Template::load`], [`transfer_weights`],
    /// [`warped_garment`] and the pose files; [`NetsError::Invalid`] for a rig without a root
    /// bone or no category.
    pub fn build(root: &Path, options: &RegressDataOptions) -> crate::Result<Self> {
        let (body, rig, body_weights) = load_rigged_body(
            &root.join(BODY_PATH),
            &root.join(RIG_PATH),
            &root.join(WEIGHTS_PATH),
        )?;
        let root_b = root_bone(&rig)
            .ok_or_else(|| NetsError::Invalid(format!("{RIG_PATH} has no root bone")))?;
        let origin = rig.bones[root_b].head;
        let poses = resolve_poses(&options.poses, &rig, root)?;
        let query = SurfaceQuery::new(&body)?;
        let clearance = FitOptions::default().clearance;
        let library = root.join(LIBRARY_PATH);
        let templates: Vec<Template> = options
            .categories
            .iter()
            .map(|&c| Template::load(&library, c))
            .collect::<Result<_, _>>()?;
        let weights: Vec<SkinWeights> = templates
            .par_iter()
            .map(|t| {
                transfer_weights(
                    &body,
                    &body_weights,
                    &t.mesh,
                    &t.body_map,
                    &TransferOptions::default(),
                )
            })
            .collect::<Result<_, _>>()?;
        let jobs: Vec<(usize, usize)> = (0..templates.len())
            .flat_map(|c| (0..options.warps).map(move |w| (c, w)))
            .collect();
        let made: Vec<(Template, WarpRecord)> = jobs
            .par_iter()
            .map(|&(c, w)| -> crate::Result<_> {
                let seed = warp_seed(options.seed, c, w);
                let (t, factors) = warped_garment(&templates[c], &query, clearance, seed)?;
                let split = if w + options.held_out_warps >= options.warps {
                    Split::Test
                } else {
                    Split::Train
                };
                let record = WarpRecord {
                    category: templates[c].category,
                    index: w,
                    split,
                    seed,
                    factors,
                };
                Ok((t, record))
            })
            .collect::<crate::Result<_>>()?;
        let mut warps: Vec<Vec<Template>> = vec![Vec::new(); templates.len()];
        let mut records = Vec::with_capacity(made.len());
        for ((c, _), (t, r)) in jobs.iter().zip(made) {
            warps[*c].push(t);
            records.push(r);
        }
        let first = templates
            .into_iter()
            .next()
            .ok_or_else(|| NetsError::Invalid("no garment category".into()))?;
        let garment_weights = weights[0].clone();
        Ok(Self {
            dressed: Dressed {
                body,
                rig,
                body_weights,
                garment: first,
                garment_weights,
            },
            weights,
            warps,
            records,
            poses,
            origin,
        })
    }

    /// The categories, in the options' order.
    pub fn categories(&self) -> Vec<Category> {
        self.warps
            .iter()
            .filter_map(|w| w.first().map(|t| t.category))
            .collect()
    }

    /// Each category's line names, in template order.
    pub fn line_names(&self) -> BTreeMap<Category, Vec<String>> {
        self.warps
            .iter()
            .filter_map(|w| w.first())
            .map(|t| (t.category, t.lines.iter().map(|l| l.name.clone()).collect()))
            .collect()
    }

    /// The record of warp `w` of the `c`-th category.
    pub fn record(&self, c: usize, w: usize) -> Option<&WarpRecord> {
        self.records
            .get(c * self.warps.first().map_or(0, Vec::len) + w)
    }

    /// Poses the garments `(category index, warp, pose index)` of `needed` (poses of one warp in
    /// parallel) into the world frame, and, with `bodies`, the body in every pose that any of them
    /// uses.
    ///
    /// # Errors
    /// [`NetsError::Invalid`] for an index out of range; the errors of [`pose_frame`].
    #[allow(clippy::type_complexity)]
    pub fn pose(
        &mut self,
        needed: &[(usize, usize, usize)],
        bodies: bool,
    ) -> crate::Result<(
        BTreeMap<(usize, usize, usize), PosedGarment>,
        BTreeMap<usize, TriMesh>,
    )> {
        let mut by_warp: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
        for &(c, w, p) in needed {
            if self.warps.get(c).and_then(|ws| ws.get(w)).is_none() || p >= self.poses.len() {
                return Err(NetsError::Invalid(format!("no garment ({c}, {w}, {p})")).into());
            }
            by_warp.entry((c, w)).or_default().push(p);
        }
        let mut garments = BTreeMap::new();
        let mut posed_bodies = BTreeMap::new();
        let origin = self.origin;
        let shift = |ps: &[Vec3]| -> Vec<Vec3> { ps.iter().map(|p| p - origin).collect() };
        for ((c, w), mut ps) in by_warp {
            ps.sort_unstable();
            ps.dedup();
            self.dressed.garment = self.warps[c][w].clone();
            self.dressed.garment_weights = self.weights[c].clone();
            let d = &self.dressed;
            let poses = &self.poses;
            let posed: Vec<(PosedGarment, Option<TriMesh>)> = ps
                .par_iter()
                .map(|&p| -> crate::Result<_> {
                    let frame = pose_frame(d, &poses[p].1, None)?;
                    let t = d.garment.with_positions(shift(&frame.garment))?;
                    let body = bodies
                        .then(|| {
                            frame
                                .body
                                .with_positions(shift(frame.body.positions.as_slice()))
                        })
                        .transpose()?;
                    let garment = PosedGarment {
                        mesh: t.mesh,
                        lines: t.lines,
                    };
                    Ok((garment, body))
                })
                .collect::<crate::Result<_>>()?;
            for (&p, (g, body)) in ps.iter().zip(posed) {
                garments.insert((c, w, p), g);
                if let Some(body) = body {
                    posed_bodies.entry(p).or_insert(body);
                }
            }
        }
        Ok((garments, posed_bodies))
    }
}
