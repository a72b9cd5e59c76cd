//! The process's allocator: mimalloc, asked for plain (unaligned) blocks whenever the
//! alignment a layout needs is one every mimalloc block has anyway.
//!
//! The `mimalloc` crate's `GlobalAlloc` sends every request through `mi_malloc_aligned`.
//! That entry only has a fast path for blocks of at most 1 KiB; a larger block whose size
//! class is not a power of two (a 1.5 KB response buffer, hyper's read buffer, a boxed
//! handler future) is then over-allocated by `alignment - 1` bytes and aligned by hand,
//! although an alignment of 8 is already guaranteed. Under callgrind that was 6-7 such
//! over-allocations per HTTP request and ~1.4 k instructions per `c2d` item in
//! `pulso batch` spent in the aligned entry points.
//!
//! Every mimalloc block is word aligned: block sizes are multiples of the word (8 bytes on
//! 64-bit targets; `mi_bin` rounds to words, and to 2 words below 64 bytes) and pages start
//! aligned. So a layout with `align <= WORD` is served by `mi_malloc` / `mi_zalloc` /
//! `mi_realloc`; a stricter one still by the aligned entries. Freeing is `mi_free` in both
//! cases (mimalloc finds the block from the pointer).

use std::alloc::{GlobalAlloc, Layout};
use std::ffi::c_void;

use libmimalloc_sys as mi;

/// The alignment every mimalloc block has: the machine word.
const WORD: usize = std::mem::size_of::<usize>();

/// mimalloc as the global allocator (see the module documentation).
pub struct Allocator;

// SAFETY: every method forwards to mimalloc, which returns blocks of at least the requested
// size, aligned to at least `WORD` bytes from the plain entries and to `layout.align()`
// from the aligned ones (chosen whenever `layout.align() > WORD`), or null on failure;
// `mi_free` and `mi_realloc*` accept any pointer mimalloc returned, whichever entry made it.
unsafe impl GlobalAlloc for Allocator {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: see the impl; `layout.size() > 0` is the caller's contract
        unsafe {
            if layout.align() <= WORD {
                mi::mi_malloc(layout.size()) as *mut u8
            } else {
                mi::mi_malloc_aligned(layout.size(), layout.align()) as *mut u8
            }
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as `alloc`
        unsafe {
            if layout.align() <= WORD {
                mi::mi_zalloc(layout.size()) as *mut u8
            } else {
                mi::mi_zalloc_aligned(layout.size(), layout.align()) as *mut u8
            }
        }
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, _layout: Layout) {
        // SAFETY: `ptr` came from this allocator (the caller's contract), i.e. from mimalloc
        unsafe { mi::mi_free(ptr as *mut c_void) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` came from mimalloc with `layout`; the new block keeps its alignment
        // (word alignment from `mi_realloc`, `layout.align()` from `mi_realloc_aligned`)
        unsafe {
            if layout.align() <= WORD {
                mi::mi_realloc(ptr as *mut c_void, new_size) as *mut u8
            } else {
                mi::mi_realloc_aligned(ptr as *mut c_void, new_size, layout.align()) as *mut u8
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Blocks of every size up to 300 bytes and of sizes around the class boundaries up to
    /// 64 KiB (mimalloc's fast path ends at 1 KiB), at alignments from 1 to 4 KiB, are
    /// aligned as asked, hold their bytes, keep them through growing and shrinking
    /// reallocations, and come back zeroed from `alloc_zeroed`.
    #[test]
    fn blocks_are_aligned_and_keep_their_bytes() {
        let a = Allocator;
        let mut sizes: Vec<usize> = (1..=300).collect();
        sizes.extend([
            511, 512, 513, 1000, 1023, 1024, 1025, 1500, 2049, 4095, 4096,
        ]);
        sizes.extend([6000, 8193, 12_345, 40_000, 65_536]);
        for align in [1usize, 2, 4, 8, 16, 32, 64, 128, 4096] {
            for &size in &sizes {
                let layout = Layout::from_size_align(size, align).unwrap();
                // SAFETY: size > 0; every block is freed with the layout it was made with
                unsafe {
                    let p = a.alloc(layout);
                    assert!(!p.is_null());
                    assert_eq!(p as usize % align, 0, "size {size} align {align}");
                    for i in 0..size {
                        *p.add(i) = (i % 251) as u8;
                    }
                    let grown = size * 3 + 7;
                    let q = a.realloc(p, layout, grown);
                    assert_eq!(q as usize % align, 0, "grown {grown} align {align}");
                    for i in 0..size {
                        assert_eq!(*q.add(i), (i % 251) as u8, "byte {i} after growing");
                    }
                    let shrunk = size.div_ceil(2);
                    let grown_layout = Layout::from_size_align(grown, align).unwrap();
                    let r = a.realloc(q, grown_layout, shrunk);
                    assert_eq!(r as usize % align, 0, "shrunk {shrunk} align {align}");
                    for i in 0..shrunk {
                        assert_eq!(*r.add(i), (i % 251) as u8, "byte {i} after shrinking");
                    }
                    a.dealloc(r, Layout::from_size_align(shrunk, align).unwrap());
                    let z = a.alloc_zeroed(layout);
                    assert_eq!(z as usize % align, 0, "zeroed size {size} align {align}");
                    assert!((0..size).all(|i| *z.add(i) == 0), "zeroed size {size}");
                    a.dealloc(z, layout);
                }
            }
        }
    }
}
