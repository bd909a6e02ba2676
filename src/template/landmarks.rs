//! Body landmarks from part labels: joint centres (interfaces between labelled parts) and the body
//! frame (left, up, forward).

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use serde::Deserialize;

use super::quads::QuadMesh;
use super::spec::{Direction, JointSpec};
use super::TemplateError;
use crate::io::FileError;
use crate::math::Vec3;

/// Per-vertex part labels.
#[derive(Clone, Debug, Deserialize)]
pub struct PartLabels {
    /// Part names.
    pub parts: Vec<String>,
    /// For each vertex, an index into `parts`.
    pub labels: Vec<u32>,
}

impl PartLabels {
    /// Reads `{"parts": [...], "labels": [...]}` and checks it against a vertex count.
    ///
    /// # Errors
    ///
    /// [`TemplateError::File`] when the file cannot be read or parsed, [`TemplateError::Invalid`]
    /// unless there is one label per vertex, each an index into `parts`.
    pub fn from_file(path: &Path, n_vertices: usize) -> Result<Self, TemplateError> {
        let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
        let labels: PartLabels = serde_json::from_str(&text)
            .map_err(|e| FileError::parse(path, e.line(), e.to_string()))?;
        if labels.labels.len() != n_vertices {
            return Err(TemplateError::Invalid(format!(
                "{}: {} labels for a body of {n_vertices} vertices",
                path.display(),
                labels.labels.len()
            )));
        }
        if let Some((v, &l)) = labels
            .labels
            .iter()
            .enumerate()
            .find(|(_, &l)| l as usize >= labels.parts.len())
        {
            return Err(TemplateError::Invalid(format!(
                "{}: vertex {v} has label {l}, but there are {} parts",
                path.display(),
                labels.parts.len()
            )));
        }
        Ok(labels)
    }

    fn part_index(&self, name: &str) -> Result<u32, TemplateError> {
        self.parts
            .iter()
            .position(|p| p == name)
            .map(|i| i as u32)
            .ok_or_else(|| TemplateError::Undefined {
                kind: "part",
                name: name.to_string(),
            })
    }
}

/// Named joint positions and the body frame.
#[derive(Clone, Debug)]
pub struct Landmarks {
    /// Joint name to position.
    pub joints: BTreeMap<String, Vec3>,
    /// Unit vector to the body's left.
    pub left: Vec3,
    /// Unit vector up, orthogonal to `left`.
    pub up: Vec3,
    /// Unit vector the body faces: `left x up`.
    pub forward: Vec3,
}

impl Landmarks {
    /// Computes the joints in spec order (a `Mean` may use joints defined before it) and the frame
    /// from the `left` and `up` joint pairs. O(V + F).
    ///
    /// # Errors
    ///
    /// [`TemplateError::Undefined`] for a part or joint name that is not defined (joints only
    /// before their use), [`TemplateError::Invalid`] for an interface joint whose parts do not
    /// touch, a mean of no joint, `left` joints that coincide or `up` parallel to `left`.
    ///
    /// # Panics
    ///
    /// If `labels` has fewer labels than `body` has vertices ([`PartLabels::from_file`] checks the
    /// count).
    pub fn new(
        body: &QuadMesh,
        labels: &PartLabels,
        specs: &[JointSpec],
        left: &[String; 2],
        up: &[String; 2],
    ) -> Result<Self, TemplateError> {
        let mut joints = BTreeMap::new();
        for spec in specs {
            let p = match spec {
                JointSpec::Interface {
                    name,
                    parts,
                    others,
                } => {
                    let a: HashSet<u32> = parts
                        .iter()
                        .map(|p| labels.part_index(p))
                        .collect::<Result<_, _>>()?;
                    let b: HashSet<u32> = others
                        .iter()
                        .map(|p| labels.part_index(p))
                        .collect::<Result<_, _>>()?;
                    let mut sum = Vec3::zeros();
                    let mut count = 0usize;
                    for v in 0..body.n_vertices() as u32 {
                        let lv = labels.labels[v as usize];
                        let side = if a.contains(&lv) {
                            &b
                        } else if b.contains(&lv) {
                            &a
                        } else {
                            continue;
                        };
                        if body
                            .neighbours(v)
                            .iter()
                            .any(|&w| side.contains(&labels.labels[w as usize]))
                        {
                            sum += body.positions[v as usize];
                            count += 1;
                        }
                    }
                    if count == 0 {
                        return Err(TemplateError::Invalid(format!(
                            "joint {name:?}: parts {parts:?} and {others:?} do not touch"
                        )));
                    }
                    sum / count as f64
                }
                JointSpec::Mean { name, of } => {
                    if of.is_empty() {
                        return Err(TemplateError::Invalid(format!(
                            "joint {name:?}: a mean of nothing"
                        )));
                    }
                    let mut sum = Vec3::zeros();
                    for j in of {
                        sum += lookup(&joints, j)?;
                    }
                    sum / of.len() as f64
                }
            };
            joints.insert(spec.name().to_string(), p);
        }
        let l = lookup(&joints, &left[0])? - lookup(&joints, &left[1])?;
        let u = lookup(&joints, &up[0])? - lookup(&joints, &up[1])?;
        let left_v = l
            .try_normalize(1e-12)
            .ok_or_else(|| TemplateError::Invalid("spec: the left joints coincide".into()))?;
        let up_v = (u - left_v * left_v.dot(&u))
            .try_normalize(1e-12)
            .ok_or_else(|| TemplateError::Invalid("spec: up is parallel to left".into()))?;
        Ok(Self {
            joints,
            left: left_v,
            up: up_v,
            forward: left_v.cross(&up_v),
        })
    }

    /// The position of a joint.
    ///
    /// # Errors
    ///
    /// [`TemplateError::Undefined`] (kind `joint`) when there is no joint called `name`.
    pub fn joint(&self, name: &str) -> Result<Vec3, TemplateError> {
        lookup(&self.joints, name)
    }

    /// A frame direction as a unit vector.
    pub fn direction(&self, d: Direction) -> Vec3 {
        match d {
            Direction::Left => self.left,
            Direction::Right => -self.left,
            Direction::Up => self.up,
            Direction::Down => -self.up,
            Direction::Forward => self.forward,
            Direction::Back => -self.forward,
        }
    }
}

fn lookup(joints: &BTreeMap<String, Vec3>, name: &str) -> Result<Vec3, TemplateError> {
    joints
        .get(name)
        .copied()
        .ok_or_else(|| TemplateError::Undefined {
            kind: "joint",
            name: name.to_string(),
        })
}
