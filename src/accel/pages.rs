//! Large BVH arrays in transparent huge pages (Linux).
//!
//! A million-triangle BVH spans about 60 MB: some 15 000 pages of 4 KiB,
//! far more than the processor's TLB maps, so nearly every node and
//! triangle block a ray touches first waits for a page walk; and building
//! it faults in each of those pages, and those of the build's own arrays,
//! one at a time (tens of thousands of page faults, a third of the build's
//! time on this machine). Backed by 2-MiB pages (as Embree allocates its
//! BVH), an array needs 512 times fewer TLB entries and page faults.
//!
//! [`PageVec`] is a vector of plain data that, once its capacity reaches
//! [`MIN_BYTES`], lives in its own anonymous mapping advised with
//! `MADV_HUGEPAGE` before anything is written to it, so the kernel can fault
//! it in as huge pages. This works when
//! `/sys/kernel/mm/transparent_hugepage/enabled` is `always` or `madvise`
//! (the usual defaults); with `never` the mapping simply stays in small
//! pages. Smaller vectors, other systems and a failed mapping use the heap,
//! as a `Vec`: the choice changes the speed, never the contents.

use std::ops::{Deref, DerefMut};
use std::ptr::NonNull;

/// Capacities below this stay in the heap: after alignment they would not
/// fill one huge page.
pub(crate) const MIN_BYTES: usize = 4 << 20;

/// Huge page size on x86-64 and the usual aarch64 configurations.
#[cfg(target_os = "linux")]
const HUGE: usize = 2 << 20;

/// Plain data for which all-zero bytes are a valid value
/// ([`PageVec::zeroed`] relies on it).
///
/// # Safety
/// Every field of the type must be valid as all-zero bytes (integers,
/// floats, arrays and structs of them; no references, `NonNull`, enums
/// without a zero variant).
#[allow(unsafe_code)]
pub(crate) unsafe trait Zeroable: Copy {}

/// A growable array of `T` (plain data), in huge pages when large.
pub(crate) struct PageVec<T: Copy> {
    /// First element: of the mapping, or of a `Vec`'s heap buffer.
    ptr: NonNull<T>,
    len: usize,
    cap: usize,
    /// Bytes mapped; 0 when the buffer is a `Vec`'s (`ptr`, `len`, `cap`).
    mapped: usize,
}

// SAFETY: a `PageVec` owns its buffer exactly like a `Vec<T>` (the pointer
// is into memory only it owns), so it is as thread-safe as `T` itself.
#[allow(unsafe_code)]
unsafe impl<T: Copy + Send> Send for PageVec<T> {}
#[allow(unsafe_code)]
unsafe impl<T: Copy + Sync> Sync for PageVec<T> {}

impl<T: Copy> PageVec<T> {
    /// An empty vector with room for `cap` elements: mapped when they need
    /// at least [`MIN_BYTES`]. An untouched mapping costs no memory, so an
    /// upper bound is a fine capacity. Where no mapping can be made (other
    /// systems, strict overcommit), a large vector starts empty on the heap
    /// and grows as it is filled, so an upper bound reserves nothing there.
    pub(crate) fn with_capacity(cap: usize) -> PageVec<T> {
        let bytes = cap.saturating_mul(std::mem::size_of::<T>());
        if bytes >= MIN_BYTES {
            return Self::map(cap).unwrap_or_else(|| Self::from_heap(Vec::new()));
        }
        Self::from_heap(Vec::with_capacity(cap))
    }

    /// [`PageVec::with_capacity`] for `cap` elements, in a mapping of at
    /// least `room` bytes when one that large can be made, so that a later
    /// [`PageVec::recycle`] can reuse its pages for an array of that size
    /// (the room beyond what is written is address space only). Below
    /// [`MIN_BYTES`] or where no mapping can be made, the room is not
    /// reserved: only mappings are recycled.
    pub(crate) fn with_capacity_and_room(cap: usize, room: usize) -> PageVec<T> {
        let wanted = cap.max(room.div_ceil(std::mem::size_of::<T>().max(1)));
        if wanted.saturating_mul(std::mem::size_of::<T>()) >= MIN_BYTES {
            if let Some(m) = Self::map(wanted) {
                return m;
            }
        }
        Self::with_capacity(cap)
    }

    /// `n` elements of all-zero bytes. A fresh mapping is zero-filled by the
    /// kernel, so this writes nothing there and touches no page: the
    /// untouched parts of an upper-bound-sized array cost address space
    /// only (the builder's node arrays, written at places chosen in
    /// advance, see `build::Out`). On the heap the buffer comes from
    /// `alloc_zeroed` (calloc), which leaves large blocks to the kernel's
    /// zero pages too.
    pub(crate) fn zeroed(n: usize) -> PageVec<T>
    where
        T: Zeroable,
    {
        if n.saturating_mul(std::mem::size_of::<T>()) >= MIN_BYTES {
            if let Some(mut v) = Self::map(n) {
                // SAFETY: `map` gives room for `n` in a fresh private
                // anonymous mapping, which reads as zero bytes until
                // written, and `T: Zeroable` says those are a valid `T`.
                #[allow(unsafe_code)]
                unsafe {
                    v.set_len(n)
                };
                return v;
            }
        }
        if n == 0 {
            return Self::from_heap(Vec::new());
        }
        let layout = std::alloc::Layout::array::<T>(n).expect("array size overflows");
        // SAFETY: `layout` has a non-zero size unless `T` is zero-sized
        // (then a dangling pointer is a valid buffer); the allocation is
        // checked, zero-filled, of `n` elements of `T`'s layout, so it is
        // the buffer of a `Vec<T>` of length and capacity `n`, each element
        // a valid `T` (`T: Zeroable`).
        #[allow(unsafe_code)]
        let v = unsafe {
            let p = if layout.size() == 0 {
                std::ptr::NonNull::<T>::dangling().as_ptr()
            } else {
                let p = std::alloc::alloc_zeroed(layout).cast::<T>();
                if p.is_null() {
                    std::alloc::handle_alloc_error(layout);
                }
                p
            };
            Vec::from_raw_parts(p, n, n)
        };
        Self::from_heap(v)
    }

    /// Shortens the vector to `n` elements (no effect when it is not longer).
    pub(crate) fn truncate(&mut self, n: usize) {
        self.len = self.len.min(n);
    }

    /// The elements of `v`: moved into a mapping when large, else kept in
    /// `v`'s own buffer.
    pub(crate) fn from_vec(v: Vec<T>) -> PageVec<T> {
        if std::mem::size_of_val(v.as_slice()) >= MIN_BYTES {
            let mut m = Self::with_capacity(v.len());
            if m.is_mapped() {
                m.extend_from_slice(&v);
                return m;
            }
        }
        Self::from_heap(v)
    }

    fn from_heap(v: Vec<T>) -> PageVec<T> {
        let mut v = std::mem::ManuallyDrop::new(v);
        let (len, cap) = (v.len(), v.capacity());
        // The buffer's start (dangling but aligned when unallocated).
        let ptr = NonNull::from(v.as_mut_slice()).cast::<T>();
        PageVec { ptr, len, cap, mapped: 0 }
    }

    /// `n` elements, each `init` changed in place by `f(i, &mut element)`,
    /// computed and written in parallel (rayon, in chunks): each page is
    /// first touched, and so faulted in, by the thread that fills it, and no
    /// element is copied once made. The same contents as a sequential loop.
    pub(crate) fn par_fill(n: usize, init: T, f: impl Fn(usize, &mut T) + Sync) -> PageVec<T>
    where
        T: Send + Sync,
    {
        Self::with_capacity(n).par_fill_in(n, init, f)
    }

    /// [`PageVec::par_fill`] into this empty vector's buffer when it has
    /// room for `n` (a [`PageVec::recycle`]d mapping, whose pages are
    /// already faulted in), else into a fresh one.
    pub(crate) fn par_fill_in(self, n: usize, init: T, f: impl Fn(usize, &mut T) + Sync) -> PageVec<T>
    where
        T: Send + Sync,
    {
        use rayon::prelude::*;
        const CHUNK: usize = 4096;
        assert!(self.is_empty(), "par_fill_in on a vector with elements");
        let mut v = if self.cap >= n { self } else { Self::with_capacity(n) };
        if v.cap < n {
            // A large vector without a mapping starts empty on the heap.
            for i in 0..n {
                v.push(init);
                f(i, &mut v[i]);
            }
            return v;
        }
        let room = v.spare(n);
        room.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
            for (k, slot) in chunk.iter_mut().enumerate() {
                f(c * CHUNK + k, slot.write(init));
            }
        });
        // SAFETY: `n <= cap`, and every one of the first `n` slots was
        // written above (the chunks cover `0..n`; a panic in `f` would
        // have propagated before this line).
        #[allow(unsafe_code)]
        unsafe {
            v.set_len(n)
        };
        v
    }

    /// This empty vector (or a fresh one when it has no room for `n`)
    /// filled chunk by chunk, in parallel: chunk `c` is slots
    /// `c * chunk ..` (at most `chunk` of the `n`), `f(c, out)` pushes at
    /// most that many elements into `out`, and the chunks' elements are then
    /// moved together in chunk order. So the contents depend on `chunk`,
    /// never on the thread count, each slot is written once before the
    /// moves, and each page is first touched by the thread that fills it
    /// (the moves are the only copies, of at most the whole vector, on one
    /// thread).
    pub(crate) fn par_fill_chunks(
        self,
        n: usize,
        chunk: usize,
        f: impl Fn(usize, &mut ChunkOut<T>) + Sync,
    ) -> PageVec<T>
    where
        T: Send + Sync,
    {
        use rayon::prelude::*;
        assert!(self.is_empty() && chunk > 0, "par_fill_chunks on a vector with elements");
        let mut v = if self.cap >= n { self } else { Self::with_capacity(n) };
        if v.cap < n {
            // A large vector without a mapping starts empty on the heap.
            for c in 0..n.div_ceil(chunk) {
                v.extend_from_slice(&fill_vec(chunk.min(n - c * chunk), |out| f(c, out)));
            }
            return v;
        }
        let room = v.spare(n);
        let lens: Vec<usize> = room
            .par_chunks_mut(chunk)
            .enumerate()
            .map(|(c, slots)| {
                let mut out = ChunkOut { slots, len: 0 };
                f(c, &mut out);
                out.len
            })
            .collect();
        let base = v.ptr.as_ptr();
        let mut end = 0;
        for (c, &k) in lens.iter().enumerate() {
            let start = c * chunk;
            if start != end {
                // SAFETY: `start + k <= n <= cap` and `end <= start`, so
                // both ranges lie in the buffer; the `k` source elements
                // were written by chunk `c`'s `ChunkOut` (its first `k`
                // slots); `ptr::copy` allows the ranges to overlap.
                #[allow(unsafe_code)]
                unsafe {
                    std::ptr::copy(base.add(start), base.add(end), k)
                };
            }
            end += k;
        }
        // SAFETY: `end <= n <= cap`, and the first `end` slots hold the
        // chunks' elements, moved there just above.
        #[allow(unsafe_code)]
        unsafe {
            v.set_len(end)
        };
        v
    }

    /// The first `n` slots of an empty vector's buffer (`n <= cap`), to
    /// be written before [`PageVec::set_len`].
    #[allow(unsafe_code)]
    fn spare(&mut self, n: usize) -> &mut [std::mem::MaybeUninit<T>] {
        assert!(self.len == 0 && n <= self.cap);
        // SAFETY: the buffer has room for `cap >= n` elements owned by
        // `self` (borrowed mutably here); `MaybeUninit` needs no
        // initialisation.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr().cast(), n) }
    }

    /// Sets the length.
    ///
    /// # Safety
    /// `n <= cap`, and the first `n` elements are initialised.
    #[allow(unsafe_code)]
    unsafe fn set_len(&mut self, n: usize) {
        debug_assert!(n <= self.cap);
        self.len = n;
    }

    /// Takes the heap `Vec` out (`mapped == 0`), leaving an empty vector.
    fn take_heap(&mut self) -> Vec<T> {
        std::mem::replace(self, Self::from_heap(Vec::new())).into_heap()
    }

    /// The heap `Vec` this vector's buffer belongs to (`mapped == 0`).
    #[allow(unsafe_code)]
    fn into_heap(self) -> Vec<T> {
        debug_assert!(!self.is_mapped());
        let me = std::mem::ManuallyDrop::new(self);
        // SAFETY: `ptr`, `len` and `cap` are the raw parts `from_heap` took
        // from a `Vec<T>` (or later `Vec` operations on them), reclaimed once.
        unsafe { Vec::from_raw_parts(me.ptr.as_ptr(), me.len, me.cap) }
    }

    /// An empty mapping for `cap` elements, advised for huge pages.
    #[cfg(target_os = "linux")]
    #[allow(unsafe_code)]
    fn map(cap: usize) -> Option<PageVec<T>> {
        if std::mem::align_of::<T>() > 4096 || std::mem::size_of::<T>() == 0 {
            return None;
        }
        #[cfg(test)]
        if tests::NO_MAP.with(|f| f.get()) {
            return None;
        }
        let bytes = cap.checked_mul(std::mem::size_of::<T>())?.checked_add(HUGE - 1)? & !(HUGE - 1);
        // SAFETY: a fresh private anonymous mapping (no address hint, no
        // file), not counted against overcommit until touched; checked for
        // failure before use.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                bytes,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS | libc::MAP_NORESERVE,
                -1,
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return None;
        }
        // Only the 2-MiB-aligned part of the mapping can be huge pages. The
        // advice is a hint: an error only means small pages.
        let start = p as usize;
        let (lo, hi) = ((start + HUGE - 1) & !(HUGE - 1), (start + bytes) & !(HUGE - 1));
        if hi > lo {
            // SAFETY: `[lo, hi)` lies inside the mapping just created, which
            // nothing else references; the advice does not change contents.
            unsafe { libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE) };
        }
        // The mapping is page aligned, so aligned for `T` (checked above).
        Some(PageVec { ptr: NonNull::new(p.cast::<T>())?, len: 0, cap, mapped: bytes })
    }

    #[cfg(not(target_os = "linux"))]
    fn map(_cap: usize) -> Option<PageVec<T>> {
        None
    }

    /// The buffer of this vector, emptied, as room for at least `cap`
    /// elements of `U`, when it is a mapping large enough: the pages
    /// already written stay mapped, so filling them again costs no page
    /// faults and no kernel zeroing (the builder's references, dead once the
    /// tree is built, become the leaf blocks). Otherwise this vector is
    /// freed and a fresh one made ([`PageVec::with_capacity`]).
    pub(crate) fn recycle<U: Copy>(self, cap: usize) -> PageVec<U> {
        let fits = self.is_mapped()
            && std::mem::size_of::<U>() != 0
            && std::mem::align_of::<U>() <= 4096
            && cap.checked_mul(std::mem::size_of::<U>()).is_some_and(|b| b <= self.mapped);
        if !fits {
            drop(self);
            return PageVec::with_capacity(cap);
        }
        let me = std::mem::ManuallyDrop::new(self);
        // The mapping's start is page aligned, so aligned for `U` (checked
        // above); `len` 0 exposes none of the old bytes, and `mapped` moves
        // with the pointer, so the mapping is unmapped once, by the new owner.
        PageVec { ptr: me.ptr.cast::<U>(), len: 0, cap: me.mapped / std::mem::size_of::<U>(), mapped: me.mapped }
    }

    /// True when the elements are in their own huge-page-advised mapping.
    pub(crate) fn is_mapped(&self) -> bool {
        self.mapped > 0
    }

    /// Appends `x`, growing (by a copy into twice the room) when full.
    #[inline]
    #[allow(unsafe_code)]
    pub(crate) fn push(&mut self, x: T) {
        if self.len == self.cap {
            self.grow();
        }
        // SAFETY: `len < cap` now, so slot `len` lies inside the buffer.
        unsafe { self.ptr.as_ptr().add(self.len).write(x) };
        self.len += 1;
    }

    #[cold]
    fn grow(&mut self) {
        let room = (self.cap * 2).max(4);
        if room.saturating_mul(std::mem::size_of::<T>()) >= MIN_BYTES {
            if let Some(mut bigger) = Self::map(room) {
                // Fits without growing: `room > len`.
                bigger.extend_from_slice(self);
                *self = bigger;
                return;
            }
        }
        // No (new) mapping: grow on the heap.
        let mut v = if self.is_mapped() {
            let mut v = Vec::with_capacity(room);
            v.extend_from_slice(self);
            v
        } else {
            self.take_heap()
        };
        v.reserve(1);
        *self = Self::from_heap(v);
    }

    /// Appends all of `xs`.
    pub(crate) fn extend_from_slice(&mut self, xs: &[T]) {
        for &x in xs {
            self.push(x);
        }
    }
}

impl<T: Copy> Deref for PageVec<T> {
    type Target = [T];
    #[inline(always)]
    #[allow(unsafe_code)]
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` points at `len` initialised elements owned by `self`
        // (in the mapping or the heap buffer), which live until `drop`.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> DerefMut for PageVec<T> {
    #[inline(always)]
    #[allow(unsafe_code)]
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`, and `&mut self` makes the view unique.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> Drop for PageVec<T> {
    #[allow(unsafe_code)]
    fn drop(&mut self) {
        if !self.is_mapped() {
            // Frees the heap buffer.
            drop(self.take_heap());
            return;
        }
        #[cfg(target_os = "linux")]
        // SAFETY: unmaps exactly what is left of the mapping `map` created,
        // once; `T: Copy` needs no destructor.
        unsafe {
            libc::munmap(self.ptr.as_ptr().cast(), self.mapped)
        };
    }
}

impl<T: Copy> Default for PageVec<T> {
    /// An empty vector (no mapping, no allocation).
    fn default() -> Self {
        PageVec::with_capacity(0)
    }
}

impl<T: Copy> Clone for PageVec<T> {
    fn clone(&self) -> PageVec<T> {
        PageVec::from_vec(self.to_vec())
    }
}

/// The slots one chunk of [`PageVec::par_fill_chunks`] (or [`fill_vec`])
/// writes: elements pushed in order, each slot written once, never read
/// before it is written.
pub(crate) struct ChunkOut<'a, T> {
    slots: &'a mut [std::mem::MaybeUninit<T>],
    len: usize,
}

impl<T> ChunkOut<'_, T> {
    /// How many elements the chunk may push.
    pub(crate) fn room(&self) -> usize {
        self.slots.len()
    }
    /// Appends `x`.
    ///
    /// # Panics
    /// When the chunk already holds [`ChunkOut::room`] elements.
    #[inline(always)]
    pub(crate) fn push(&mut self, x: T) {
        self.slots[self.len].write(x);
        self.len += 1;
    }
}

/// The elements `f` pushes into a [`ChunkOut`] of room `n`.
pub(crate) fn fill_vec<T>(n: usize, f: impl FnOnce(&mut ChunkOut<T>)) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    let mut out = ChunkOut { slots: &mut v.spare_capacity_mut()[..n], len: 0 };
    f(&mut out);
    let len = out.len;
    // SAFETY: `len <= n <= capacity`, and `out` wrote the first `len`
    // slots (`push` writes slot `len` before counting it).
    #[allow(unsafe_code)]
    unsafe {
        v.set_len(len)
    };
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    thread_local! {
        /// Makes `map` fail on this thread, as without huge-page support.
        pub(super) static NO_MAP: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    #[test]
    fn without_mappings_large_vectors_grow_on_the_heap() {
        NO_MAP.with(|f| f.set(true));
        let n = 3 * MIN_BYTES / 8;
        let mut a = PageVec::with_capacity(16 * n);
        assert!(!a.is_mapped());
        for i in 0..n as u64 {
            a.push(i);
        }
        assert!(!a.is_mapped());
        assert!(a.iter().enumerate().all(|(i, &x)| x == i as u64));
        let b = PageVec::from_vec(a.to_vec());
        assert_eq!(&b[..], &a[..]);
        NO_MAP.with(|f| f.set(false));
    }

    /// `par_fill` gives what a sequential loop gives, mapped or not, for
    /// lengths around the chunk size and zero.
    #[test]
    fn parallel_fill_matches_a_sequential_one() {
        let f = |i: usize| (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 7;
        let set = |i: usize, x: &mut u64| *x ^= f(i) ^ 7;
        for n in [0, 1, 4095, 4096, 4097, 3 * MIN_BYTES / 8 + 5] {
            let a = PageVec::par_fill(n, 7, set);
            assert_eq!(a.len(), n);
            assert!(a.iter().enumerate().all(|(i, &x)| x == f(i)), "length {n}");
        }
        NO_MAP.with(|m| m.set(true));
        let n = 3 * MIN_BYTES / 8 + 5;
        let a = PageVec::par_fill(n, 7, set);
        assert!(!a.is_mapped());
        assert!(a.len() == n && a.iter().enumerate().all(|(i, &x)| x == f(i)));
        NO_MAP.with(|m| m.set(false));
    }

    /// A recycled mapping is the same memory, with room for the new type,
    /// and a parallel fill into it gives a fresh fill's contents; a mapping
    /// too small, or a heap buffer, gives a fresh vector instead.
    #[test]
    fn recycled_mappings_are_reused_when_large_enough() {
        let n = MIN_BYTES / 4 + 999;
        let words = PageVec::par_fill(n, 0xFFFF_FFFFu32, |i, x| *x ^= i as u32);
        #[cfg(target_os = "linux")]
        {
            assert!(words.is_mapped());
            let at = words.as_ptr() as usize;
            let m = n / 3;
            let pairs: PageVec<[u64; 2]> = words.recycle(m);
            assert!(pairs.is_mapped() && pairs.is_empty() && pairs.cap >= m);
            assert_eq!(pairs.as_ptr() as usize, at);
            let set = |i: usize, x: &mut [u64; 2]| x[1] = i as u64 * 3;
            let filled = pairs.par_fill_in(m, [5, 0], set);
            assert_eq!(filled.as_ptr() as usize, at, "filled in place");
            assert!(filled.len() == m && filled.iter().enumerate().all(|(i, x)| *x == [5, i as u64 * 3]));
            // Far more than the mapping holds: a fresh vector of that room.
            let big: PageVec<[u64; 2]> = filled.recycle(8 * n);
            assert!(big.is_empty() && big.cap >= 8 * n);
        }
        #[cfg(not(target_os = "linux"))]
        drop(words);
        let heap = PageVec::from_vec(vec![1u32, 2, 3]);
        let again: PageVec<u64> = heap.recycle(2);
        assert!(!again.is_mapped() && again.is_empty());
        assert_eq!(&again.par_fill_in(2, 9, |i, x| *x += i as u64)[..], &[9, 10]);
    }

    /// Room is reserved only as a mapping: a small array with a large room
    /// is mapped with that room, a small room leaves a heap vector of the
    /// array's own capacity.
    #[test]
    fn room_is_reserved_only_in_mappings() {
        let big: PageVec<u64> = PageVec::with_capacity_and_room(10, 2 * MIN_BYTES);
        #[cfg(target_os = "linux")]
        assert!(big.is_mapped() && big.cap >= 2 * MIN_BYTES / 8);
        drop(big);
        let small: PageVec<u64> = PageVec::with_capacity_and_room(10, MIN_BYTES / 2);
        assert!(!small.is_mapped() && small.cap < MIN_BYTES / 16);
    }

    // SAFETY: an integer.
    #[allow(unsafe_code)]
    unsafe impl Zeroable for u64 {}

    /// `zeroed` gives `n` zeros, mapped (written by no one), on the heap
    /// for small sizes and, without mappings, for large ones; `truncate`
    /// shortens and never lengthens.
    #[test]
    fn zeroed_vectors_read_as_zeros() {
        for (n, no_map) in [(0, false), (7, false), (MIN_BYTES / 8 + 999, false), (MIN_BYTES / 8 + 999, true)] {
            NO_MAP.with(|f| f.set(no_map));
            let mut v = PageVec::<u64>::zeroed(n);
            NO_MAP.with(|f| f.set(false));
            assert_eq!(v.len(), n);
            assert_eq!(v.is_mapped(), n * 8 >= MIN_BYTES && !no_map, "{n} {no_map}");
            assert!(v.iter().all(|&x| x == 0), "{n} {no_map}");
            if n > 0 {
                v[n - 1] = 5;
                v.truncate(n + 10);
                assert_eq!(v.len(), n);
                v.truncate(n / 2);
                assert_eq!(v.len(), n / 2);
            }
        }
    }

    /// Each chunk's prefix, in chunk order, whatever the chunks write
    /// (nothing, some, all of their slots), mapped and on the heap, and
    /// the same for any thread count.
    #[test]
    fn chunk_fills_keep_each_prefix_in_order() {
        for (n, no_map) in [(0, false), (10, false), (MIN_BYTES / 8 + 999, false), (MIN_BYTES / 8 + 999, true)] {
            let chunk = 1000;
            // Chunk `c` keeps `c % 4` quarters of its slots, each slot its index.
            let keep = |c: usize, len: usize| len * (c % 4) / 4 + (c % 5 == 1) as usize;
            let want: Vec<u64> = (0..n.div_ceil(chunk))
                .flat_map(|c| {
                    let len = chunk.min(n - c * chunk);
                    (0..keep(c, len).min(len)).map(move |k| (c * chunk + k) as u64)
                })
                .collect();
            for threads in [1, 3] {
                let fill = || {
                    PageVec::<u64>::with_capacity(0).par_fill_chunks(n, chunk, |c, out| {
                        for j in 0..keep(c, out.room()).min(out.room()) {
                            out.push((c * chunk + j) as u64);
                        }
                    })
                };
                // (`NO_MAP` is per thread: the heap path runs on this one.)
                NO_MAP.with(|f| f.set(no_map));
                let v = if no_map {
                    fill()
                } else {
                    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(fill)
                };
                NO_MAP.with(|f| f.set(false));
                assert_eq!(v.is_mapped(), n * 8 >= MIN_BYTES && !no_map, "{n} {no_map}");
                assert_eq!(&v[..], &want[..], "{n} {no_map} {threads} threads");
            }
        }
    }

    #[test]
    fn small_vectors_stay_on_the_heap() {
        let mut a = PageVec::from_vec(vec![1u32, 2, 3]);
        assert!(!a.is_mapped());
        a.push(4);
        a[0] = 7;
        assert_eq!(&a[..], &[7, 2, 3, 4]);
        let e = PageVec::<u64>::with_capacity(0);
        assert!(e.is_empty());
    }

    #[test]
    fn large_vectors_are_mapped_and_keep_their_contents() {
        let n = MIN_BYTES / 4 + 12345;
        let v: Vec<u32> = (0..n as u32).map(|i| i.wrapping_mul(2_654_435_761)).collect();
        let a = PageVec::from_vec(v.clone());
        #[cfg(target_os = "linux")]
        assert!(a.is_mapped());
        assert_eq!(&a[..], &v[..]);
        let b = a.clone();
        drop(a);
        assert_eq!(&b[..], &v[..]);
    }

    #[test]
    fn pushing_past_the_capacity_grows_into_a_mapping() {
        let mut a = PageVec::with_capacity(3);
        let n = 3 * MIN_BYTES / 8;
        for i in 0..n as u64 {
            a.push(i);
        }
        #[cfg(target_os = "linux")]
        assert!(a.is_mapped());
        assert_eq!(a.len(), n);
        assert!(a.iter().enumerate().all(|(i, &x)| x == i as u64));
        let mut b = PageVec::with_capacity(16 * n);
        b.extend_from_slice(&a);
        assert_eq!(&b[..], &a[..]);
    }
}
