//! Large, read-only traversal arrays in transparent huge pages (Linux).
//!
//! A million-triangle BVH spans about 60 MB: some 15 000 pages of 4 KiB,
//! far more than the processor's TLB maps, so nearly every node and
//! triangle block a ray touches first waits for a page walk. Backed by
//! 2-MiB pages (as Embree allocates its BVH), the same array needs about
//! 30 TLB entries. [`PageArray`] holds such an array in its own anonymous
//! mapping advised with `MADV_HUGEPAGE` before it is written, so the kernel
//! can fault it in as huge pages (this works when
//! `/sys/kernel/mm/transparent_hugepage/enabled` is `always` or `madvise`,
//! the usual defaults; with `never` the mapping stays in small pages and
//! only loses the advice).
//!
//! Small arrays (below [`MIN_BYTES`]), other systems, and a failed mapping
//! fall back to an ordinary `Vec`: the choice changes the speed, never the
//! contents.

use std::ops::Deref;

/// Arrays shorter than this stay in the heap: they would not fill one
/// huge page after alignment.
pub(crate) const MIN_BYTES: usize = 4 << 20;

/// A fixed-length array of `T` (plain data), possibly in huge pages.
/// Three words, like a `Vec`.
pub(crate) struct PageArray<T: Copy> {
    /// First element: of the mapping, or of a leaked `Box<[T]>`.
    ptr: std::ptr::NonNull<T>,
    len: usize,
    /// Bytes mapped; 0 when the elements are a `Box<[T]>` on the heap.
    mapped: usize,
}

// SAFETY: a `PageArray` owns its elements exactly like a `Vec<T>` (the raw
// pointer is into memory only it owns, never aliased mutably after
// construction), so it is as thread-safe as `T` itself.
#[allow(unsafe_code)]
unsafe impl<T: Copy + Send> Send for PageArray<T> {}
#[allow(unsafe_code)]
unsafe impl<T: Copy + Sync> Sync for PageArray<T> {}

impl<T: Copy> PageArray<T> {
    /// The elements of `v`, copied into huge-page-advised memory when the
    /// array is large enough (else `v` itself, without a copy).
    pub(crate) fn new(v: Vec<T>) -> PageArray<T> {
        let bytes = std::mem::size_of_val(v.as_slice());
        if bytes >= MIN_BYTES {
            if let Some(a) = Self::mapped_copy(&v) {
                return a;
            }
        }
        Self::heap(v)
    }

    fn heap(v: Vec<T>) -> PageArray<T> {
        let len = v.len();
        // Owned again, and freed, by `drop`.
        let ptr = std::ptr::NonNull::from(Box::leak(v.into_boxed_slice())).cast::<T>();
        PageArray { ptr, len, mapped: 0 }
    }

    /// Copies `v` into a fresh anonymous mapping advised for huge pages.
    #[cfg(target_os = "linux")]
    #[allow(unsafe_code)]
    fn mapped_copy(v: &[T]) -> Option<PageArray<T>> {
        const HUGE: usize = 2 << 20;
        if std::mem::align_of::<T>() > 4096 {
            return None;
        }
        let bytes = std::mem::size_of_val(v).checked_add(HUGE - 1)? & !(HUGE - 1);
        // SAFETY: a fresh private anonymous mapping (no address hint, no
        // file); the result is checked for failure before use.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                bytes,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return None;
        }
        // Only the 2-MiB-aligned part of the mapping can be huge pages; the
        // advice is a hint (an error only means small pages).
        let start = p as usize;
        let lo = (start + HUGE - 1) & !(HUGE - 1);
        let hi = (start + bytes) & !(HUGE - 1);
        if hi > lo {
            // SAFETY: `[lo, hi)` lies inside the mapping just created, which
            // nothing else references; the advice does not change contents.
            unsafe { libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE) };
        }
        let ptr = p.cast::<T>();
        // SAFETY: the mapping is page aligned (so aligned for `T`, checked
        // above), at least `size_of_val(v)` bytes, writable, and disjoint
        // from `v`.
        unsafe { std::ptr::copy_nonoverlapping(v.as_ptr(), ptr, v.len()) };
        Some(PageArray { ptr: std::ptr::NonNull::new(ptr)?, len: v.len(), mapped: bytes })
    }

    #[cfg(not(target_os = "linux"))]
    fn mapped_copy(_v: &[T]) -> Option<PageArray<T>> {
        None
    }

    /// True when the elements are in their own huge-page-advised mapping.
    #[cfg(test)]
    pub(crate) fn is_mapped(&self) -> bool {
        self.mapped > 0
    }
}

impl<T: Copy> Deref for PageArray<T> {
    type Target = [T];
    #[inline(always)]
    #[allow(unsafe_code)]
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` points at `len` initialised elements owned by `self`
        // (in the mapping or the leaked box), which live until `drop`.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> Drop for PageArray<T> {
    #[allow(unsafe_code)]
    fn drop(&mut self) {
        if self.mapped == 0 {
            // SAFETY: `heap` leaked exactly this box (pointer and length),
            // and it is reclaimed once, here.
            drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(self.ptr.as_ptr(), self.len)) });
            return;
        }
        #[cfg(target_os = "linux")]
        // SAFETY: unmaps exactly the mapping `mapped_copy` created, once;
        // `T: Copy` needs no destructor.
        unsafe {
            libc::munmap(self.ptr.as_ptr().cast(), self.mapped)
        };
    }
}

impl<T: Copy> Clone for PageArray<T> {
    fn clone(&self) -> PageArray<T> {
        PageArray::new(self.to_vec())
    }
}

impl<T: Copy + std::fmt::Debug> std::fmt::Debug for PageArray<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_arrays_stay_on_the_heap() {
        let a = PageArray::new(vec![1u32, 2, 3]);
        assert!(!a.is_mapped());
        assert_eq!(&a[..], &[1, 2, 3]);
        let e = PageArray::<u64>::new(Vec::new());
        assert!(e.is_empty());
    }

    #[test]
    fn large_arrays_are_mapped_and_keep_their_contents() {
        let n = MIN_BYTES / 4 + 12345;
        let v: Vec<u32> = (0..n as u32).map(|i| i.wrapping_mul(2_654_435_761)).collect();
        let a = PageArray::new(v.clone());
        #[cfg(target_os = "linux")]
        assert!(a.is_mapped());
        assert_eq!(&a[..], &v[..]);
        let b = a.clone();
        drop(a);
        assert_eq!(&b[..], &v[..]);
    }
}
