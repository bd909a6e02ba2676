//! Elimination orders remembered by pattern: a second analysis of a matrix with the same sparsity
//! pattern (a template and its fits, the frames of an animation, the cloths of a batch) takes the
//! AMD order computed for the first instead of ordering again. The patterns are compared in full,
//! so a hit is always the order AMD would give; a few recent patterns are kept (least recently used
//! first out), none larger than [`MAX_ENTRIES`] entries.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use faer::sparse::SymbolicSparseColMatRef;

/// Patterns kept.
const CAPACITY: usize = 8;
/// Patterns with more stored entries than this are ordered every time (not kept).
pub const MAX_ENTRIES: usize = 20_000_000;

/// One remembered pattern and its order.
struct Entry {
    hash: u64,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    order: Arc<Vec<usize>>,
}

static CACHE: Mutex<Vec<Entry>> = Mutex::new(Vec::new());
static ORDERINGS: AtomicUsize = AtomicUsize::new(0);

/// How many AMD orderings darts has computed in this process (a cached order is not counted):
/// what a second analysis of a known pattern saves shows here.
pub fn orderings_computed() -> usize {
    ORDERINGS.load(Ordering::Relaxed)
}

fn pattern_hash(col_ptr: &[usize], row_idx: &[usize]) -> u64 {
    let mut h = DefaultHasher::new();
    col_ptr.hash(&mut h);
    row_idx.hash(&mut h);
    h.finish()
}

/// The order of `lower`'s pattern: the remembered one, or `compute()`'s (then remembered).
///
/// # Errors
/// `compute`'s.
pub(super) fn order_of<E>(
    lower: SymbolicSparseColMatRef<'_, usize>,
    compute: impl FnOnce() -> Result<Vec<usize>, E>,
) -> Result<Arc<Vec<usize>>, E> {
    let (col_ptr, row_idx) = (lower.col_ptr(), lower.row_idx());
    // A pattern without explicit column ends is compared on its column starts and rows alone;
    // patterns with them (not made by darts) are not kept.
    let keep = lower.col_nnz().is_none() && row_idx.len() <= MAX_ENTRIES;
    let hash = pattern_hash(col_ptr, row_idx);
    if keep {
        let mut cache = CACHE.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(k) = cache
            .iter()
            .position(|e| e.hash == hash && e.col_ptr == col_ptr && e.row_idx == row_idx)
        {
            let entry = cache.remove(k);
            let order = Arc::clone(&entry.order);
            cache.push(entry);
            return Ok(order);
        }
    }
    ORDERINGS.fetch_add(1, Ordering::Relaxed);
    let order = Arc::new(compute()?);
    if keep {
        let mut cache = CACHE.lock().unwrap_or_else(PoisonError::into_inner);
        if cache.len() == CAPACITY {
            cache.remove(0);
        }
        cache.push(Entry {
            hash,
            col_ptr: col_ptr.to_vec(),
            row_idx: row_idx.to_vec(),
            order: Arc::clone(&order),
        });
    }
    Ok(order)
}
