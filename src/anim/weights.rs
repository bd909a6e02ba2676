//! Skin weights: for every vertex, a short list of (bone, weight) pairs summing to 1.

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use super::error::AnimError;
use super::rig::{read_json, Rig};

/// Per-vertex sparse skin weights, stored CSR-like: the influences of vertex `v` are
/// `bones[offsets[v]..offsets[v + 1]]` with `weights[...]`, sorted by decreasing weight.
///
/// Invariants (kept by every constructor): weights are finite and positive, each vertex has at
/// least one influence, no bone twice per vertex, and each vertex's weights sum to 1 (to rounding).
#[derive(Clone, Debug, PartialEq)]
pub struct SkinWeights {
    offsets: Vec<usize>,
    bones: Vec<u32>,
    weights: Vec<f64>,
    n_bones: usize,
}

/// What [`SkinWeights::from_json_file`] left out.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct WeightsReport {
    /// Entries naming a vertex beyond the mesh (e.g. helper geometry of the MakeHuman base mesh,
    /// whose body is vertices `0..13380`): dropped.
    pub dropped_entries: usize,
    /// Entries with weight exactly 0: dropped.
    pub zero_entries: usize,
}

#[derive(Deserialize)]
struct RawWeights {
    weights: HashMap<String, Vec<(usize, f64)>>,
}

impl SkinWeights {
    /// Builds weights from per-vertex (bone, weight) lists for a rig of `n_bones` bones.
    ///
    /// Sums repeated bones, drops zero weights, normalises each vertex to sum 1 and sorts by
    /// decreasing weight. O(total entries * log).
    ///
    /// # Errors
    ///
    /// [`AnimError::IndexOutOfRange`] for a bone index `>= n_bones`, [`AnimError::BadValue`] for a
    /// negative or non-finite weight, [`AnimError::UnweightedVertex`] for a vertex with zero total
    /// (naming the first and counting all).
    pub fn from_lists(lists: Vec<Vec<(usize, f64)>>, n_bones: usize) -> Result<Self, AnimError> {
        let mut offsets = Vec::with_capacity(lists.len() + 1);
        offsets.push(0);
        let mut bones = Vec::new();
        let mut weights = Vec::new();
        let mut unweighted: Option<(usize, usize)> = None;
        for (v, mut list) in lists.into_iter().enumerate() {
            for &(b, w) in &list {
                if b >= n_bones {
                    return Err(AnimError::IndexOutOfRange {
                        what: "bone",
                        index: b,
                        count: n_bones,
                    });
                }
                if !(w.is_finite() && w >= 0.0) {
                    return Err(AnimError::BadValue {
                        context: format!("skin weight of vertex {v}, bone {b}"),
                        value: w,
                    });
                }
            }
            list.sort_by_key(|&(b, _)| b);
            let mut merged: Vec<(usize, f64)> = Vec::with_capacity(list.len());
            for (b, w) in list {
                match merged.last_mut() {
                    Some(last) if last.0 == b => last.1 += w,
                    _ => merged.push((b, w)),
                }
            }
            merged.retain(|&(_, w)| w > 0.0);
            let total: f64 = merged.iter().map(|&(_, w)| w).sum();
            if total.is_nan() || total <= 0.0 {
                let first = unweighted.map_or(v, |u| u.0);
                unweighted = Some((first, unweighted.map_or(1, |u| u.1 + 1)));
            }
            merged.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            for (b, w) in merged {
                bones.push(b as u32);
                weights.push(w / total);
            }
            offsets.push(bones.len());
        }
        if let Some((vertex, count)) = unweighted {
            return Err(AnimError::UnweightedVertex { vertex, count });
        }
        Ok(Self {
            offsets,
            bones,
            weights,
            n_bones,
        })
    }

    /// Loads an MPFB/Anny weights JSON (`{"weights": {bone: [[vertex, weight], ...]}}`) for a mesh of
    /// `n_vertices` vertices. Entries beyond the mesh and zero weights are dropped and counted in
    /// the report. O(entries).
    ///
    /// # Errors
    ///
    /// [`AnimError::Json`] when the file cannot be read or parsed, [`AnimError::UnknownBone`] for a
    /// bone name the rig does not have, and the errors of [`SkinWeights::from_lists`] (notably
    /// [`AnimError::UnweightedVertex`] for a vertex that gets no weight).
    pub fn from_json_file(
        path: &Path,
        rig: &Rig,
        n_vertices: usize,
    ) -> Result<(Self, WeightsReport), AnimError> {
        let raw: RawWeights = read_json(path)?;
        let mut lists = vec![Vec::new(); n_vertices];
        let mut report = WeightsReport::default();
        let mut names: Vec<&String> = raw.weights.keys().collect();
        names.sort();
        for name in names {
            let b = rig.bone_index(name).ok_or_else(|| AnimError::UnknownBone {
                context: path.display().to_string(),
                bone: name.clone(),
            })?;
            for &(v, w) in &raw.weights[name] {
                if v >= n_vertices {
                    report.dropped_entries += 1;
                } else if w == 0.0 {
                    report.zero_entries += 1;
                } else {
                    lists[v].push((b, w));
                }
            }
        }
        Ok((Self::from_lists(lists, rig.len())?, report))
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.offsets.len() - 1
    }
    /// Number of bones of the rig the weights refer to.
    pub fn n_bones(&self) -> usize {
        self.n_bones
    }
    /// The (bone, weight) influences of vertex `v`, by decreasing weight. Panics if `v` is out of
    /// range (callers index with vertex ids of the weighted mesh).
    pub fn influences(&self, v: usize) -> impl ExactSizeIterator<Item = (usize, f64)> + '_ {
        let r = self.offsets[v]..self.offsets[v + 1];
        self.bones[r.clone()]
            .iter()
            .zip(&self.weights[r])
            .map(|(&b, &w)| (b as usize, w))
    }
    /// The largest number of influences of any vertex.
    pub fn max_influences(&self) -> usize {
        self.offsets
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or(0)
    }
    /// The same weights keeping at most `k` largest influences per vertex, renormalised. O(entries).
    ///
    /// # Errors
    ///
    /// [`AnimError::InvalidOption`] when `k` is 0.
    pub fn top_k(&self, k: usize) -> Result<Self, AnimError> {
        if k == 0 {
            return Err(AnimError::InvalidOption("top_k must be at least 1".into()));
        }
        let lists = (0..self.n_vertices())
            .map(|v| self.influences(v).take(k).collect())
            .collect();
        Self::from_lists(lists, self.n_bones)
    }
}
