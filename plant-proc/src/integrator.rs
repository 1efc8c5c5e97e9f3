//! Fixed-step integration, kept apart from the models (docs/DESIGN.md section 6): classic fourth-order Runge-Kutta
//! over any [`StateVector`]. Every operation is a fixed sequence of IEEE additions and multiplications, so
//! the same state, step and rates give the same bits on every machine.

/// A plain vector of `f64` the integrator can combine. Implemented for `[f64; N]` and, through
/// [`state_vector!`](crate::state_vector), for structs of named `f64` fields.
pub trait StateVector: Copy {
    /// `self + h k`.
    fn add_scaled(&self, h: f64, k: &Self) -> Self;
    /// `self + h/6 (k1 + 2 k2 + 2 k3 + k4)`.
    fn rk4_combine(&self, h: f64, k1: &Self, k2: &Self, k3: &Self, k4: &Self) -> Self;
}

impl<const N: usize> StateVector for [f64; N] {
    #[inline]
    fn add_scaled(&self, h: f64, k: &Self) -> Self {
        let mut out = *self;
        for i in 0..N {
            out[i] = self[i] + h * k[i];
        }
        out
    }
    #[inline]
    fn rk4_combine(&self, h: f64, k1: &Self, k2: &Self, k3: &Self, k4: &Self) -> Self {
        let h6 = h / 6.0;
        let mut out = *self;
        for i in 0..N {
            out[i] = self[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out
    }
}

/// Declares a `Copy` struct of named `f64` fields that is a [`StateVector`], with `LEN`, `NAMES` and
/// `to_array`.
#[macro_export]
macro_rules! state_vector {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct $name {
            $($(#[$fmeta])* pub $field: f64,)*
        }
        impl $name {
            /// Field names in declaration order.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($field)),*];
            /// Number of fields.
            pub const LEN: usize = Self::NAMES.len();
            /// The fields in declaration order.
            pub fn to_array(self) -> [f64; Self::LEN] {
                [$(self.$field),*]
            }
        }
        impl $crate::integrator::StateVector for $name {
            #[inline]
            fn add_scaled(&self, h: f64, k: &Self) -> Self {
                Self { $($field: self.$field + h * k.$field,)* }
            }
            #[inline]
            fn rk4_combine(&self, h: f64, k1: &Self, k2: &Self, k3: &Self, k4: &Self) -> Self {
                let h6 = h / 6.0;
                Self { $($field: self.$field + h6 * (k1.$field + 2.0 * k2.$field + 2.0 * k3.$field + k4.$field),)* }
            }
        }
    };
}

/// One RK4 step of length `h` of the autonomous system `dx/dt = f(x)`.
#[inline]
pub fn rk4_step<S: StateVector, F: FnMut(&S) -> S>(x: &S, h: f64, mut f: F) -> S {
    let k1 = f(x);
    rk4_step_from(x, h, &k1, f)
}

/// One RK4 step of `h` whose first stage `k1 = f(x)` is already known: the same result as [`rk4_step`].
#[inline]
pub fn rk4_step_from<S: StateVector, F: FnMut(&S) -> S>(x: &S, h: f64, k1: &S, mut f: F) -> S {
    let k2 = f(&x.add_scaled(0.5 * h, k1));
    let k3 = f(&x.add_scaled(0.5 * h, &k2));
    let k4 = f(&x.add_scaled(h, &k3));
    x.rk4_combine(h, k1, &k2, &k3, &k4)
}

/// `n` RK4 steps covering `duration` (step `duration / n`).
pub fn rk4_integrate<S: StateVector, F: FnMut(&S) -> S>(
    x: &S,
    duration: f64,
    n: u32,
    mut f: F,
) -> S {
    let h = duration / f64::from(n.max(1));
    let mut y = *x;
    for _ in 0..n.max(1) {
        y = rk4_step(&y, h, &mut f);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourth_order_on_exponential_decay() {
        // dx/dt = -x from 1 over 1 s: the error must shrink ~16x when the step halves.
        let exact = libm::exp(-1.0);
        let err = |n| (rk4_integrate(&[1.0], 1.0, n, |x: &[f64; 1]| [-x[0]])[0] - exact).abs();
        let (e10, e20) = (err(10), err(20));
        assert!(e10 < 1e-6, "{e10}");
        let ratio = e10 / e20;
        assert!(ratio > 14.0 && ratio < 18.0, "{ratio}");
    }

    crate::state_vector! {
        /// A test oscillator.
        pub struct Osc {
            pub x,
            pub v,
        }
    }

    #[test]
    fn struct_states_integrate_like_arrays() {
        let f = |s: &Osc| Osc { x: s.v, v: -s.x };
        let g = |s: &[f64; 2]| [s[1], -s[0]];
        let a = rk4_integrate(&Osc { x: 1.0, v: 0.0 }, 6.0, 600, f);
        let b = rk4_integrate(&[1.0, 0.0], 6.0, 600, g);
        assert_eq!(a.to_array(), b);
        assert!((a.x - libm::cos(6.0)).abs() < 1e-9);
        assert_eq!(Osc::NAMES, &["x", "v"]);
        assert_eq!(Osc::LEN, 2);
    }
}
