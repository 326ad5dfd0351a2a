//! The dense kernels against burn's own layers, forward and backward.

use crate::rng::SeededRng;
use burn::prelude::*;
use rand::SeedableRng;

use super::dense;
use crate::agents::nets::{
    Activation, Mlp, cpu_device, fast_tanh, matrix, multiply_adds, normal, normal_vec, values,
};

fn close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-5 * (1.0 + x.abs().max(y.abs())),
            "{what}[{i}]: {x} against burn's {y}"
        );
    }
}

/// Values and gradients of `x`, `w`, `b` for the loss `Σ out ⊙ r`, by `layer`.
fn run(
    layer: impl Fn(Tensor<2>, Tensor<2>, Tensor<1>) -> Tensor<2>,
    transposed_x: bool,
) -> [Vec<f32>; 4] {
    let device = cpu_device();
    let mut rng = SeededRng::seed_from_u64(5);
    let (n, i, o) = (9, 6, 4);
    let x = if transposed_x {
        // A transposed view, as backward passes hand to products.
        matrix(normal_vec(n * i, &mut rng), i, n, &device).transpose()
    } else {
        matrix(normal_vec(n * i, &mut rng), n, i, &device)
    };
    let x = Tensor::from_inner(x.inner()).require_grad();
    let w = matrix(normal_vec(i * o, &mut rng), i, o, &device).require_grad();
    let b = Tensor::<1>::from_floats(normal_vec(o, &mut rng).as_slice(), &device).require_grad();
    let r = matrix(normal_vec(n * o, &mut rng), n, o, &device);
    let out = layer(x.clone(), w.clone(), b.clone());
    let grads = (out.clone() * r).sum().backward();
    let grad = |t: &Tensor<2>| values(t.grad(&grads).expect("a gradient"));
    [
        values(out.inner()),
        grad(&x),
        grad(&w),
        values(b.grad(&grads).expect("the bias's gradient")),
    ]
}

/// The layer from burn's operations (and our tanh's).
fn burns(act: Option<Activation>) -> impl Fn(Tensor<2>, Tensor<2>, Tensor<1>) -> Tensor<2> {
    move |x, w, b| {
        let y = x.matmul(w) + b.unsqueeze();
        match act {
            Some(Activation::Relu) => burn::tensor::activation::relu(y),
            Some(Activation::Tanh) => fast_tanh(y),
            None => y,
        }
    }
}

const ACTS: [Option<Activation>; 3] = [None, Some(Activation::Relu), Some(Activation::Tanh)];

/// A deterministic, irregular `rows × cols` matrix.
fn irregular(rows: usize, cols: usize, seed: u32, scale: f32) -> ndarray::Array2<f32> {
    ndarray::Array2::from_shape_fn((rows, cols), |(i, j)| {
        let v = ((i * cols + j) as u32).wrapping_mul(2_654_435_761) ^ seed;
        ((v % 1000) as f32 / 250.0 - 2.0) * scale
    })
}

#[test]
fn products_match_the_definition_in_every_layout() {
    use ndarray::{Array2, ShapeBuilder, s};
    let (m, k, n) = (13, 21, 9);
    // Each operand as it is, transposed (column-major storage), and as a view of a wider
    // array (a leading stride longer than its rows).
    let layouts = |rows: usize, cols: usize, seed: u32| {
        let x = irregular(rows, cols, seed, 1.0);
        let mut f = Array2::zeros((rows, cols).f());
        f.assign(&x);
        let mut wide = Array2::from_elem((rows, cols + 3), f32::NAN);
        wide.slice_mut(s![.., ..cols]).assign(&x);
        [x, f, wide]
    };
    let (a_all, b_all) = (layouts(m, k, 1), layouts(k, n, 2));
    for (ai, a_stored) in a_all.iter().enumerate() {
        let a = a_stored.slice(s![.., ..k]);
        for (bi, b_stored) in b_all.iter().enumerate() {
            let b = b_stored.slice(s![.., ..n]);
            for beta in [0.0f32, 0.5] {
                let c0 = irregular(m, n, 3, 1.0);
                // With β = 0, C's old values must not be read: NaN there would show.
                let mut c = if beta == 0.0 {
                    Array2::from_elem((m, n), f32::NAN)
                } else {
                    c0.clone()
                };
                super::mat_mul(1.5, &a, &b, beta, &mut c);
                for i in 0..m {
                    for j in 0..n {
                        let sum: f64 = (0..k)
                            .map(|l| f64::from(a[[i, l]]) * f64::from(b[[l, j]]))
                            .sum();
                        let want = 1.5 * sum + f64::from(beta) * f64::from(c0[[i, j]]);
                        let got = f64::from(c[[i, j]]);
                        assert!(
                            (got - want).abs() < 1e-4 * (1.0 + want.abs()),
                            "A layout {ai}, B layout {bi}, β={beta}: C[{i},{j}] = {got}, want {want}"
                        );
                    }
                }
            }
        }
    }
}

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
        (5, 7, 3, false, false),
    ];
    for (m, k, n, ta, tb) in shapes {
        let a_stored = if ta {
            irregular(k, m, 9, 0.37)
        } else {
            irregular(m, k, 9, 0.37)
        };
        let b_stored = if tb {
            irregular(n, k, 10, 0.11)
        } else {
            irregular(k, n, 10, 0.11)
        };
        let a = if ta { a_stored.t() } else { a_stored.view() };
        let b = if tb { b_stored.t() } else { b_stored.view() };
        let mut ours = ndarray::Array2::from_elem((m, n), f32::NAN);
        super::mat_mul(1.0, &a, &b, 0.0, &mut ours);
        // ndarray's own product: matrixmultiply.
        let mut theirs = ndarray::Array2::from_elem((m, n), f32::NAN);
        ndarray::linalg::general_mat_mul(1.0, &a, &b, 0.0, &mut theirs);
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
fn the_strides_given_to_gemm_are_ndarrays_blas_rules() {
    use ndarray::{Array2, ShapeBuilder, s};
    let c = Array2::<f32>::zeros((4, 6));
    assert_eq!(super::gemm_strides(&c.view()), Some((6, 1)));
    assert_eq!(super::gemm_strides(&c.t()), Some((1, 6)));
    let f = Array2::<f32>::zeros((4, 6).f());
    assert_eq!(super::gemm_strides(&f.view()), Some((1, 4)));
    // One row: its leading stride is made at least its length.
    let data = [0f32; 6];
    let row = ndarray::ArrayView2::from_shape((1, 6).strides((1, 1)), &data).unwrap();
    assert_eq!(super::gemm_strides(&row), Some((6, 1)));
    // Every other column: contiguous along neither side.
    assert_eq!(super::gemm_strides(&c.slice(s![.., ..;2])), None);
    // A reversed axis: a negative stride.
    assert_eq!(super::gemm_strides(&c.slice(s![..;-1, ..])), None);
}

#[test]
fn values_and_gradients_are_burns() {
    for act in ACTS {
        for transposed in [false, true] {
            let ours = run(|x, w, b| dense(x, w, b, act), transposed);
            let theirs = run(burns(act), transposed);
            for (k, what) in ["output", "x's gradient", "w's gradient", "b's gradient"]
                .iter()
                .enumerate()
            {
                close(
                    &ours[k],
                    &theirs[k],
                    &format!("{what} ({act:?}, transposed {transposed})"),
                );
            }
            // The ReLU layer does zero some outputs here.
            if act == Some(Activation::Relu) {
                assert!(ours[0].contains(&0.0));
            }
        }
    }
}

#[test]
fn without_autodiff_it_gives_the_same_values() {
    let device = cpu_device().inner();
    let mut rng = SeededRng::seed_from_u64(9);
    let x = matrix(normal_vec(12, &mut rng), 4, 3, &device);
    let w = matrix(normal_vec(6, &mut rng), 3, 2, &device);
    let b = Tensor::<1>::from_floats(normal_vec(2, &mut rng).as_slice(), &device);
    for act in ACTS {
        close(
            &values(dense(x.clone(), w.clone(), b.clone(), act)),
            &values(burns(act)(x.clone(), w.clone(), b.clone())),
            "output",
        );
    }
}

#[test]
fn tanh_beyond_its_clamp_has_no_gradient_as_in_burn() {
    let device = cpu_device();
    // Pre-activations 20, −20 (beyond the clamp at ±15) and 0.2.
    let grads_of = |layer: &dyn Fn(Tensor<2>, Tensor<2>, Tensor<1>) -> Tensor<2>| {
        let x = Tensor::<2>::from_floats([[1.0], [-1.0], [0.01]], &device).require_grad();
        let w = Tensor::<2>::from_floats([[20.0]], &device).require_grad();
        let b = Tensor::<1>::from_floats([0.0], &device).require_grad();
        let out = layer(x.clone(), w, b);
        let grads = out.clone().sum().backward();
        (
            values(out.inner()),
            values(x.grad(&grads).expect("x's gradient")),
        )
    };
    let ours = grads_of(&|x, w, b| dense(x, w, b, Some(Activation::Tanh)));
    let theirs = grads_of(&burns(Some(Activation::Tanh)));
    assert_eq!((ours.0[0], ours.0[1]), (1.0, -1.0));
    assert_eq!((ours.1[0], ours.1[1]), (0.0, 0.0));
    assert!(ours.1[2] > 19.0);
    close(&ours.0, &theirs.0, "output");
    close(&ours.1, &theirs.1, "x's gradient");
}

#[test]
fn each_product_is_counted_and_only_the_gradients_the_graph_needs() {
    // [4, 5] data through 5 → 7 → 3: the forward products, both weight gradients, the second
    // layer's input gradient, and none for the data's.
    let device = cpu_device();
    let mut rng = SeededRng::seed_from_u64(2);
    let net = Mlp::new(5, &[7], 3, Activation::Tanh, &mut rng, &device);
    let x = normal(4, 5, &mut rng, &device);
    let before = multiply_adds();
    let out = net.forward(x.clone());
    assert_eq!(multiply_adds() - before, 4 * 5 * 7 + 4 * 7 * 3);
    let _ = out.sum().backward();
    let backward = 7 * 4 * 3 + 4 * 3 * 7 + 5 * 4 * 7;
    assert_eq!(multiply_adds() - before, 4 * 5 * 7 + 4 * 7 * 3 + backward);
    // A product on another thread counts there.
    let other = std::thread::spawn(move || {
        let _ = net.valid().forward(x.inner());
        multiply_adds()
    });
    assert_eq!(
        other.join().expect("the other thread"),
        4 * 5 * 7 + 4 * 7 * 3
    );
}

#[test]
#[should_panic(expected = "do not fit")]
fn shapes_that_do_not_fit_are_refused() {
    let device = cpu_device();
    let x = Tensor::<2>::zeros([2, 3], &device);
    let w = Tensor::<2>::zeros([4, 2], &device);
    let _ = dense(x, w, Tensor::zeros([2], &device), None);
}

/// Every parameter gradient of `net` for the loss `Σ net(x) ⊙ r`, through `forward`.
fn param_grads(net: &Mlp, out: Tensor<2>, r: Tensor<2>) -> Vec<Vec<f32>> {
    use burn::module::{Module, ModuleVisitor, Param};
    struct Grab<'a>(&'a burn::tensor::Gradients, Vec<Vec<f32>>);
    impl ModuleVisitor for Grab<'_> {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.1
                .push(values(p.val().grad(self.0).expect("a gradient")));
        }
    }
    let grads = (out * r).sum().backward();
    let mut g = Grab(&grads, Vec::new());
    net.visit(&mut g);
    g.1
}

/// A network's output and every parameter's gradient are burn's layers' bit for bit at these
/// sizes (on the tiny layer of `values_and_gradients_are_burns`, one product with a
/// transposed operand differs in its last bit; see the module's documentation).
#[test]
fn a_network_through_it_is_burns() {
    let device = cpu_device();
    for act in [Activation::Relu, Activation::Tanh] {
        let mut rng = SeededRng::seed_from_u64(3);
        let net = Mlp::new(5, &[16, 16], 3, act, &mut rng, &device);
        let x = matrix(normal_vec(20 * 5, &mut rng), 20, 5, &device);
        let r = matrix(normal_vec(20 * 3, &mut rng), 20, 3, &device);
        let ours = net.forward(x.clone());
        let theirs = net.forward_burn(x);
        let bits = |v: Vec<f32>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(values(ours.clone().inner())),
            bits(values(theirs.clone().inner())),
            "output ({act:?})"
        );
        let (g1, g2) = (
            param_grads(&net, ours, r.clone()),
            param_grads(&net, theirs, r),
        );
        assert_eq!(g1.len(), 6);
        for (i, (a, b)) in g1.iter().zip(&g2).enumerate() {
            assert_eq!(
                bits(a.clone()),
                bits(b.clone()),
                "parameter {i}'s gradient ({act:?})"
            );
        }
    }
}
