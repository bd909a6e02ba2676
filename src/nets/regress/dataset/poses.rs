//! The poses a dataset dresses the body in: [`PoseSpec`] and their resolution into rig poses.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use crate::anim::normalized_pose;
use crate::anim::{motion_for, Bvh, Pose, Rig};
use crate::io::bundled::{MOTION_PATH, TPOSE_PATH};

/// One entry of [`super::RegressDataOptions::poses`]; written and parsed as `a-pose`, `t-pose`
/// or `clip:N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseSpec {
    /// The rig's rest pose: the bundled body's A-pose.
    APose,
    /// The rig's T-pose ([`TPOSE_PATH`]).
    TPose,
    /// `count` frames of the bundled clip ([`MOTION_PATH`]) spread evenly over it: frame
    /// `floor((2 i + 1) F / (2 count))` for `i` in `0..count`, `F` the clip's frame count.
    Clip {
        /// How many frames (`1..=1000`).
        count: usize,
    },
}

impl PoseSpec {
    /// Whether a clip's count is in `1..=1000`.
    pub fn is_valid(&self) -> bool {
        match self {
            Self::Clip { count } => (1..=1000).contains(count),
            _ => true,
        }
    }
}

impl fmt::Display for PoseSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::APose => f.write_str("a-pose"),
            Self::TPose => f.write_str("t-pose"),
            Self::Clip { count } => write!(f, "clip:{count}"),
        }
    }
}

impl FromStr for PoseSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("expected a-pose, t-pose or clip:N (N in 1..=1000), got {s:?}");
        match s.trim() {
            "a-pose" => Ok(Self::APose),
            "t-pose" => Ok(Self::TPose),
            other => {
                let n = other.strip_prefix("clip:").ok_or_else(bad)?;
                let count: usize = n.parse().map_err(|_| bad())?;
                let spec = Self::Clip { count };
                spec.is_valid().then_some(spec).ok_or_else(bad)
            }
        }
    }
}

impl serde::Serialize for PoseSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for PoseSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// The frames `PoseSpec::Clip { count }` picks from a clip of `frames` frames.
fn clip_frames(count: usize, frames: usize) -> Vec<usize> {
    let mut out: Vec<usize> = (0..count)
        .map(|i| ((2 * i + 1) * frames) / (2 * count))
        .collect();
    out.dedup();
    out
}

/// The named, normalized rig poses of `specs` (in order; a clip frame named `clip-NNNN`), the
/// bundled files read from under `root`.
///
/// # Errors
/// The errors of [`Pose::from_json_file`], [`Bvh::from_file`] and [`motion_for`].
pub fn resolve_poses(
    specs: &[PoseSpec],
    rig: &Rig,
    root: &Path,
) -> crate::Result<Vec<(String, Pose)>> {
    let mut out = Vec::new();
    let mut motion = None;
    for spec in specs {
        match spec {
            PoseSpec::APose => out.push(("a-pose".to_string(), Pose::rest(rig.len()))),
            PoseSpec::TPose => {
                let pose = Pose::from_json_file(&root.join(TPOSE_PATH), rig)?;
                out.push(("t-pose".to_string(), normalized_pose(&pose, rig)));
            }
            PoseSpec::Clip { count } => {
                if motion.is_none() {
                    let path = root.join(MOTION_PATH);
                    let clip = Bvh::from_file(&path)?;
                    motion = Some(motion_for(&clip, &path, rig, None, None)?);
                }
                let poses = &motion.as_ref().map_or(&[][..], |m| &m.poses[..]);
                for f in clip_frames(*count, poses.len()) {
                    if let Some(pose) = poses.get(f) {
                        out.push((format!("clip-{f:04}"), normalized_pose(pose, rig)));
                    }
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_round_trip_and_clip_frames_spread() {
        for s in ["a-pose", "t-pose", "clip:6"] {
            assert_eq!(
                s.parse::<PoseSpec>().map(|p| p.to_string()),
                Ok(s.to_string())
            );
        }
        assert!("clip:0".parse::<PoseSpec>().is_err());
        assert!("sitting".parse::<PoseSpec>().is_err());
        assert_eq!(clip_frames(4, 100), vec![12, 37, 62, 87]);
        assert_eq!(clip_frames(3, 1), vec![0]);
    }
}
