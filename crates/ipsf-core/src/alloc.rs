//! A global allocator that backs large buffers with transparent huge pages.
//!
//! A 24 MP frame is about 100 MB per `f32` plane, and the first write to
//! every page of a fresh allocation is a page fault in which the kernel
//! clears the page. With 4 KiB pages that is about 25,000 faults per plane;
//! measured on the 2-core machine, faults and their bookkeeping were 30 % of
//! a 4096 x 4096 Wiener deblur's profile. Linux's transparent huge pages
//! (2 MiB) make it 512 times fewer faults, but most kernels give them only to
//! regions a process asks for (`/sys/kernel/mm/transparent_hugepage/enabled`
//! set to `madvise`). [`HugePages`] is the system allocator plus that
//! request, `madvise(MADV_HUGEPAGE)`, on the 2 MiB-aligned part of every
//! allocation of at least [`HUGE_MIN_BYTES`]; smaller ones, and other
//! platforms, are the system allocator's alone. The request is advice: where
//! the kernel has no huge page to give, it falls back to small pages, and
//! the memory behaves the same.
//!
//! The binaries install it with `#[global_allocator]`.

use std::alloc::{GlobalAlloc, Layout, System};

/// Allocations of at least this size (8 MiB, four huge pages) ask for huge
/// pages: below it the 2 MiB-aligned part is too small a share to matter.
pub const HUGE_MIN_BYTES: usize = 8 << 20;

/// Size of a transparent huge page on x86-64 and aarch64 Linux.
#[cfg(target_os = "linux")]
const HUGE_PAGE_BYTES: usize = 2 << 20;

/// The system allocator, asking for transparent huge pages for large
/// allocations (see the module docs).
#[derive(Clone, Copy, Debug, Default)]
pub struct HugePages;

/// Asks for huge pages on the 2 MiB-aligned part of `[ptr, ptr + size)`.
#[inline]
fn advise(ptr: *mut u8, size: usize) {
    #[cfg(target_os = "linux")]
    if size >= HUGE_MIN_BYTES && !ptr.is_null() {
        let start = (ptr as usize).next_multiple_of(HUGE_PAGE_BYTES);
        let end = (ptr as usize + size) & !(HUGE_PAGE_BYTES - 1);
        if end > start {
            // SAFETY: [start, end) lies inside the allocation just made;
            // MADV_HUGEPAGE changes no contents, only how the kernel backs
            // the pages, and its failure (an old kernel, THP off) is
            // harmless, so the result is ignored.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (ptr, size);
}

// SAFETY: every method forwards to `System` with the same arguments and
// returns its result; `advise` only gives the kernel advice about memory
// inside the block returned.
unsafe impl GlobalAlloc for HugePages {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        advise(p, layout.size());
        p
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        advise(p, layout.size());
        p
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if new_size > layout.size() {
            advise(p, new_size);
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Large and small blocks through the allocator keep their contents
    /// (the advice changes none) and zeroed ones are zero.
    #[test]
    fn blocks_keep_their_contents() {
        for &n in &[64usize, HUGE_MIN_BYTES, 3 * HUGE_MIN_BYTES + 12345] {
            let layout = Layout::from_size_align(n, 64).unwrap();
            unsafe {
                let z = HugePages.alloc_zeroed(layout);
                assert!(!z.is_null());
                let s = std::slice::from_raw_parts_mut(z, n);
                assert!(s.iter().all(|&b| b == 0));
                for (i, b) in s.iter_mut().enumerate() {
                    *b = (i % 251) as u8;
                }
                let g = HugePages.realloc(z, layout, 2 * n);
                let s = std::slice::from_raw_parts(g, n);
                assert!(s.iter().enumerate().all(|(i, &b)| b == (i % 251) as u8));
                HugePages.dealloc(g, Layout::from_size_align(2 * n, 64).unwrap());
            }
        }
    }
}
