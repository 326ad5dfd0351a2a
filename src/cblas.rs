//! The CBLAS routines ndarray calls for its matrix products, written on the `gemm` crate
//! (feature `rust-blas`, on by default).
//!
//! With its `blas` feature, ndarray hands every large enough product of contiguous matrices
//! (any side above 7) to `cblas_sgemm` and friends, declared by `cblas-sys` and normally
//! supplied by a system BLAS. This module supplies them in Rust instead, on `gemm`'s kernels
//! (the ones burn's flex backend uses, with AVX-512 where the CPU has it), so the ndarray
//! backend gets a faster matrix product with nothing to install. Each call runs on the calling
//! thread: the agents choose their own threads. Products ndarray does not send here (small
//! ones, strided views) stay with its own `matrixmultiply`.
//!
//! Only the eight routines ndarray 0.17 calls are here: `?gemm` for `s`, `d`, `c`, `z`,
//! `?gemv` and `?dot` for `s` and `d`. On the project's machine type the products equal
//! `matrixmultiply`'s bit for bit when the inner dimension is 256 or less (every product of a
//! two-thread update); longer sums are split at other points and differ in the last bits.

use cblas_sys::{CBLAS_LAYOUT, CBLAS_TRANSPOSE, c_double_complex, c_float_complex};
use gemm::{Parallelism, c32, c64};
use libc::{c_double, c_float, c_int};

#[cfg(test)]
thread_local! {
    /// Matrix products done here on this thread (all four `?gemm`), so that a test can tell
    /// that ndarray's products reach this module.
    static PRODUCTS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// The number of `?gemm` calls this thread has made so far.
#[cfg(test)]
fn products() -> u64 {
    PRODUCTS.get()
}

/// Row and column strides of `op(X)` for a matrix stored in `layout` with leading dimension
/// `ld`.
fn strides(layout: CBLAS_LAYOUT, trans: CBLAS_TRANSPOSE, ld: c_int) -> (isize, isize) {
    let ld = ld as isize;
    let transposed = !matches!(trans, CBLAS_TRANSPOSE::CblasNoTrans);
    match (layout, transposed) {
        (CBLAS_LAYOUT::CblasRowMajor, false) | (CBLAS_LAYOUT::CblasColMajor, true) => (ld, 1),
        (CBLAS_LAYOUT::CblasRowMajor, true) | (CBLAS_LAYOUT::CblasColMajor, false) => (1, ld),
    }
}

/// A matrix as `gemm` sees it: its first element and its row and column strides.
type Strided<P> = (P, isize, isize);

/// `C ← α A B + β C` for an `m × k` A and a `k × n` B given by strides, with A or B
/// conjugated when asked; `zero` is `T`'s zero. The one place that calls `gemm`.
///
/// # Safety
/// The pointers and strides must describe matrices of those sizes.
#[expect(clippy::too_many_arguments)]
unsafe fn product<T: 'static + Copy + PartialEq + std::ops::Mul<Output = T>>(
    (m, n, k): (usize, usize, usize),
    alpha: T,
    (a, a_rs, a_cs): Strided<*const T>,
    (b, b_rs, b_cs): Strided<*const T>,
    beta: T,
    (c, c_rs, c_cs): Strided<*mut T>,
    zero: T,
    (conj_a, conj_b): (bool, bool),
) {
    if k == 0 {
        // An empty sum: C ← β C (and C ← 0 for β = 0, whatever C held).
        for i in 0..m as isize {
            for j in 0..n as isize {
                // SAFETY: element (i, j) of the caller's C.
                unsafe {
                    let e = c.offset(i * c_rs + j * c_cs);
                    *e = if beta == zero { zero } else { beta * *e };
                }
            }
        }
        return;
    }
    // gemm computes dst ← α·dst + β·lhs·rhs: BLAS's α and β change places. With β = 0, BLAS
    // does not read C (it may hold anything), and neither does gemm without `read_dst`.
    // SAFETY: the caller's matrices, described by the same strides.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c,
            c_cs,
            c_rs,
            beta != zero,
            a,
            a_cs,
            a_rs,
            b,
            b_cs,
            b_rs,
            beta,
            alpha,
            false,
            conj_a,
            conj_b,
            Parallelism::None,
        );
    }
}

/// `C ← α op(A) op(B) + β C` as CBLAS's `?gemm` asks, for any of gemm's element types.
///
/// # Safety
/// The pointers and leading dimensions must describe matrices as CBLAS requires.
#[expect(clippy::too_many_arguments)]
unsafe fn gemm_any<T: 'static + Copy + PartialEq + std::ops::Mul<Output = T>>(
    layout: CBLAS_LAYOUT,
    transa: CBLAS_TRANSPOSE,
    transb: CBLAS_TRANSPOSE,
    (m, n, k): (c_int, c_int, c_int),
    alpha: T,
    (a, lda): (*const T, c_int),
    (b, ldb): (*const T, c_int),
    beta: T,
    (c, ldc): (*mut T, c_int),
    zero: T,
) {
    #[cfg(test)]
    PRODUCTS.set(PRODUCTS.get() + 1);
    if m <= 0 || n <= 0 {
        return;
    }
    let (a_rs, a_cs) = strides(layout, transa, lda);
    let (b_rs, b_cs) = strides(layout, transb, ldb);
    let (c_rs, c_cs) = strides(layout, CBLAS_TRANSPOSE::CblasNoTrans, ldc);
    let conj = |t| matches!(t, CBLAS_TRANSPOSE::CblasConjTrans);
    // SAFETY: the caller's matrices, described by the same strides.
    unsafe {
        product(
            (m as usize, n as usize, k.max(0) as usize),
            alpha,
            (a, a_rs, a_cs),
            (b, b_rs, b_cs),
            beta,
            (c, c_rs, c_cs),
            zero,
            (conj(transa), conj(transb)),
        );
    }
}

/// The start and step of a CBLAS vector of `len` elements with increment `inc` (a negative
/// increment walks it from its far end).
fn vector<T>(x: *const T, len: c_int, inc: c_int) -> (*const T, isize) {
    let inc = inc as isize;
    if inc >= 0 || len <= 0 {
        (x, inc)
    } else {
        // SAFETY: CBLAS's convention: the vector occupies (len − 1)·|inc| + 1 elements from x.
        (unsafe { x.offset((len as isize - 1) * -inc) }, inc)
    }
}

/// `y ← α op(A) x + β y`, as a product with one column.
///
/// # Safety
/// As CBLAS requires.
#[expect(clippy::too_many_arguments)]
unsafe fn gemv_any<T: 'static + Copy + PartialEq + std::ops::Mul<Output = T>>(
    layout: CBLAS_LAYOUT,
    trans: CBLAS_TRANSPOSE,
    (m, n): (c_int, c_int),
    alpha: T,
    (a, lda): (*const T, c_int),
    (x, incx): (*const T, c_int),
    beta: T,
    (y, incy): (*mut T, c_int),
    zero: T,
) {
    let (rows, cols) = match trans {
        CBLAS_TRANSPOSE::CblasNoTrans => (m, n),
        _ => (n, m),
    };
    if rows <= 0 {
        return;
    }
    let (a_rs, a_cs) = strides(layout, trans, lda);
    let (x, x_step) = vector(x, cols, incx);
    let (y, y_step) = vector(y.cast_const(), rows, incy);
    // SAFETY: the caller's matrix and vectors, described by the same strides.
    unsafe {
        product(
            (rows as usize, 1, cols.max(0) as usize),
            alpha,
            (a, a_rs, a_cs),
            (x, x_step, 1),
            beta,
            (y.cast_mut(), y_step, 1),
            zero,
            (matches!(trans, CBLAS_TRANSPOSE::CblasConjTrans), false),
        );
    }
}

/// `Σ xᵢ yᵢ`.
///
/// # Safety
/// As CBLAS requires.
unsafe fn dot_any<T: Copy + Default + std::ops::Add<Output = T> + std::ops::Mul<Output = T>>(
    n: c_int,
    (x, incx): (*const T, c_int),
    (y, incy): (*const T, c_int),
) -> T {
    let (x, dx) = vector(x, n, incx);
    let (y, dy) = vector(y, n, incy);
    let mut sum = T::default();
    for i in 0..n.max(0) as isize {
        // SAFETY: element i of each vector, inside what the caller gave.
        sum = sum + unsafe { *x.offset(i * dx) * *y.offset(i * dy) };
    }
    sum
}

/// Defines a `?gemm`: `$scalar` is how CBLAS passes α and β (by value for real types, by
/// pointer for complex ones), `$read` turns it into a `$elem` (gemm's element type, laid out as
/// CBLAS's `$t`).
macro_rules! gemm_routine {
    ($gemm:ident, $t:ty, $scalar:ty, $elem:ty, $read:expr, $zero:expr) => {
        /// CBLAS's routine of this name, for ndarray (see the module's documentation).
        ///
        /// # Safety
        /// As CBLAS requires of its callers.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gemm(
            layout: CBLAS_LAYOUT,
            transa: CBLAS_TRANSPOSE,
            transb: CBLAS_TRANSPOSE,
            m: c_int,
            n: c_int,
            k: c_int,
            alpha: $scalar,
            a: *const $t,
            lda: c_int,
            b: *const $t,
            ldb: c_int,
            beta: $scalar,
            c: *mut $t,
            ldc: c_int,
        ) {
            // SAFETY: passed on as the caller gave them; `$elem` has `$t`'s layout.
            unsafe {
                gemm_any(
                    layout,
                    transa,
                    transb,
                    (m, n, k),
                    $read(alpha),
                    (a.cast::<$elem>(), lda),
                    (b.cast::<$elem>(), ldb),
                    $read(beta),
                    (c.cast::<$elem>(), ldc),
                    $zero,
                )
            }
        }
    };
}

/// A real scalar, passed by value.
fn by_value<T>(v: T) -> T {
    v
}

/// A complex scalar, passed as a pointer to `[re, im]`.
///
/// # Safety
/// `p` must point to two floats of `C`'s parts (`Complex` is `repr(C)`).
unsafe fn by_pointer<C: Copy, T>(p: *const T) -> C {
    // SAFETY: as the caller promises.
    unsafe { *p.cast::<C>() }
}

gemm_routine!(cblas_sgemm, c_float, c_float, c_float, by_value, 0.0);
gemm_routine!(cblas_dgemm, c_double, c_double, c_double, by_value, 0.0);
gemm_routine!(
    cblas_cgemm,
    c_float_complex,
    *const c_float_complex,
    c32,
    by_pointer::<c32, _>,
    c32::new(0.0, 0.0)
);
gemm_routine!(
    cblas_zgemm,
    c_double_complex,
    *const c_double_complex,
    c64,
    by_pointer::<c64, _>,
    c64::new(0.0, 0.0)
);

macro_rules! vector_routines {
    ($t:ty, $gemv:ident, $dot:ident) => {
        /// CBLAS's routine of this name, for ndarray (see the module's documentation).
        ///
        /// # Safety
        /// As CBLAS requires of its callers.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $gemv(
            layout: CBLAS_LAYOUT,
            trans: CBLAS_TRANSPOSE,
            m: c_int,
            n: c_int,
            alpha: $t,
            a: *const $t,
            lda: c_int,
            x: *const $t,
            incx: c_int,
            beta: $t,
            y: *mut $t,
            incy: c_int,
        ) {
            // SAFETY: passed on as the caller gave them.
            unsafe {
                gemv_any(
                    layout,
                    trans,
                    (m, n),
                    alpha,
                    (a, lda),
                    (x, incx),
                    beta,
                    (y, incy),
                    0.0,
                )
            }
        }

        /// CBLAS's routine of this name, for ndarray (see the module's documentation).
        ///
        /// # Safety
        /// As CBLAS requires of its callers.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $dot(
            n: c_int,
            x: *const $t,
            incx: c_int,
            y: *const $t,
            incy: c_int,
        ) -> $t {
            // SAFETY: passed on as the caller gave them.
            unsafe { dot_any(n, (x, incx), (y, incy)) }
        }
    };
}

vector_routines!(c_float, cblas_sgemv, cblas_sdot);
vector_routines!(c_double, cblas_dgemv, cblas_ddot);

#[cfg(test)]
mod tests {
    use super::*;
    use CBLAS_LAYOUT::{CblasColMajor, CblasRowMajor};
    use CBLAS_TRANSPOSE::{CblasConjTrans, CblasNoTrans, CblasTrans};

    /// A deterministic, irregular matrix of `len` values.
    fn values(len: usize, seed: u32) -> Vec<f64> {
        (0..len)
            .map(|i| (((i as u32).wrapping_mul(2_654_435_761) ^ seed) % 1000) as f64 / 250.0 - 2.0)
            .collect()
    }

    /// Element (i, j) of op(X) for X stored in `layout` with leading dimension `ld`.
    fn at(
        x: &[f64],
        layout: CBLAS_LAYOUT,
        trans: CBLAS_TRANSPOSE,
        ld: usize,
        i: usize,
        j: usize,
    ) -> f64 {
        let (r, c) = match trans {
            CblasNoTrans => (i, j),
            _ => (j, i),
        };
        match layout {
            CblasRowMajor => x[r * ld + c],
            CblasColMajor => x[c * ld + r],
        }
    }

    /// `cblas_sgemm` with `usize` sizes and slices.
    ///
    /// # Safety
    /// The slices must hold the matrices the sizes and leading dimensions describe.
    #[expect(clippy::too_many_arguments)]
    unsafe fn sgemm(
        layout: CBLAS_LAYOUT,
        (ta, tb): (CBLAS_TRANSPOSE, CBLAS_TRANSPOSE),
        (m, n, k): (usize, usize, usize),
        alpha: f32,
        (a, lda): (&[f32], usize),
        (b, ldb): (&[f32], usize),
        beta: f32,
        (c, ldc): (&mut [f32], usize),
    ) {
        let int = |v: usize| c_int::try_from(v).expect("a size that fits a C int");
        // SAFETY: as the caller promises.
        unsafe {
            cblas_sgemm(
                layout,
                ta,
                tb,
                int(m),
                int(n),
                int(k),
                alpha,
                a.as_ptr(),
                int(lda),
                b.as_ptr(),
                int(ldb),
                beta,
                c.as_mut_ptr(),
                int(ldc),
            );
        }
    }

    #[test]
    fn sgemm_matches_the_definition_in_every_layout_and_transpose() {
        let (m, n, k) = (13, 9, 21);
        for layout in [CblasRowMajor, CblasColMajor] {
            for ta in [CblasNoTrans, CblasTrans] {
                for tb in [CblasNoTrans, CblasTrans] {
                    for beta in [0.0f32, 0.5] {
                        // Stored shapes of A and B, with leading dimensions wider than needed.
                        let (a_rows, a_cols) = if matches!(ta, CblasNoTrans) {
                            (m, k)
                        } else {
                            (k, m)
                        };
                        let (b_rows, b_cols) = if matches!(tb, CblasNoTrans) {
                            (k, n)
                        } else {
                            (n, k)
                        };
                        let lead = |rows: usize, cols: usize| match layout {
                            CblasRowMajor => cols + 3,
                            CblasColMajor => rows + 3,
                        };
                        let (lda, ldb, ldc) =
                            (lead(a_rows, a_cols), lead(b_rows, b_cols), lead(m, n));
                        let a = values(lda * a_rows.max(a_cols), 1);
                        let b = values(ldb * b_rows.max(b_cols), 2);
                        let c0 = values(ldc * m.max(n), 3);
                        let af: Vec<f32> = a.iter().map(|v| *v as f32).collect();
                        let bf: Vec<f32> = b.iter().map(|v| *v as f32).collect();
                        // With β = 0, C's old values must not be read: NaN there would show.
                        let mut c: Vec<f32> = if beta == 0.0 {
                            vec![f32::NAN; c0.len()]
                        } else {
                            c0.iter().map(|v| *v as f32).collect()
                        };
                        let before = products();
                        // SAFETY: buffers sized for the shapes and leading dimensions above.
                        unsafe {
                            sgemm(
                                layout,
                                (ta, tb),
                                (m, n, k),
                                1.5,
                                (&af, lda),
                                (&bf, ldb),
                                beta,
                                (&mut c, ldc),
                            );
                        }
                        assert!(products() > before);
                        for i in 0..m {
                            for j in 0..n {
                                let sum: f64 = (0..k)
                                    .map(|l| {
                                        at(&a, layout, ta, lda, i, l)
                                            * at(&b, layout, tb, ldb, l, j)
                                    })
                                    .sum();
                                let old = at(&c0, layout, CblasNoTrans, ldc, i, j);
                                let want = 1.5 * sum + f64::from(beta) * old;
                                let got = f64::from(match layout {
                                    CblasRowMajor => c[i * ldc + j],
                                    CblasColMajor => c[j * ldc + i],
                                });
                                assert!(
                                    (got - want).abs() < 1e-4 * (1.0 + want.abs()),
                                    "{layout:?} {ta:?} {tb:?} β={beta}: C[{i},{j}] = {got}, want {want}"
                                );
                            }
                        }
                        // The padding beyond each row (or column) of C is left alone.
                        let (outer, inner) = match layout {
                            CblasRowMajor => (m, n),
                            CblasColMajor => (n, m),
                        };
                        if beta != 0.0 {
                            for o in 0..outer {
                                for pad in inner..ldc {
                                    assert_eq!(c[o * ldc + pad], c0[o * ldc + pad] as f32);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn dgemv_and_sdot_match_the_definition_with_negative_increments() {
        let (m, n) = (7, 11);
        let a = values(m * n, 4);
        let x = values(2 * n, 5);
        let y0 = values(3 * n, 6);
        for trans in [CblasNoTrans, CblasTrans] {
            let (rows, cols) = if matches!(trans, CblasNoTrans) {
                (m, n)
            } else {
                (n, m)
            };
            let mut y = y0.clone();
            // SAFETY: x holds cols elements 2 apart, y rows elements 3 apart (walked backwards).
            unsafe {
                cblas_dgemv(
                    CblasRowMajor,
                    trans,
                    m as c_int,
                    n as c_int,
                    2.0,
                    a.as_ptr(),
                    n as c_int,
                    x.as_ptr(),
                    2,
                    0.25,
                    y.as_mut_ptr(),
                    -3,
                );
            }
            for i in 0..rows {
                let sum: f64 = (0..cols)
                    .map(|l| at(&a, CblasRowMajor, trans, n, i, l) * x[2 * l])
                    .sum();
                // A negative increment: element i sits at (rows − 1 − i)·3.
                let slot = (rows - 1 - i) * 3;
                let want = 2.0 * sum + 0.25 * y0[slot];
                assert!(
                    (y[slot] - want).abs() < 1e-9,
                    "{trans:?}: y[{i}] = {}, want {want}",
                    y[slot]
                );
            }
        }
        let xs: Vec<f32> = (1..=5).map(|v| v as f32).collect();
        let ys: Vec<f32> = vec![1.0, 0.0, 2.0, 0.0, 3.0];
        // SAFETY: 3 elements 2 apart in each.
        let forward = unsafe { cblas_sdot(3, xs.as_ptr(), 2, ys.as_ptr(), 2) };
        assert_eq!(forward, 1.0 + 3.0 * 2.0 + 5.0 * 3.0);
        // SAFETY: as above, x walked from its far end.
        let crossed = unsafe { cblas_sdot(3, xs.as_ptr(), -2, ys.as_ptr(), 2) };
        assert_eq!(crossed, 5.0 + 3.0 * 2.0 + 3.0);
    }

    /// On the shapes of an update (hidden 256, batches of 500 and 250, RILI's widest input 62),
    /// in the three forms a forward and a backward pass use, the products equal
    /// `matrixmultiply`'s (which did every product before) bit for bit when the inner
    /// dimension is at most 256, as in every product of a two-thread update: both kernels then
    /// sum each element in one chain of fused multiply-adds in the same order. With 500 (a
    /// one-thread update's weight gradients) the two split the sum at other points, and the
    /// last bits differ. (The split points follow the cache sizes: this is what the project's
    /// machine type gives.)
    #[test]
    fn the_update_shapes_give_matrixmultiplys_products() {
        // (m, k, n, A transposed, B transposed): x·W, g·Wᵀ, xᵀ·g.
        let shapes = [
            (500, 62, 256, false, false),
            (500, 256, 256, false, false),
            (250, 256, 4, false, false),
            (500, 256, 256, false, true),
            (500, 256, 62, false, true),
            (256, 500, 256, true, false),
            (256, 250, 256, true, false),
            (62, 250, 256, true, false),
        ];
        for (m, k, n, ta, tb) in shapes {
            let a: Vec<f32> = values(m * k, 9).iter().map(|v| *v as f32 * 0.37).collect();
            let b: Vec<f32> = values(k * n, 10).iter().map(|v| *v as f32 * 0.11).collect();
            // op(A) is m×k: stored k×m (row major) when transposed, so its leading dimension
            // is m; likewise B.
            let (lda, a_rs, a_cs) = if ta {
                (m, 1, m as isize)
            } else {
                (k, k as isize, 1)
            };
            let (ldb, b_rs, b_cs) = if tb {
                (k, 1, k as isize)
            } else {
                (n, n as isize, 1)
            };
            let trans = |t: bool| if t { CblasTrans } else { CblasNoTrans };
            let mut ours = vec![f32::NAN; m * n];
            let mut theirs = vec![f32::NAN; m * n];
            // SAFETY: both describe the same row-major buffers of the sizes above.
            unsafe {
                sgemm(
                    CblasRowMajor,
                    (trans(ta), trans(tb)),
                    (m, n, k),
                    1.0,
                    (&a, lda),
                    (&b, ldb),
                    0.0,
                    (&mut ours, n),
                );
                matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.as_ptr(),
                    a_rs,
                    a_cs,
                    b.as_ptr(),
                    b_rs,
                    b_cs,
                    0.0,
                    theirs.as_mut_ptr(),
                    n as isize,
                    1,
                );
            }
            let what = format!("{m}×{k}·{k}×{n} (A transposed {ta}, B transposed {tb})");
            if k <= 256 {
                let differ = ours
                    .iter()
                    .zip(&theirs)
                    .filter(|(x, y)| x.to_bits() != y.to_bits());
                assert_eq!(differ.count(), 0, "{what}: elements differ");
            } else {
                for (x, y) in ours.iter().zip(&theirs) {
                    assert!(
                        (x - y).abs() <= 1e-5 * (1.0 + y.abs()),
                        "{what}: {x} against {y}"
                    );
                }
            }
        }
    }

    #[test]
    fn an_empty_sum_scales_c_by_beta_or_clears_it() {
        for (beta, want) in [(2.0f32, [2.0, 4.0]), (0.0, [0.0, 0.0])] {
            // With β = 0, the old values must not be read: NaN there would show.
            let fresh = || {
                if beta == 0.0 {
                    [f32::NAN; 2]
                } else {
                    [1.0, 2.0]
                }
            };
            let mut c = fresh();
            // SAFETY: k = 0, so A and B are not read; C is 2×1.
            unsafe {
                let pass = (CblasNoTrans, CblasNoTrans);
                sgemm(
                    CblasRowMajor,
                    pass,
                    (2, 1, 0),
                    1.0,
                    (&[], 1),
                    (&[], 1),
                    beta,
                    (&mut c, 1),
                );
            }
            assert_eq!(c, want);
            let mut y = fresh();
            // SAFETY: n = 0, so A and x are not read; y holds 2.
            unsafe {
                cblas_sgemv(
                    CblasRowMajor,
                    CblasNoTrans,
                    2,
                    0,
                    1.0,
                    std::ptr::null(),
                    1,
                    std::ptr::null(),
                    1,
                    beta,
                    y.as_mut_ptr(),
                    1,
                );
            }
            assert_eq!(y, want);
        }
    }

    /// The agents' products reach this module: a burn product on the agents' device counts
    /// here and gives the right values. (Products on rayon threads would count elsewhere.)
    #[cfg(not(any(feature = "flex", feature = "threads")))]
    #[test]
    fn the_agents_matrix_products_come_here() {
        use burn::prelude::*;
        let device = crate::agents::nets::cpu_device();
        let (m, k, n) = (20, 30, 10);
        let a: Vec<f32> = values(m * k, 7).iter().map(|v| *v as f32).collect();
        let b: Vec<f32> = values(k * n, 8).iter().map(|v| *v as f32).collect();
        let ta = Tensor::<2>::from_data(TensorData::new(a.clone(), [m, k]), &device);
        let tb = Tensor::<2>::from_data(TensorData::new(b.clone(), [k, n]), &device);
        let before = products();
        let got: Vec<f32> = ta
            .matmul(tb)
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 values");
        assert!(
            products() > before,
            "the product did not come through cblas_sgemm"
        );
        for i in 0..m {
            for j in 0..n {
                let want: f32 = (0..k).map(|l| a[i * k + l] * b[l * n + j]).sum();
                assert!((got[i * n + j] - want).abs() < 1e-4 * (1.0 + want.abs()));
            }
        }
    }

    #[test]
    fn zgemm_conjugates_what_it_is_asked_to() {
        // [1+2i, 3−i] (1×2, row major) times the conjugate transpose of the same row: |a|².
        let a: Vec<c_double_complex> = vec![[1.0, 2.0], [3.0, -1.0]];
        let mut c: Vec<c_double_complex> = vec![[9.0, 9.0]];
        let (one, zero) = ([1.0, 0.0], [0.0, 0.0]);
        // SAFETY: 1×2 and 2×1 (as the conjugate transpose of a 1×2) into 1×1.
        unsafe {
            cblas_zgemm(
                CblasRowMajor,
                CblasNoTrans,
                CblasConjTrans,
                1,
                1,
                2,
                &one,
                a.as_ptr(),
                2,
                a.as_ptr(),
                2,
                &zero,
                c.as_mut_ptr(),
                1,
            );
        }
        assert_eq!(c[0], [5.0 + 10.0, 0.0]);
    }
}
