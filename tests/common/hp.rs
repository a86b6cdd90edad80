//! High-precision numbers for the multi-precision reference tests
//! (`tests/multiprecision.rs`, `tests/multiprecision_compliant.rs`):
//! `astro-float` at 320 bits behind a small wrapper, and the measure of an
//! f64 result's distance from a reference value. Each test crate uses part
//! of it, hence the `dead_code` allowance.
#![allow(dead_code)]

use std::cell::RefCell;
use std::ops::{Add, Div, Mul, Neg, Sub};

use astro_float::{BigFloat, Consts, RoundingMode};

/// Working precision, bits (about 96 decimal digits).
pub const PREC: usize = 320;
const RM: RoundingMode = RoundingMode::ToEven;

thread_local! {
    static CONSTS: RefCell<Consts> = RefCell::new(Consts::new().expect("astro-float constants cache"));
}

/// A high-precision number with arithmetic at `PREC` bits.
#[derive(Clone, Debug)]
pub struct Hp(BigFloat);

impl Hp {
    /// Exact: every f64 is representable at 320 bits.
    pub fn f(x: f64) -> Self {
        Hp(BigFloat::from_f64(x, PREC))
    }

    pub fn exp(&self) -> Self {
        Hp(CONSTS.with(|cc| self.0.exp(PREC, RM, &mut cc.borrow_mut())))
    }

    pub fn abs(&self) -> Self {
        Hp(self.0.abs())
    }

    /// Nearest f64, through a 96-digit decimal string (`str::parse` rounds
    /// correctly; the double rounding matters only within 1e-96 of a tie).
    pub fn to_f64(&self) -> f64 {
        assert!(!self.0.is_nan(), "NaN in the reference: {:?}", self.0.err());
        self.0.to_string().parse().expect("a decimal number")
    }

    pub fn lt(&self, other: &Hp) -> bool {
        self.0 < other.0
    }

    pub fn is_positive(&self) -> bool {
        self.0.is_positive() && !self.0.is_zero()
    }

    pub fn is_zero(&self) -> bool {
        self.0.is_zero()
    }
}

macro_rules! hp_binop {
    ($trait:ident, $method:ident) => {
        impl $trait<&Hp> for &Hp {
            type Output = Hp;
            fn $method(self, rhs: &Hp) -> Hp {
                Hp(self.0.$method(&rhs.0, PREC, RM))
            }
        }
        impl $trait<Hp> for Hp {
            type Output = Hp;
            fn $method(self, rhs: Hp) -> Hp {
                (&self).$method(&rhs)
            }
        }
        impl $trait<&Hp> for Hp {
            type Output = Hp;
            fn $method(self, rhs: &Hp) -> Hp {
                (&self).$method(rhs)
            }
        }
        impl $trait<Hp> for &Hp {
            type Output = Hp;
            fn $method(self, rhs: Hp) -> Hp {
                self.$method(&rhs)
            }
        }
    };
}
hp_binop!(Add, add);
hp_binop!(Sub, sub);
hp_binop!(Mul, mul);
hp_binop!(Div, div);

impl Neg for Hp {
    type Output = Hp;
    fn neg(self) -> Hp {
        Hp(BigFloat::neg(&self.0))
    }
}

impl Neg for &Hp {
    type Output = Hp;
    fn neg(self) -> Hp {
        Hp(BigFloat::neg(&self.0))
    }
}

/// Largest relative difference and its size in ulps of the f64 value.
#[derive(Debug, Default, Clone, Copy)]
pub struct Worst {
    pub rel: f64,
    pub ulps: f64,
}

impl Worst {
    /// Records `got` against `want`, the difference relative to `scale`.
    pub fn note(&mut self, got: f64, want: &Hp, scale: f64) -> f64 {
        let diff = &Hp::f(got) - want;
        let rel = (diff.abs() / Hp::f(scale)).to_f64();
        let ulp = got.abs().next_up() - got.abs();
        let ulps = (diff.abs() / Hp::f(ulp)).to_f64();
        self.rel = self.rel.max(rel);
        self.ulps = self.ulps.max(ulps);
        rel
    }
}
