//! Typed element ids and per-element containers.
//!
//! Every mesh element has its own id type, a `u32` newtype, so that a vertex id can never be passed
//! where a face id is expected. Ids are 0-based and dense: `VertexId(0)..VertexId(n)`. They print as
//! `v12`, `h7`, `e3`, `f9`. Half-edges are allocated in pairs: the twin of `h` is `h ^ 1` and its
//! edge is `h / 2`.

use std::fmt;
use std::ops::{Index, IndexMut};

macro_rules! element_id {
    ($(#[$doc:meta])* $name:ident, $prefix:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, serde::Serialize, serde::Deserialize)]
        #[serde(transparent)]
        #[repr(transparent)]
        pub struct $name(pub u32);

        impl $name {
            /// The id as a `usize`, for indexing slices.
            #[inline(always)]
            pub const fn idx(self) -> usize {
                self.0 as usize
            }

            /// The id of the element at position `i`.
            ///
            /// Callers guarantee `i < u32::MAX`; meshes refuse more elements than that when built.
            #[inline(always)]
            pub const fn from_idx(i: usize) -> Self {
                Self(i as u32)
            }
        }

        impl fmt::Debug for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($prefix, "{}"), self.0)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($prefix, "{}"), self.0)
            }
        }
    };
}

element_id!(
    /// A vertex of a mesh.
    VertexId,
    "v"
);
element_id!(
    /// A directed half-edge; `h` and `h.twin()` run in opposite directions along one edge.
    HalfedgeId,
    "h"
);
element_id!(
    /// An undirected edge, made of half-edges `2e` and `2e + 1`.
    EdgeId,
    "e"
);
element_id!(
    /// A triangle of a mesh.
    FaceId,
    "f"
);

impl HalfedgeId {
    /// The opposite half-edge of the same edge.
    #[inline(always)]
    pub const fn twin(self) -> Self {
        Self(self.0 ^ 1)
    }

    /// The edge this half-edge belongs to.
    #[inline(always)]
    pub const fn edge(self) -> EdgeId {
        EdgeId(self.0 >> 1)
    }
}

impl EdgeId {
    /// The first half-edge of the edge (`2e`); its twin is `2e + 1`.
    #[inline(always)]
    pub const fn halfedge(self) -> HalfedgeId {
        HalfedgeId(self.0 << 1)
    }
}

macro_rules! element_data {
    ($(#[$doc:meta])* $name:ident, $id:ident) => {
        $(#[$doc])*
        #[derive(Clone, Debug, PartialEq, Eq, Default)]
        pub struct $name<T>(pub Vec<T>);

        impl<T> $name<T> {
            /// Wraps a vector whose `i`-th entry belongs to element `i`.
            pub fn new(values: Vec<T>) -> Self {
                Self(values)
            }
            /// Number of entries.
            pub fn len(&self) -> usize {
                self.0.len()
            }
            /// True when there are no entries.
            pub fn is_empty(&self) -> bool {
                self.0.is_empty()
            }
            /// The entries as a slice indexed by `id.idx()`, for bulk math.
            pub fn as_slice(&self) -> &[T] {
                &self.0
            }
            /// The entries as a mutable slice.
            pub fn as_mut_slice(&mut self) -> &mut [T] {
                &mut self.0
            }
            /// Unwraps the vector.
            pub fn into_inner(self) -> Vec<T> {
                self.0
            }
            /// Iterates over `(id, value)` pairs.
            pub fn iter(&self) -> impl ExactSizeIterator<Item = ($id, &T)> + '_ {
                self.0.iter().enumerate().map(|(i, v)| ($id::from_idx(i), v))
            }
        }

        impl<T> Index<$id> for $name<T> {
            type Output = T;
            #[inline(always)]
            fn index(&self, id: $id) -> &T {
                &self.0[id.idx()]
            }
        }

        impl<T> IndexMut<$id> for $name<T> {
            #[inline(always)]
            fn index_mut(&mut self, id: $id) -> &mut T {
                &mut self.0[id.idx()]
            }
        }
    };
}

element_data!(
    /// One value per vertex, indexed by [`VertexId`].
    VertexData,
    VertexId
);
element_data!(
    /// One value per face, indexed by [`FaceId`].
    FaceData,
    FaceId
);
element_data!(
    /// One value per edge, indexed by [`EdgeId`].
    EdgeData,
    EdgeId
);
