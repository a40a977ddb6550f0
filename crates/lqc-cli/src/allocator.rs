//! How the `lqc` process asks glibc's `malloc` to handle its large matrices.
//!
//! A 400×400 matrix is 1.28 MB. By default glibc serves such blocks by `mmap` (or grows
//! the heap and trims it again when they are freed), so every fresh temporary of an
//! iteration is new pages from the kernel: a page fault per 4 KiB and, with two threads,
//! TLB shootdowns on `munmap`. An IPO iteration at n = 400 allocates about ten of them.
//! [`keep_freed_memory`] sets the `mmap` threshold to its maximum (32 MiB) and the trim
//! threshold to 1 GiB, so freed blocks are reused by the next iteration instead
//! (BENCHMARKS.md, "Parallelism and memory").
//!
//! It is a process-wide setting, so it is made by the programs that own their process —
//! the `lqc` binary, and a Dask worker running sweep jobs (`lqc.sweep` with a client:
//! Dask starts its workers with `MALLOC_TRIM_THRESHOLD_=65536`, which returns every
//! freed matrix to the kernel and made RPG jobs at n = 100 2.5x slower there) — never by
//! the library (which can be embedded anywhere). Elsewhere than Linux with glibc it does
//! nothing.

/// Keep freed large blocks for reuse (see the module documentation).
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::os::raw::c_int;
        extern "C" {
            fn mallopt(param: c_int, value: c_int) -> c_int;
        }
        // <malloc.h>: M_TRIM_THRESHOLD = -1, M_MMAP_THRESHOLD = -3.
        const M_TRIM_THRESHOLD: c_int = -1;
        const M_MMAP_THRESHOLD: c_int = -3;
        // SAFETY: mallopt only changes malloc's parameters; it is called before any other
        // thread exists, and a rejected value (return 0) leaves the defaults in place.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
        }
    }
}
