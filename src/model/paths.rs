//! The user's own paths (host side, f64): point-to-point moves with minimum-jerk profiles,
//! and waypoints through a clamped cubic spline, in task space `(x, y)` or in joint space
//! `(q1, q2)`. Each is evaluated with its first two time derivatives in closed form, so the
//! joint reference built from it by [`super::kinematics::Reference::build`] has `q̈_d` without
//! finite differences, and tabulated at every half step exactly as the cosine family is:
//! the kernel never sees the path, only the shared table.

/// Position, velocity and acceleration of a two-component signal at one time.
pub type Motion = ([f64; 2], [f64; 2], [f64; 2]);

/// The minimum-jerk (quintic) profile `s(u) = 10u³ − 15u⁴ + 6u⁵` on `u ∈ [0, 1]` and its
/// first two derivatives in `u`: `s(0) = 0`, `s(1) = 1`, `s' = s'' = 0` at both ends, the
/// peak `s'(1/2) = 15/8`.
pub fn min_jerk(u: f64) -> (f64, f64, f64) {
    let u = u.clamp(0.0, 1.0);
    let u2 = u * u;
    let u3 = u2 * u;
    (
        u3 * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - 2.0 * u + u2),
        60.0 * u * (1.0 - 3.0 * u + 2.0 * u2),
    )
}

/// A sequence of points visited in order: the arm rests `dwell[i]` seconds at point `i`,
/// then moves to point `i + 1` along a straight line with a minimum-jerk profile lasting
/// `move_time[i]`; after the last point it rests there. Rest-to-rest, so velocity and
/// acceleration are continuous everywhere (zero at every point).
#[derive(Debug, Clone, PartialEq)]
pub struct PointToPoint {
    pub points: Vec<[f64; 2]>,
    /// One per move (`points.len() − 1`), s, each > 0.
    pub move_time: Vec<f64>,
    /// One per point (the last one only delays nothing after it), s, each ≥ 0.
    pub dwell: Vec<f64>,
}

impl PointToPoint {
    /// Position, velocity and acceleration at `t` (`t < 0` rests at the first point).
    pub fn eval(&self, t: f64) -> Motion {
        let z = [0.0; 2];
        let mut t0 = 0.0;
        for i in 0..self.points.len() - 1 {
            let start = t0 + self.dwell[i];
            let end = start + self.move_time[i];
            if t < start {
                return (self.points[i], z, z);
            }
            if t < end {
                let d = self.move_time[i];
                let (s, ds, dds) = min_jerk((t - start) / d);
                let (a, b) = (self.points[i], self.points[i + 1]);
                let dx = [b[0] - a[0], b[1] - a[1]];
                return (
                    [a[0] + s * dx[0], a[1] + s * dx[1]],
                    [ds / d * dx[0], ds / d * dx[1]],
                    [dds / (d * d) * dx[0], dds / (d * d) * dx[1]],
                );
            }
            t0 = end;
        }
        (*self.points.last().expect("at least two points"), z, z)
    }
}

/// A clamped cubic spline through `(t_i, y_i)` with zero slope at both ends (the path starts
/// and ends at rest): `C²`, so the acceleration is continuous between the first and last
/// rows. Before the first row and after the last it holds the end point (velocity and
/// acceleration 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    pub t: Vec<f64>,
    pub y: Vec<[f64; 2]>,
    /// Second derivative at each knot.
    m: Vec<[f64; 2]>,
}

impl Spline {
    /// Needs at least two knots with strictly increasing, finite `t` (callers check, with row
    /// numbers, in [`parse_waypoints`]).
    pub fn new(t: Vec<f64>, y: Vec<[f64; 2]>) -> Spline {
        let n = t.len();
        assert!(n >= 2 && y.len() == n, "spline needs ≥ 2 knots");
        let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let mut m = vec![[0.0; 2]; n];
        for c in 0..2 {
            // Tridiagonal system for the knot second derivatives (clamped, zero end slopes),
            // solved by the Thomas algorithm: sub a, diagonal b, super cc, right side r.
            let slope = |i: usize| (y[i + 1][c] - y[i][c]) / h[i];
            let mut b = vec![0.0; n];
            let mut cc = vec![0.0; n];
            let mut r = vec![0.0; n];
            let mut a = vec![0.0; n];
            b[0] = 2.0 * h[0];
            cc[0] = h[0];
            r[0] = 6.0 * slope(0);
            for i in 1..n - 1 {
                a[i] = h[i - 1];
                b[i] = 2.0 * (h[i - 1] + h[i]);
                cc[i] = h[i];
                r[i] = 6.0 * (slope(i) - slope(i - 1));
            }
            a[n - 1] = h[n - 2];
            b[n - 1] = 2.0 * h[n - 2];
            r[n - 1] = -6.0 * slope(n - 2);
            for i in 1..n {
                let w = a[i] / b[i - 1];
                b[i] -= w * cc[i - 1];
                r[i] -= w * r[i - 1];
            }
            m[n - 1][c] = r[n - 1] / b[n - 1];
            for i in (0..n - 1).rev() {
                m[i][c] = (r[i] - cc[i] * m[i + 1][c]) / b[i];
            }
        }
        Spline { t, y, m }
    }

    /// Value, first and second derivative at `t`.
    pub fn eval(&self, t: f64) -> Motion {
        let n = self.t.len();
        let z = [0.0; 2];
        if t <= self.t[0] {
            return (self.y[0], z, z);
        }
        if t >= self.t[n - 1] {
            return (self.y[n - 1], z, z);
        }
        // The interval [t_i, t_{i+1}) holding t.
        let i = self.t.partition_point(|&k| k <= t) - 1;
        let h = self.t[i + 1] - self.t[i];
        let a = (self.t[i + 1] - t) / h;
        let b = (t - self.t[i]) / h;
        let (mut p, mut v, mut acc) = (z, z, z);
        for c in 0..2 {
            let (y0, y1) = (self.y[i][c], self.y[i + 1][c]);
            let (m0, m1) = (self.m[i][c], self.m[i + 1][c]);
            p[c] = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
            v[c] = (y1 - y0) / h + (-(3.0 * a * a - 1.0) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
            acc[c] = a * m0 + b * m1;
        }
        (p, v, acc)
    }
}

/// Parse a waypoint CSV: rows `t, a, b` (seconds, then metres or radians), an optional
/// header line, `#` comments and blank lines ignored. Each error is one line naming the
/// file's line (`row 7: ...`): a wrong column count, a value that is not a finite number,
/// `t` not strictly increasing, fewer than two rows. `check` validates each point (the
/// caller's workspace check), its error gets the row prefix.
pub fn parse_waypoints(
    text: &str,
    check: &dyn Fn([f64; 2]) -> Result<(), String>,
) -> Result<(Vec<f64>, Vec<[f64; 2]>), String> {
    let mut ts = Vec::new();
    let mut ys = Vec::new();
    let mut header_seen = false;
    for (ln, line) in text.lines().enumerate() {
        let row = ln + 1;
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != 3 {
            return Err(format!(
                "row {row}: expected 3 columns (t, then two coordinates), got {}",
                cells.len()
            ));
        }
        let nums: Vec<Option<f64>> = cells.iter().map(|c| c.parse::<f64>().ok()).collect();
        if nums.iter().all(Option::is_none) && ts.is_empty() && !header_seen {
            header_seen = true;
            continue;
        }
        let mut v = [0.0; 3];
        for (j, (c, x)) in cells.iter().zip(&nums).enumerate() {
            match x {
                Some(x) if x.is_finite() => v[j] = *x,
                _ => {
                    return Err(format!(
                        "row {row}: column {} is not a finite number (got '{c}')",
                        j + 1
                    ))
                }
            }
        }
        if v[0] < 0.0 {
            return Err(format!("row {row}: t = {} must be ≥ 0", v[0]));
        }
        if let Some(&prev) = ts.last() {
            if v[0] <= prev {
                return Err(format!(
                    "row {row}: t = {} is not after the previous row's t = {prev} (rows must be sorted by strictly increasing t)",
                    v[0]
                ));
            }
        }
        check([v[1], v[2]]).map_err(|m| format!("row {row}: {m}"))?;
        ts.push(v[0]);
        ys.push([v[1], v[2]]);
    }
    if ts.len() < 2 {
        return Err(format!(
            "needs at least two waypoint rows (got {})",
            ts.len()
        ));
    }
    Ok((ts, ys))
}
