//! The global allocator of the binary, the benches and the Python module: mimalloc, asked for
//! plain blocks wherever their alignment is enough.
//!
//! The solvers allocate many small vectors and matrices (≈ 1.8 million blocks in one planar
//! RRODM solve). mimalloc's own `GlobalAlloc` asks for every block through its aligned entry
//! point, whose fast path only takes a block when the page's free list is non-empty and falls to
//! an over-allocating path otherwise; every mimalloc block is at least 8-byte aligned, so a
//! request for alignment ≤ 8 (every `f64` vector and matrix, every dual number) is a plain
//! `mi_malloc`. Measured with callgrind on `examples/solve_rrodm.rs planar-rrodm`, one thread:
//! 1.090e9 instructions through mimalloc's `GlobalAlloc`, 1.035e9 through this one (mimalloc's
//! own functions 141.6 M → 83.4 M).

use core::alloc::{GlobalAlloc, Layout};
use core::ffi::c_void;
use libmimalloc_sys as mi;

/// Every block mimalloc returns is aligned to at least this (its smallest size class is one
/// pointer, and block sizes are multiples of it).
const PLAIN_ALIGN: usize = core::mem::size_of::<usize>();

/// mimalloc with plain allocation where the alignment allows (module doc).
pub struct Allocator;

// SAFETY: every block comes from mimalloc, aligned as the layout asks (plain blocks only where
// `layout.align() ≤ PLAIN_ALIGN`, which every mimalloc block meets), and is freed by `mi_free`,
// which takes blocks from both entry points.
unsafe impl GlobalAlloc for Allocator {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: mimalloc's allocation functions take any size and a power-of-two alignment.
        unsafe {
            if layout.align() <= PLAIN_ALIGN {
                mi::mi_malloc(layout.size()) as *mut u8
            } else {
                mi::mi_malloc_aligned(layout.size(), layout.align()) as *mut u8
            }
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as in `alloc`.
        unsafe {
            if layout.align() <= PLAIN_ALIGN {
                mi::mi_zalloc(layout.size()) as *mut u8
            } else {
                mi::mi_zalloc_aligned(layout.size(), layout.align()) as *mut u8
            }
        }
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, _layout: Layout) {
        // SAFETY: `ptr` came from this allocator, so from mimalloc.
        unsafe { mi::mi_free(ptr as *mut c_void) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` came from this allocator with `layout`; the new block keeps its alignment.
        unsafe {
            if layout.align() <= PLAIN_ALIGN {
                mi::mi_realloc(ptr as *mut c_void, new_size) as *mut u8
            } else {
                mi::mi_realloc_aligned(ptr as *mut c_void, new_size, layout.align()) as *mut u8
            }
        }
    }
}

/// mimalloc's `mi_option_purge_delay`, the milliseconds after which it gives freed memory back
/// to the OS (−1: never), its place in `mi_option_e` of the bundled mimalloc 3.3.
const MI_OPTION_PURGE_DELAY: core::ffi::c_int = 15;

unsafe extern "C" {
    fn mi_option_set(option: core::ffi::c_int, value: core::ffi::c_long);
    fn mi_option_get(option: core::ffi::c_int) -> core::ffi::c_long;
}

/// Keeps the memory of freed blocks in the process for reuse instead of giving it back to the OS
/// (mimalloc's purge): the binary, the batch bench and the kernel's example call it first. Batch
/// after batch frees and makes outputs of megabytes (9.4 MB for 131 072 records), and purged
/// memory is faulted in and zeroed afresh when it is used again: in 1 s of planar3's batches
/// of 131 072 on one thread mimalloc purged 39.3 MiB in 20 purges (its statistics), none with
/// this, and planar3 took 1.167× its share of the FMA peak (median of 10 alternating 1.5 s runs
/// of the kernel's example, 0.90–1.42×). The resident memory stays at its peak until the process
/// ends; the Python module leaves the default, so that a long-lived interpreter gets memory back.
pub fn keep_freed_memory() {
    // SAFETY: setting an option is allowed at any time, from any thread.
    unsafe { mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

/// mimalloc's purge delay (ms; −1: never), see [`keep_freed_memory`].
pub fn purge_delay() -> i64 {
    // SAFETY: reading an option is allowed at any time, from any thread.
    unsafe { mi_option_get(MI_OPTION_PURGE_DELAY) as i64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Blocks of every small size and alignment come back aligned as asked, zeroed where asked,
    /// and keep their contents through a reallocation.
    #[test]
    fn blocks_are_aligned_as_asked_and_keep_their_contents() {
        let a = Allocator;
        for align in [1, 2, 4, 8, 16, 32, 64, 4096] {
            for size in [1, 7, 8, 24, 72, 80, 200, 5000] {
                let layout = Layout::from_size_align(size, align).unwrap();
                // SAFETY: non-zero sizes, the blocks used only within their size and freed once.
                unsafe {
                    let z = a.alloc_zeroed(layout);
                    assert!(!z.is_null() && (z as usize).is_multiple_of(align), "zeroed {size} at {align}");
                    assert!((0..size).all(|i| *z.add(i) == 0));
                    a.dealloc(z, layout);
                    let p = a.alloc(layout);
                    assert!(!p.is_null() && (p as usize).is_multiple_of(align), "{size} at {align}");
                    for i in 0..size {
                        *p.add(i) = (i % 251) as u8;
                    }
                    let q = a.realloc(p, layout, 3 * size);
                    assert!(!q.is_null() && (q as usize).is_multiple_of(align), "realloc {size} at {align}");
                    assert!((0..size).all(|i| *q.add(i) == (i % 251) as u8));
                    a.dealloc(q, Layout::from_size_align(3 * size, align).unwrap());
                }
            }
        }
    }

    /// The option's place in mimalloc's table: before it is set, it holds the purge delay's
    /// documented default (1000 ms, mimalloc 3.3's options.c; no other option defaults to it),
    /// unless the environment set it; after, −1.
    #[test]
    fn keep_freed_memory_sets_the_purge_delay() {
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() && purge_delay() != -1 {
            assert_eq!(purge_delay(), 1000, "mi_option_purge_delay's default");
        }
        keep_freed_memory();
        assert_eq!(purge_delay(), -1);
    }
}
