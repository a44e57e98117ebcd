//! Counting the work of one RK4 step: a scalar that counts every operation the generic step
//! performs on it (the same code the f32, f64 and SIMD paths run), so the figures in
//! BENCHMARKS.md are measured from the code, not estimated.

// The operator impls bump a counter with `+=`: that is the point, not a slip.
#![allow(clippy::suspicious_arithmetic_impl)]

use crate::real::Real;
use std::cell::Cell;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Operation counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Ops {
    pub add: u64,
    pub mul: u64,
    pub div: u64,
    pub sqrt: u64,
    pub sin: u64,
    pub cos: u64,
    /// Joint `(sin, cos)` of one argument.
    pub sincos: u64,
    pub exp: u64,
    /// Comparisons, selects, abs, floor, min/max.
    pub other: u64,
}

impl Ops {
    /// Floating-point operations counting add, mul, div and sqrt as one each (special
    /// functions listed apart).
    pub fn flops(&self) -> u64 {
        self.add + self.mul + self.div + self.sqrt
    }
}

thread_local! {
    static OPS: Cell<Ops> = Cell::new(Ops::default());
}

fn bump(f: impl FnOnce(&mut Ops)) {
    OPS.with(|c| {
        let mut o = c.get();
        f(&mut o);
        c.set(o);
    });
}

/// Reset the counters of this thread.
pub fn reset() {
    OPS.with(|c| c.set(Ops::default()));
}

/// The counters of this thread.
pub fn read() -> Ops {
    OPS.with(|c| c.get())
}

/// An `f64` that counts what is done with it.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Counted(pub f64);

macro_rules! binop {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt, $field:ident) => {
        impl $tr for Counted {
            type Output = Counted;
            fn $f(self, o: Counted) -> Counted {
                bump(|c| c.$field += 1);
                Counted(self.0 $op o.0)
            }
        }
        impl $tra for Counted {
            fn $fa(&mut self, o: Counted) {
                *self = *self $op o;
            }
        }
    };
}
binop!(Add, add, AddAssign, add_assign, +, add);
binop!(Sub, sub, SubAssign, sub_assign, -, add);
binop!(Mul, mul, MulAssign, mul_assign, *, mul);
impl Div for Counted {
    type Output = Counted;
    fn div(self, o: Counted) -> Counted {
        bump(|c| c.div += 1);
        Counted(self.0 / o.0)
    }
}
impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        Counted(-self.0)
    }
}

impl Real for Counted {
    type Mask = bool;
    const LANES: usize = 1;
    fn c(x: f64) -> Self {
        Counted(x)
    }
    fn sin(self) -> Self {
        bump(|c| c.sin += 1);
        Counted(self.0.sin())
    }
    fn sin_cos_small(self) -> (Self, Self) {
        self.sin_cos()
    }
    fn sin_turns(self) -> Self {
        bump(|c| c.sin += 1);
        Counted((std::f64::consts::TAU * self.0).sin())
    }
    fn cos(self) -> Self {
        bump(|c| c.cos += 1);
        Counted(self.0.cos())
    }
    fn sin_cos(self) -> (Self, Self) {
        bump(|c| c.sincos += 1);
        (Counted(self.0.sin()), Counted(self.0.cos()))
    }
    fn exp(self) -> Self {
        bump(|c| c.exp += 1);
        Counted(self.0.exp())
    }
    fn exp_nonpos(self) -> Self {
        self.exp()
    }
    fn exp2_nonpos(self) -> Self {
        bump(|c| c.exp += 1);
        Counted(self.0.max(-126.0).exp2())
    }
    fn sqrt(self) -> Self {
        bump(|c| c.sqrt += 1);
        Counted(self.0.sqrt())
    }
    /// Counted as one mul and one add (two flops), as the flop-equivalents count an FMA.
    fn mul_add(self, a: Self, b: Self) -> Self {
        bump(|c| {
            c.mul += 1;
            c.add += 1;
        });
        Counted(self.0.mul_add(a.0, b.0))
    }
    fn abs(self) -> Self {
        bump(|c| c.other += 1);
        Counted(self.0.abs())
    }
    fn floor(self) -> Self {
        bump(|c| c.other += 1);
        Counted(self.0.floor())
    }
    fn max(self, o: Self) -> Self {
        bump(|c| c.other += 1);
        if self.0 > o.0 {
            self
        } else {
            o
        }
    }
    fn min(self, o: Self) -> Self {
        bump(|c| c.other += 1);
        if self.0 < o.0 {
            self
        } else {
            o
        }
    }
    fn lt(self, o: Self) -> bool {
        bump(|c| c.other += 1);
        self.0 < o.0
    }
    fn gt(self, o: Self) -> bool {
        bump(|c| c.other += 1);
        self.0 > o.0
    }
    fn ge(self, o: Self) -> bool {
        bump(|c| c.other += 1);
        self.0 >= o.0
    }
    fn select(m: bool, a: Self, b: Self) -> Self {
        bump(|c| c.other += 1);
        if m {
            a
        } else {
            b
        }
    }
    fn finite(self) -> bool {
        bump(|c| c.other += 1);
        self.0.is_finite()
    }
    fn and(a: bool, b: bool) -> bool {
        a && b
    }
    fn or(a: bool, b: bool) -> bool {
        a || b
    }
    fn not(a: bool) -> bool {
        !a
    }
    fn all(m: bool) -> bool {
        m
    }
    fn any(m: bool) -> bool {
        m
    }
    fn lane(self, _i: usize) -> f64 {
        self.0
    }
    fn from_lanes(xs: &[f64]) -> Self {
        Counted(xs[0])
    }
}

/// The operations of one RK4 step of `kind` (continuous mode, at step 1 of the paper run).
pub fn ops_per_step(kind: crate::control::ControllerKind) -> anyhow::Result<Ops> {
    use crate::sim::{step, Batch, Mode, State, StepConsts};
    let b = Batch::paper(kind, Mode::Continuous, 1e-4, 0.01)?;
    let c = StepConsts::<Counted>::of(&b);
    let plant = b.plants[0].to::<Counted>();
    let gains = b.controllers[0].to::<Counted>();
    let mut st = State::initial(&plant, &gains);
    let r = |j: usize| b.reference.sample::<Counted>(j);
    step(&c, &plant, &gains, &mut st, 0, &r(0), &r(1), &r(2));
    reset();
    step(&c, &plant, &gains, &mut st, 1, &r(2), &r(3), &r(4));
    Ok(read())
}
