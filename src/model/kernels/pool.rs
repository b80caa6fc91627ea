//! Buffers kept from one training step for the next.
//!
//! A training step of the transformer stacks allocates the same large activation and gradient
//! buffers every time (a few hundred MB at batch 32 × 96), and freeing them returns them to the
//! system: the next step paid for page faults and zero-filling on each (about 10 % of a step,
//! issue 15). [`scratch`] hands out a kept buffer of the wanted length instead; its contents are
//! left from an earlier use, so it serves only outputs a kernel overwrites in full (every kernel
//! here documents whether it overwrites or accumulates). [`recycle`] keeps a buffer for later.

use std::sync::Mutex;

/// Buffers shorter than this are not kept (the allocator serves them well).
const MIN_LEN: usize = 4096;

/// Most buffers kept at once; the shortest go first beyond it.
const MAX_KEPT: usize = 256;

static FREE: Mutex<Vec<Vec<f32>>> = Mutex::new(Vec::new());

/// A buffer of `len` values with unspecified contents (values left from an earlier use, or
/// zeros): the smallest kept buffer that holds `len` without wasting more than half of itself,
/// else a new one.
pub fn scratch(len: usize) -> Vec<f32> {
    if len >= MIN_LEN {
        let mut free = FREE.lock().unwrap_or_else(|e| e.into_inner());
        let best = free
            .iter()
            .enumerate()
            .filter(|(_, v)| v.capacity() >= len && v.capacity() <= 2 * len)
            .min_by_key(|(_, v)| v.capacity())
            .map(|(i, _)| i);
        if let Some(i) = best {
            let mut v = free.swap_remove(i);
            drop(free);
            if v.len() >= len {
                v.truncate(len);
            } else {
                v.resize(len, 0.0);
            }
            return v;
        }
    }
    vec![0.0; len]
}

/// Keeps `buffer` for a later [`scratch`].
pub fn recycle(buffer: Vec<f32>) {
    if buffer.capacity() < MIN_LEN {
        return;
    }
    let mut free = FREE.lock().unwrap_or_else(|e| e.into_inner());
    free.push(buffer);
    if free.len() > MAX_KEPT {
        let shortest = free
            .iter()
            .enumerate()
            .min_by_key(|(_, v)| v.capacity())
            .map(|(i, _)| i)
            .expect("the pool is not empty");
        free.swap_remove(shortest);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kept_buffer_is_handed_out_again_at_the_length_asked_for() {
        let mut b = scratch(10_000);
        assert_eq!(b.len(), 10_000);
        b.fill(7.0);
        let at = b.as_ptr();
        recycle(b);
        // Other tests may take it meanwhile; when this one gets it back, it is that buffer.
        let again = scratch(9_000);
        assert_eq!(again.len(), 9_000);
        if again.as_ptr() == at {
            assert!(
                again.iter().all(|&v| v == 7.0),
                "its contents are left as they were"
            );
        }
        // That buffer is far too large for a request under half its size: whatever comes
        // back wastes at most half of itself.
        recycle(again);
        let small = scratch(4_200);
        assert_eq!(small.len(), 4_200);
        assert!(
            small.capacity() <= 2 * 4_200,
            "capacity {}",
            small.capacity()
        );
        assert_eq!(scratch(100).len(), 100);
    }
}
