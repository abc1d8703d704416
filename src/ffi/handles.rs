//! Owned handles: a value moved to the heap whose pointer the C side holds until it passes it
//! to the matching `_free`. This is the only module that turns a `Box` into a raw pointer or
//! back; the handle functions in the other modules go through these helpers.

use std::panic::{AssertUnwindSafe, catch_unwind};

use super::FfiError;

/// Moves `value` to the heap and returns the owning pointer (never NULL) for the C side.
pub(crate) fn into_handle<T>(value: T) -> *mut T {
    Box::into_raw(Box::new(value))
}

/// Drops the value behind a handle made by [`into_handle`]; NULL is a no-op. A panic while
/// dropping is caught (the value is then leaked), so it never crosses the C boundary.
///
/// # Safety
/// `handle` is NULL or came from [`into_handle::<T>`] and has not been freed since.
pub(crate) unsafe fn free_handle<T>(handle: *mut T) {
    if handle.is_null() {
        return;
    }
    // SAFETY: the caller's contract: `handle` owns a `Box<T>` made by `into_handle`.
    let owned = unsafe { Box::from_raw(handle) };
    let _ = catch_unwind(AssertUnwindSafe(move || drop(owned)));
}

/// A shared borrow of the value behind a handle, for the call; NULL is `FfiError::Null(name)`.
///
/// # Safety
/// `handle` is NULL or a live handle from [`into_handle::<T>`] that no other call is mutating.
pub(crate) unsafe fn borrow_handle<'a, T>(handle: *const T, name: &'static str) -> Result<&'a T, FfiError> {
    // SAFETY: the caller's contract.
    unsafe { handle.as_ref() }.ok_or(FfiError::Null(name))
}

/// An exclusive borrow of the value behind a handle, for the call; NULL is `FfiError::Null(name)`.
///
/// # Safety
/// `handle` is NULL or a live handle from [`into_handle::<T>`] that no other call is using.
pub(crate) unsafe fn borrow_handle_mut<'a, T>(handle: *mut T, name: &'static str) -> Result<&'a mut T, FfiError> {
    // SAFETY: the caller's contract.
    unsafe { handle.as_mut() }.ok_or(FfiError::Null(name))
}
