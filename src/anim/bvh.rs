//! BVH motion capture: a strict parser with line-numbered, typed errors, and forward kinematics.
//!
//! **Format accepted.** `HIERARCHY`, then one or more `ROOT name { ... }` blocks holding `OFFSET x y
//! z`, `CHANNELS n c1 .. cn` (on one line; any order of `Xposition Yposition Zposition Xrotation
//! Yrotation Zrotation`), child `JOINT name { ... }` blocks and `End Site { OFFSET x y z }`; then
//! `MOTION`, `Frames: N`, `Frame Time: t` and exactly `N` non-empty lines of exactly as many numbers
//! as there are channels (blank lines are allowed only after the last frame). Braces must be
//! separate tokens; every number must be finite.
//!
//! **Conventions.** Rotations are in degrees. A joint's local transform is
//! `T(offset + position channels) * R(c1) * R(c2) * R(c3)` for its rotation channels in file order
//! (so `Zrotation Yrotation Xrotation` means `Rz * Ry * Rx`, X applied first). Units are the file's
//! (CMU: the skeleton is about 17 units at the hips). The CMU files are Y up, looking towards +Z,
//! their left at +X: the body frame's axes.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::error::{AnimError, BvhError, BvhErrorKind};
use crate::io::FileError;
use crate::math::Vec3;

/// A BVH channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Translation along X.
    Xposition,
    /// Translation along Y.
    Yposition,
    /// Translation along Z.
    Zposition,
    /// Rotation about X, degrees.
    Xrotation,
    /// Rotation about Y, degrees.
    Yrotation,
    /// Rotation about Z, degrees.
    Zrotation,
}

impl Channel {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "Xposition" => Self::Xposition,
            "Yposition" => Self::Yposition,
            "Zposition" => Self::Zposition,
            "Xrotation" => Self::Xrotation,
            "Yrotation" => Self::Yrotation,
            "Zrotation" => Self::Zrotation,
            _ => return None,
        })
    }
}

/// A joint of a BVH skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// The joint's name.
    pub name: String,
    /// Index of the parent joint (always smaller), `None` for a root.
    pub parent: Option<usize>,
    /// Offset from the parent joint, file units, in the parent's frame.
    pub offset: Vec3,
    /// The joint's channels in file order.
    pub channels: Vec<Channel>,
    /// Index of the joint's first channel in a frame's values.
    pub first_channel: usize,
    /// The `End Site` offset, for leaf joints that have one.
    pub end_site: Option<Vec3>,
    /// 1-based line of the `ROOT`/`JOINT` keyword.
    pub line: usize,
}

/// A parsed BVH file: the skeleton and the frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    /// Joints, parents first (file order).
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame.
    pub frame_time: f64,
    n_channels: usize,
    values: Vec<f64>,
}

struct Cursor<'a> {
    path: &'a Path,
    lines: Vec<(usize, Vec<&'a str>)>,
    /// (index into `lines`, index into the line's tokens).
    at: (usize, usize),
    /// The line where the hierarchy ends: that of `MOTION`, or 0 when the file has none.
    end_line: usize,
}

impl<'a> Cursor<'a> {
    fn err(&self, line: usize, kind: BvhErrorKind) -> BvhError {
        BvhError {
            path: self.path.to_path_buf(),
            line,
            kind,
        }
    }
    /// The line of the next token (`end_line` at the end of the hierarchy).
    fn line(&self) -> usize {
        self.lines.get(self.at.0).map_or(self.end_line, |l| l.0)
    }
    fn peek(&self) -> Option<&'a str> {
        self.lines.get(self.at.0).map(|l| l.1[self.at.1])
    }
    fn next(&mut self) -> Result<(&'a str, usize), BvhError> {
        let line = self.line();
        let tok = self.peek().ok_or_else(|| {
            self.err(
                self.end_line,
                BvhErrorKind::Syntax("the hierarchy ends inside a block".into()),
            )
        })?;
        self.at.1 += 1;
        if self.at.1 == self.lines[self.at.0].1.len() {
            self.at = (self.at.0 + 1, 0);
        }
        Ok((tok, line))
    }
    fn expect(&mut self, word: &str) -> Result<usize, BvhError> {
        let (tok, line) = self.next()?;
        if tok != word {
            return Err(self.err(
                line,
                BvhErrorKind::Syntax(format!("expected {word}, found {tok:?}")),
            ));
        }
        Ok(line)
    }
    /// The rest of the current line (from the next token), consumed.
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        let Some((_, toks)) = self.lines.get(self.at.0) else {
            return Vec::new();
        };
        let rest = toks[self.at.1..].to_vec();
        self.at = (self.at.0 + 1, 0);
        rest
    }
    fn number(&mut self) -> Result<f64, BvhError> {
        let (tok, line) = self.next()?;
        parse_number(tok).map_err(|k| self.err(line, k))
    }
    fn vec3(&mut self) -> Result<Vec3, BvhError> {
        Ok(Vec3::new(self.number()?, self.number()?, self.number()?))
    }
}

fn parse_number(tok: &str) -> Result<f64, BvhErrorKind> {
    match tok.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(BvhErrorKind::NonFinite { text: tok.into() }),
        Err(_) => Err(BvhErrorKind::Syntax(format!("{tok:?} is not a number"))),
    }
}

impl Bvh {
    /// Reads and parses a BVH file (see the module docs for the format). O(file size).
    ///
    /// # Errors
    /// [`AnimError::File`] when the file cannot be read; [`AnimError::Bvh`] as [`Bvh::parse`].
    pub fn from_file(path: &Path) -> Result<Self, AnimError> {
        let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
        Ok(Self::parse(&text, path)?)
    }

    /// Parses BVH text; `path` only names the source in errors. O(text length).
    ///
    /// # Errors
    /// A [`BvhError`] with the 1-based line and its [`BvhErrorKind`]: a syntax error, a
    /// non-finite number, unbalanced braces, a frame count that the file does not hold.
    pub fn parse(text: &str, path: &Path) -> Result<Self, BvhError> {
        let all: Vec<(usize, Vec<&str>)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.split_whitespace().collect::<Vec<_>>()))
            .collect();
        let motion_at = all.iter().position(|(_, t)| t.first() == Some(&"MOTION"));
        let hierarchy_end = motion_at.unwrap_or(all.len());
        let mut c = Cursor {
            path,
            lines: all[..hierarchy_end]
                .iter()
                .filter(|(_, t)| !t.is_empty())
                .cloned()
                .collect(),
            at: (0, 0),
            end_line: motion_at.map_or(0, |m| all[m].0),
        };
        c.expect("HIERARCHY")?;
        let mut joints = Vec::new();
        let mut n_channels = 0usize;
        while let Some(tok) = c.peek() {
            match tok {
                "ROOT" => parse_joint(&mut c, None, &mut joints, &mut n_channels)?,
                "}" => return Err(c.err(c.line(), BvhErrorKind::UnbalancedBraces)),
                other => {
                    return Err(c.err(
                        c.line(),
                        BvhErrorKind::Syntax(format!("expected ROOT or MOTION, found {other:?}")),
                    ))
                }
            }
        }
        if joints.is_empty() {
            return Err(c.err(c.line(), BvhErrorKind::Syntax("no ROOT joint".into())));
        }
        let Some(m) = motion_at else {
            return Err(c.err(0, BvhErrorKind::Syntax("no MOTION section".into())));
        };
        // MOTION header.
        let mut rest = all[m + 1..].iter().filter(|(_, t)| !t.is_empty());
        let syntax = |line: usize, msg: &str| BvhError {
            path: path.to_path_buf(),
            line,
            kind: BvhErrorKind::Syntax(msg.into()),
        };
        let located = |line: usize, kind: BvhErrorKind| BvhError {
            path: path.to_path_buf(),
            line,
            kind,
        };
        let (frames_line, toks) = rest.next().ok_or_else(|| syntax(0, "missing Frames:"))?;
        let frames_line = *frames_line;
        let declared = match toks.as_slice() {
            ["Frames:", n] => n
                .parse::<usize>()
                .map_err(|_| syntax(frames_line, "Frames: needs a non-negative integer"))?,
            _ => return Err(syntax(frames_line, "expected `Frames: N`")),
        };
        let (time_line, toks) = rest
            .next()
            .ok_or_else(|| syntax(0, "missing Frame Time:"))?;
        let frame_time = match toks.as_slice() {
            ["Frame", "Time:", t] => parse_number(t).map_err(|k| located(*time_line, k))?,
            _ => return Err(syntax(*time_line, "expected `Frame Time: t`")),
        };
        if frame_time <= 0.0 {
            return Err(syntax(*time_line, "Frame Time: must be positive"));
        }
        // `Frames:` may lie: compare it with the lines that follow before reserving anything.
        let frame_lines = rest.clone().count();
        if declared > frame_lines {
            return Err(located(
                frames_line,
                BvhErrorKind::WrongFrameCount {
                    declared,
                    found: frame_lines,
                },
            ));
        }
        // Each value takes at least two bytes of the text (a digit and a separator).
        let mut values =
            Vec::with_capacity(declared.saturating_mul(n_channels).min(text.len() / 2 + 1));
        let mut found = 0usize;
        for (line, toks) in rest {
            if found == declared {
                return Err(located(
                    *line,
                    BvhErrorKind::WrongFrameCount {
                        declared,
                        found: declared + 1,
                    },
                ));
            }
            if toks.len() != n_channels {
                return Err(located(
                    *line,
                    BvhErrorKind::WrongValueCount {
                        expected: n_channels,
                        found: toks.len(),
                    },
                ));
            }
            for t in toks {
                values.push(parse_number(t).map_err(|k| located(*line, k))?);
            }
            found += 1;
        }
        if found != declared {
            return Err(located(
                frames_line,
                BvhErrorKind::WrongFrameCount { declared, found },
            ));
        }
        Ok(Self {
            joints,
            frame_time,
            n_channels,
            values,
        })
    }

    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.values.len().checked_div(self.n_channels).unwrap_or(0)
    }
    /// Total channel count (values per frame).
    pub fn n_channels(&self) -> usize {
        self.n_channels
    }
    /// The index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }
    /// The channel values of frame `f` (`f < n_frames`).
    ///
    /// # Errors
    /// [`AnimError::IndexOutOfRange`] when `f >= n_frames`.
    pub fn frame(&self, f: usize) -> Result<&[f64], AnimError> {
        if f >= self.n_frames() {
            return Err(AnimError::IndexOutOfRange {
                what: "BVH frame",
                index: f,
                count: self.n_frames(),
            });
        }
        Ok(&self.values[f * self.n_channels..(f + 1) * self.n_channels])
    }

    /// Each joint's local transform for channel `values` (one frame, or all zeros for the rest
    /// pose), file units. O(joints).
    pub fn local_transforms(&self, values: &[f64]) -> Vec<Isometry3<f64>> {
        self.joints
            .iter()
            .map(|j| {
                let mut t = j.offset;
                let mut r = UnitQuaternion::identity();
                for (k, ch) in j.channels.iter().enumerate() {
                    let x = values.get(j.first_channel + k).copied().unwrap_or(0.0);
                    let a = x.to_radians();
                    match ch {
                        Channel::Xposition => t.x += x,
                        Channel::Yposition => t.y += x,
                        Channel::Zposition => t.z += x,
                        Channel::Xrotation => {
                            r *= UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a)
                        }
                        Channel::Yrotation => {
                            r *= UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a)
                        }
                        Channel::Zrotation => {
                            r *= UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
                        }
                    }
                }
                Isometry3::from_parts(Translation3::from(t), r)
            })
            .collect()
    }

    /// Forward kinematics: every joint's global transform (joint frame to world, file units) for
    /// channel `values`. O(joints).
    pub fn global_transforms(&self, values: &[f64]) -> Vec<Isometry3<f64>> {
        let local = self.local_transforms(values);
        let mut global: Vec<Isometry3<f64>> = Vec::with_capacity(local.len());
        for (j, l) in self.joints.iter().zip(local) {
            // Parents precede children (file order), so `global[p]` exists.
            global.push(j.parent.map_or(l, |p| global[p] * l));
        }
        global
    }

    /// Forward kinematics of frame `f`.
    ///
    /// # Errors
    /// [`AnimError::IndexOutOfRange`] when `f >= n_frames`.
    pub fn frame_global_transforms(&self, f: usize) -> Result<Vec<Isometry3<f64>>, AnimError> {
        Ok(self.global_transforms(self.frame(f)?))
    }

    /// Forward kinematics of the rest pose (all channels zero).
    pub fn rest_global_transforms(&self) -> Vec<Isometry3<f64>> {
        self.global_transforms(&vec![0.0; self.n_channels])
    }
}

/// A `ROOT`/`JOINT` block being read.
struct OpenJoint {
    me: usize,
    name: String,
    line: usize,
    has_offset: bool,
    has_channels: bool,
}

/// Reads a `ROOT`/`JOINT` keyword, the joint's name and its `{`, and adds the joint.
fn open_joint(
    c: &mut Cursor<'_>,
    parent: Option<usize>,
    joints: &mut Vec<BvhJoint>,
    n_channels: usize,
) -> Result<OpenJoint, BvhError> {
    let (_, line) = c.next()?; // ROOT or JOINT
    let name_toks = c.rest_of_line();
    let (name_toks, brace_on_line) = match name_toks.split_last() {
        Some((&"{", rest)) => (rest, true),
        _ => (name_toks.as_slice(), false),
    };
    if name_toks.is_empty() {
        return Err(c.err(line, BvhErrorKind::Syntax("joint without a name".into())));
    }
    let name = name_toks.join(" ");
    if !brace_on_line {
        c.expect("{")?;
    }
    let me = joints.len();
    joints.push(BvhJoint {
        name: name.clone(),
        parent,
        offset: Vec3::zeros(),
        channels: Vec::new(),
        first_channel: n_channels,
        end_site: None,
        line,
    });
    Ok(OpenJoint {
        me,
        name,
        line,
        has_offset: false,
        has_channels: false,
    })
}

/// Parses one `ROOT` block with all the joints nested in it. The open blocks are kept on an
/// explicit stack, not the call stack, so any nesting depth the file holds parses in O(size).
fn parse_joint(
    c: &mut Cursor<'_>,
    parent: Option<usize>,
    joints: &mut Vec<BvhJoint>,
    n_channels: &mut usize,
) -> Result<(), BvhError> {
    let mut open = vec![open_joint(c, parent, joints, *n_channels)?];
    while let Some(top) = open.len().checked_sub(1) {
        let at = c.line();
        let Some(tok) = c.peek() else {
            // `MOTION` (or the end of the file) while this block is open.
            return Err(c.err(c.end_line, BvhErrorKind::UnbalancedBraces));
        };
        let block = &open[top];
        if !block.has_channels && matches!(tok, "JOINT" | "End" | "}") {
            return Err(c.err(
                block.line,
                BvhErrorKind::MissingChannels {
                    joint: block.name.clone(),
                },
            ));
        }
        let me = block.me;
        match tok {
            "OFFSET" => {
                c.next()?;
                joints[me].offset = c.vec3()?;
                open[top].has_offset = true;
            }
            "CHANNELS" => {
                c.next()?;
                let toks = c.rest_of_line();
                let Some((count, names)) = toks.split_first() else {
                    return Err(c.err(at, BvhErrorKind::Syntax("CHANNELS needs a count".into())));
                };
                let count: usize = count.parse().map_err(|_| {
                    c.err(
                        at,
                        BvhErrorKind::Syntax(format!("{count:?} is not a channel count")),
                    )
                })?;
                if names.len() != count {
                    return Err(c.err(
                        at,
                        BvhErrorKind::WrongValueCount {
                            expected: count,
                            found: names.len(),
                        },
                    ));
                }
                let mut channels = Vec::with_capacity(count);
                for n in names {
                    channels.push(Channel::parse(n).ok_or_else(|| {
                        c.err(
                            at,
                            BvhErrorKind::UnknownChannel {
                                name: n.to_string(),
                            },
                        )
                    })?);
                }
                *n_channels += count;
                joints[me].channels = channels;
                open[top].has_channels = true;
            }
            "JOINT" => {
                let child = open_joint(c, Some(me), joints, *n_channels)?;
                open.push(child);
            }
            "End" => {
                c.next()?;
                c.expect("Site")?;
                c.expect("{")?;
                c.expect("OFFSET")?;
                joints[me].end_site = Some(c.vec3()?);
                let (tok, l) = c.next()?;
                if tok != "}" {
                    return Err(c.err(
                        l,
                        BvhErrorKind::Syntax(format!(
                            "expected }} after End Site OFFSET, found {tok:?}"
                        )),
                    ));
                }
            }
            "}" => {
                c.next()?;
                if !open[top].has_offset {
                    return Err(c.err(
                        open[top].line,
                        BvhErrorKind::Syntax(format!("joint {} has no OFFSET", open[top].name)),
                    ));
                }
                open.pop();
            }
            other => {
                return Err(c.err(at, BvhErrorKind::Syntax(format!("unexpected {other:?}"))));
            }
        }
    }
    Ok(())
}
