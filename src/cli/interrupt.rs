//! Ctrl-C (SIGINT) and SIGTERM (what Slurm sends at a time limit): print a prepared line
//! saying what was kept and what to run next, then exit 130 (128 + SIGINT) or 143.
//!
//! The binary's own module (the library ends batches through `afsmc::sim::stop`).

use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};

static MSG: AtomicPtr<u8> = AtomicPtr::new(std::ptr::null_mut());
static LEN: AtomicUsize = AtomicUsize::new(0);

static RUNTIME: AtomicPtr<libc::c_char> = AtomicPtr::new(std::ptr::null_mut());

extern "C" fn handler(sig: libc::c_int) {
    let p = MSG.load(Ordering::SeqCst);
    let n = LEN.load(Ordering::SeqCst);
    // SAFETY: write(2), rmdir(2) and _exit(2) are async-signal-safe; `p..p+n` is a
    // leaked, never-freed buffer (or null with n = 0), as is the runtime path.
    unsafe {
        if !p.is_null() {
            libc::write(2, p as *const libc::c_void, n);
        }
        let r = RUNTIME.load(Ordering::SeqCst);
        if !r.is_null() {
            libc::rmdir(r);
        }
        libc::_exit(128 + sig);
    }
}

/// The private runtime folder to remove at exit (leaked: the handler may read it).
pub fn set_runtime_dir(dir: &std::path::Path) {
    use std::os::unix::ffi::OsStrExt;
    if let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) {
        RUNTIME.store(c.into_raw(), Ordering::SeqCst);
    }
}

/// Remove the runtime folder (empty: Mesa only checks the variable) at a normal exit.
pub fn remove_runtime_dir() {
    let r = RUNTIME.load(Ordering::SeqCst);
    if !r.is_null() {
        // SAFETY: a valid NUL-terminated path, leaked by `set_runtime_dir`.
        unsafe {
            libc::rmdir(r);
        }
    }
}

/// Install the handler with `msg` (leaked: it must outlive any signal).
pub fn on_interrupt(msg: String) {
    let b: &'static mut [u8] = Box::leak(msg.into_bytes().into_boxed_slice());
    LEN.store(0, Ordering::SeqCst);
    MSG.store(b.as_mut_ptr(), Ordering::SeqCst);
    LEN.store(b.len(), Ordering::SeqCst);
    #[cfg(unix)]
    // SAFETY: `handler` is an `extern "C" fn(c_int)` that only calls async-signal-safe
    // functions.
    unsafe {
        libc::signal(libc::SIGINT, handler as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, handler as *const () as libc::sighandler_t);
    }
}
