//! Test-only exports (feature `test-hooks`), so tests can prove the panic boundary holds.

use super::{boundary, status::pf_status};

/// Panics inside the boundary (on a rayon worker when `on_worker` is true).
#[unsafe(no_mangle)]
pub extern "C" fn pf_test_trigger_panic(on_worker: bool) -> pf_status {
    boundary(|| {
        if on_worker {
            rayon::scope(|s| s.spawn(|_| panic!("test panic on a worker")));
        }
        panic!("test panic on the calling thread");
    })
}
