//! Large buffers that are filled once (a topology's arrays): backed by 2 MB pages where Linux
//! allows.
//!
//! The first write to each fresh 4 KB page of a new allocation is a page fault: on the
//! benchmark machine, 12 MB of fresh memory cost 4.5–5 ms of faults before a byte of real work,
//! about twice the time of writing them. With transparent huge pages in `madvise` mode (a
//! common default), a buffer gets 2 MB pages only if it asks before it is first written.

use std::mem::MaybeUninit;

/// Below this size a buffer holds too few whole 2 MB pages to be worth the system call.
const MIN_BYTES: usize = 4 << 20;

/// Asks for 2 MB pages under the not yet written memory `buf`. A hint: a no-op off Linux, on
/// small buffers, or where transparent huge pages are off.
pub fn advise_huge_pages<T>(buf: &mut [MaybeUninit<T>]) {
    let len = std::mem::size_of_val(buf);
    if len < MIN_BYTES {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        // madvise wants a page-aligned start; only whole pages inside `buf` are advised.
        let start = (buf.as_mut_ptr() as usize).next_multiple_of(4096);
        let end = (buf.as_mut_ptr() as usize + len) & !4095;
        // SAFETY: MADV_HUGEPAGE changes how the kernel backs these pages of memory this
        // buffer owns, never their contents or their mapping; its result is only advice taken
        // or not, so it is ignored.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

/// An empty `Vec` with room for `n` elements, its memory advised for 2 MB pages.
pub fn vec_with_capacity<T>(n: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    advise_huge_pages(v.spare_capacity_mut());
    v
}

/// A boxed slice of `n` unwritten elements, advised for 2 MB pages.
pub(crate) fn uninit_slice<T>(n: usize) -> Box<[MaybeUninit<T>]> {
    let mut b = Box::new_uninit_slice(n);
    advise_huge_pages(&mut b);
    b
}
