//! Borrowed point input: pointer, count, stride and scalar type, so that a
//! `pcl::PointCloud<pcl::PointXYZ>` (16-byte points) passes without a copy.

use std::ffi::c_void;

use super::FfiError;

/// Scalar type of a point view's coordinates.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum pf_scalar_type {
    F32 = 1,
    F64 = 2,
}

/// A borrowed view of `count` points: point `i`'s x, y, z are three consecutive scalars
/// at `data + i * stride_bytes`. `scalar_type` is a `pf_scalar_type` value. The stride
/// must be at least three scalars; `data` may be NULL only when `count` is 0.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct pf_points {
    pub data: *const c_void,
    pub count: usize,
    pub stride_bytes: usize,
    pub scalar_type: u32,
}

/// Copies a view into f64 points, checking every field; `name` goes into the messages.
///
/// # Safety
/// `view.data` must be valid for reads of `count * stride_bytes` bytes (less the tail
/// padding of the last point) for the call.
pub(crate) unsafe fn read_points(view: &pf_points, name: &'static str) -> Result<Vec<[f64; 3]>, FfiError> {
    let scalar = match view.scalar_type {
        1 => 4usize,
        2 => 8usize,
        v => return Err(FfiError::InvalidEnum { name: "scalar_type", value: v }),
    };
    if view.count == 0 {
        return Ok(Vec::new());
    }
    if view.data.is_null() {
        return Err(FfiError::Null(name));
    }
    if view.stride_bytes < 3 * scalar {
        return Err(FfiError::Invalid(format!(
            "`{name}`: stride_bytes {} is smaller than three {}-byte scalars",
            view.stride_bytes, scalar
        )));
    }
    if view.count.checked_mul(view.stride_bytes).is_none_or(|n| n > isize::MAX as usize) {
        return Err(FfiError::Invalid(format!(
            "`{name}`: count {} times stride {} overflows",
            view.count, view.stride_bytes
        )));
    }
    // A count no real buffer can have (the caller's contract cannot hold) must not abort the
    // host on an allocation failure: reserve fallibly and say so.
    let mut points: Vec<[f64; 3]> = Vec::new();
    points.try_reserve_exact(view.count).map_err(|_| {
        FfiError::Invalid(format!(
            "`{name}`: count {} is more points than memory can hold ({} bytes as f64)",
            view.count,
            view.count as u128 * 24
        ))
    })?;
    let base = view.data.cast::<u8>();
    points.extend((0..view.count).map(|i| {
        // SAFETY: in bounds by the caller's contract and the checks above; unaligned reads
        // because a stride need not keep alignment.
        unsafe {
            let p = base.add(i * view.stride_bytes);
            if scalar == 4 {
                let v = p.cast::<[f32; 3]>().read_unaligned();
                [v[0] as f64, v[1] as f64, v[2] as f64]
            } else {
                p.cast::<[f64; 3]>().read_unaligned()
            }
        }
    }));
    Ok(points)
}
