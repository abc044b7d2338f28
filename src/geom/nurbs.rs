//! NURBS curves and surfaces with exact derivatives up to second order.
//!
//! Follows Piegl & Tiller, *The NURBS Book* (2nd ed.): A2.1 (span), A2.3 (basis derivatives),
//! A4.2 / A4.4 (rational derivatives from homogeneous ones).
//!
//! Contract: evaluation is defined on the valid span `[knots[p], knots[n+1]]` (n + 1 control
//! points), so unclamped and "periodic" (wrapped control net) knot vectors evaluate correctly;
//! parameters outside it are clamped, never NaN. Our own code rather than truck-geometry's
//! because truck-geometry 0.5.0 gets `uuder`/`vvder` wrong by a factor (p - 1) for p >= 3 and
//! evaluates unclamped knot vectors to NaN; the tests compare against truck-geometry where it is
//! right and against finite differences everywhere.

use glam::{DVec3, DVec4};

/// Expands STEP's (distinct knots, multiplicities) into a full knot vector.
pub fn expand_knots(knots: &[f64], mults: &[i64]) -> Vec<f64> {
    let mut out = Vec::new();
    for (k, m) in knots.iter().zip(mults) {
        for _ in 0..(*m).max(0) {
            out.push(*k);
        }
    }
    out
}

/// Checks a knot vector against a degree and a control point count.
pub fn validate_knots(degree: usize, n_ctrl: usize, knots: &[f64]) -> Result<(), String> {
    if degree == 0 || degree > MAX_DEGREE {
        return Err(format!(
            "degree {degree} is not supported (1 to {MAX_DEGREE})"
        ));
    }
    if n_ctrl < degree + 1 {
        return Err(format!(
            "{n_ctrl} control points are too few for degree {degree}"
        ));
    }
    if knots.len() != n_ctrl + degree + 1 {
        return Err(format!(
            "{} knots for {} control points of degree {} (expected {})",
            knots.len(),
            n_ctrl,
            degree,
            n_ctrl + degree + 1
        ));
    }
    if knots.iter().any(|k| !k.is_finite()) {
        return Err("knot vector holds a non-finite value".into());
    }
    if knots.windows(2).any(|w| w[1] < w[0]) {
        return Err("knot vector decreases".into());
    }
    if knots[n_ctrl] <= knots[degree] {
        return Err("knot vector has an empty valid span".into());
    }
    Ok(())
}

/// Knot span index i with knots[i] <= t < knots[i+1], restricted to the valid span (A2.1).
fn find_span(degree: usize, n_ctrl: usize, t: f64, knots: &[f64]) -> usize {
    let n = n_ctrl - 1;
    if t >= knots[n + 1] {
        // Last non-empty span.
        let mut i = n;
        while i > degree && knots[i] >= knots[n + 1] {
            i -= 1;
        }
        return i;
    }
    if t <= knots[degree] {
        let mut i = degree;
        while i < n && knots[i + 1] <= knots[degree] {
            i += 1;
        }
        return i;
    }
    let (mut lo, mut hi) = (degree, n + 1);
    let mut mid = (lo + hi) / 2;
    while t < knots[mid] || t >= knots[mid + 1] {
        if t < knots[mid] {
            hi = mid;
        } else {
            lo = mid;
        }
        mid = (lo + hi) / 2;
    }
    mid
}

/// The highest degree evaluated (OpenCASCADE's limit too); basis arrays live on the stack.
pub const MAX_DEGREE: usize = 25;
const NB: usize = MAX_DEGREE + 1;
/// Basis arrays for degrees below 8 (nearly every CAD surface): the tables of A2.3 sized for
/// degree 25 are 5 kB, and zeroing them was a third of reading a B-spline-heavy file. Same
/// arithmetic on the same entries, so the same values.
const NB_SMALL: usize = 8;
/// Basis arrays for degrees 8 to 15 (lofts through many sections: fixtures/lofted.step is of
/// degree 9, and zeroing the degree-25 tables was 15% of meshing it).
const NB_MID: usize = 16;

/// Basis function values and derivatives up to order 2 at `t` on `span`:
/// `out[k][j]` = k-th derivative of N_{span-p+j, p}; N > p.
#[derive(Clone, Copy)]
struct Basis<const N: usize> {
    d: [[f64; N]; 3],
}

/// Slots of [`cached_ders2`]'s table (per thread).
const BASIS_SLOTS: usize = 1024;

/// A key of [`cached_ders2`]: t, p and the 2p knots A2.3 reads (knots[span+1-p..=span+p]),
/// as bits.
type BasisKey = [u64; 2 * NB_SMALL];

thread_local! {
    static DERS_TABLE: std::cell::RefCell<Vec<Option<(BasisKey, Basis<NB_SMALL>)>>> =
        std::cell::RefCell::new(vec![None; BASIS_SLOTS]);
}

/// The key of the basis of degree `p` at `t` on `span`, and its slot.
fn basis_key(span: usize, t: f64, p: usize, knots: &[f64]) -> (BasisKey, usize) {
    let mut key: BasisKey = [0; 2 * NB_SMALL];
    key[0] = t.to_bits();
    key[1] = p as u64;
    for (k, x) in knots[span + 1 - p..=span + p].iter().enumerate() {
        key[2 + k] = x.to_bits();
    }
    let mut h: u64 = 0;
    for x in &key[..2 + 2 * p] {
        h = (h.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
    (key, (h >> 40) as usize % BASIS_SLOTS)
}

/// [`basis_ders2`] for degrees below [`NB_SMALL`], remembered per thread by everything it
/// reads (t, p and the knots of the span), so a hit returns the very values a computation
/// would. Surfaces are mostly evaluated on grids (the metric's background grid, its grading,
/// the boundary's samples), where every u and every v recurs along a row or a column; the
/// basis was a third of meshing a B-spline-heavy file (tough2nd_sw2016: 26% of the samples in
/// basis_ders2, 40% of the meshing stages in the metric's grid).
fn cached_ders2(span: usize, t: f64, p: usize, knots: &[f64]) -> Basis<NB_SMALL> {
    let (key, slot) = basis_key(span, t, p, knots);
    DERS_TABLE.with(|table| {
        let mut table = table.borrow_mut();
        if let Some((k, b)) = &table[slot]
            && *k == key
        {
            return *b;
        }
        let b = basis_ders2::<NB_SMALL>(span, t, p, knots);
        table[slot] = Some((key, b));
        b
    })
}

impl<const N: usize> Basis<N> {
    #[inline]
    fn get(&self, k: usize, j: usize) -> f64 {
        self.d[k][j]
    }
}

/// Basis functions only (A2.2).
fn basis_funs<const N: usize>(span: usize, t: f64, p: usize, knots: &[f64], n: &mut [f64; N]) {
    let mut left = [0.0; N];
    let mut right = [0.0; N];
    n[0] = 1.0;
    for j in 1..=p {
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            let den = right[r + 1] + left[j - r];
            let temp = if den != 0.0 { n[r] / den } else { 0.0 };
            n[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        n[j] = saved;
    }
}

/// Basis functions and their derivatives up to order 2 (A2.3): `d[k][j]` is the k-th
/// derivative of N_{span-p+j, p}. Only the (p+1)^2 corner of the table is used.
fn basis_ders2<const N: usize>(span: usize, t: f64, p: usize, knots: &[f64]) -> Basis<N> {
    let mut ndu = [[0.0f64; N]; N];
    let mut left = [0.0; N];
    let mut right = [0.0; N];
    ndu[0][0] = 1.0;
    for j in 1..=p {
        left[j] = t - knots[span + 1 - j];
        right[j] = knots[span + j] - t;
        let mut saved = 0.0;
        for r in 0..j {
            ndu[j][r] = right[r + 1] + left[j - r];
            let temp = if ndu[j][r] != 0.0 {
                ndu[r][j - 1] / ndu[j][r]
            } else {
                0.0
            };
            ndu[r][j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j][j] = saved;
    }
    let mut d = [[0.0; N]; 3];
    for j in 0..=p {
        d[0][j] = ndu[j][p];
    }
    let mut a = [[0.0; N]; 2];
    for r in 0..=p {
        let (mut s1, mut s2) = (0usize, 1usize);
        a[0][0] = 1.0;
        for k in 1..=2usize.min(p) {
            let mut dk = 0.0;
            let rk = r as isize - k as isize;
            let pk = p - k;
            if r >= k {
                let rk = rk as usize;
                a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
                dk = a[s2][0] * ndu[rk][pk];
            }
            let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
            let j2 = if (r as isize) - 1 <= pk as isize {
                k - 1
            } else {
                p - r
            };
            for j in j1..=j2 {
                let idx = (rk + j as isize) as usize;
                a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                dk += a[s2][j] * ndu[idx][pk];
            }
            if r <= pk {
                a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                dk += a[s2][k] * ndu[r][pk];
            }
            d[k][r] = dk;
            std::mem::swap(&mut s1, &mut s2);
        }
    }
    let mut factor = p as f64;
    for (k, row) in d.iter_mut().enumerate().skip(1) {
        for v in row.iter_mut().take(p + 1) {
            *v *= factor;
        }
        factor *= p.saturating_sub(k) as f64;
    }
    Basis { d }
}

/// A (possibly rational) B-spline curve in 3D. Control points are stored homogeneous
/// (w x, w y, w z, w) so rational and polynomial curves share one code path.
#[derive(Debug, Clone)]
pub struct NurbsCurve {
    /// Degree p.
    pub degree: usize,
    /// The full knot vector.
    pub knots: Vec<f64>,
    /// Control points in homogeneous form (w x, w y, w z, w).
    pub ctrl: Vec<DVec4>,
    /// Whether any weight differs from 1.
    pub rational: bool,
}

impl NurbsCurve {
    /// `weights` empty means polynomial.
    pub fn new(
        degree: usize,
        knots: Vec<f64>,
        points: &[DVec3],
        weights: &[f64],
    ) -> Result<Self, String> {
        validate_knots(degree, points.len(), &knots)?;
        if !weights.is_empty() && weights.len() != points.len() {
            return Err(format!(
                "{} weights for {} control points",
                weights.len(),
                points.len()
            ));
        }
        if weights.iter().any(|w| !(*w > 0.0) || !w.is_finite()) {
            return Err("a weight is not positive".into());
        }
        if points.iter().any(|p| !p.is_finite()) {
            return Err("a control point is not finite".into());
        }
        let rational = !weights.is_empty() && weights.iter().any(|w| (w - weights[0]).abs() > 0.0);
        let ctrl = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let w = if rational { weights[i] } else { 1.0 };
                (*p * w).extend(w)
            })
            .collect();
        Ok(Self {
            degree,
            knots,
            ctrl,
            rational,
        })
    }

    /// The parameter range.
    pub fn range(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.ctrl.len()])
    }

    /// Number of non-empty knot spans in the valid range.
    pub fn span_count(&self) -> usize {
        let (a, b) = (self.degree, self.ctrl.len());
        (a..b)
            .filter(|&i| self.knots[i + 1] > self.knots[i])
            .count()
    }

    /// C(t), C'(t), C''(t).
    pub fn eval2(&self, t: f64) -> [DVec3; 3] {
        if self.degree < NB_SMALL {
            self.eval2_n::<NB_SMALL>(t)
        } else if self.degree < NB_MID {
            self.eval2_n::<NB_MID>(t)
        } else {
            self.eval2_n::<NB>(t)
        }
    }

    fn eval2_n<const N: usize>(&self, t: f64) -> [DVec3; 3] {
        let (a, b) = self.range();
        let t = t.clamp(a, b);
        let p = self.degree;
        let span = find_span(p, self.ctrl.len(), t, &self.knots);
        let n = basis_ders2::<N>(span, t, p, &self.knots);
        let mut h = [DVec4::ZERO; 3];
        for j in 0..=p {
            let c = self.ctrl[span - p + j];
            for (k, hk) in h.iter_mut().enumerate() {
                *hk += c * n.get(k, j);
            }
        }
        rational_curve(h)
    }

    /// C(t), from the basis functions alone (A4.1): a point asked for its own sake needs no
    /// derivatives (points were most of reading an IGES file's sewing and loops).
    pub fn point(&self, t: f64) -> DVec3 {
        if self.degree < NB_SMALL {
            self.point_n::<NB_SMALL>(t)
        } else if self.degree < NB_MID {
            self.point_n::<NB_MID>(t)
        } else {
            self.point_n::<NB>(t)
        }
    }

    fn point_n<const N: usize>(&self, t: f64) -> DVec3 {
        let (a, b) = self.range();
        let t = t.clamp(a, b);
        let p = self.degree;
        let span = find_span(p, self.ctrl.len(), t, &self.knots);
        let mut n = [0.0; N];
        basis_funs(span, t, p, &self.knots, &mut n);
        let mut h = DVec4::ZERO;
        for (j, bj) in n.iter().enumerate().take(p + 1) {
            h += self.ctrl[span - p + j] * *bj;
        }
        h.truncate() / h.w
    }
}

/// C^(k) from homogeneous derivatives A^(k), w^(k) (A4.2).
fn rational_curve(h: [DVec4; 3]) -> [DVec3; 3] {
    let w = [h[0].w, h[1].w, h[2].w];
    let a = [h[0].truncate(), h[1].truncate(), h[2].truncate()];
    let c0 = a[0] / w[0];
    let c1 = (a[1] - w[1] * c0) / w[0];
    let c2 = (a[2] - 2.0 * w[1] * c1 - w[2] * c0) / w[0];
    [c0, c1, c2]
}

/// A (possibly rational) tensor-product B-spline surface; `ctrl[i][j]` has u index i.
#[derive(Debug, Clone)]
pub struct NurbsSurface {
    /// Degree in u.
    pub degree_u: usize,
    /// Degree in v.
    pub degree_v: usize,
    /// Knots in u.
    pub knots_u: Vec<f64>,
    /// Knots in v.
    pub knots_v: Vec<f64>,
    /// Control points, `ctrl[i][j]` with u index i, homogeneous.
    pub ctrl: Vec<Vec<DVec4>>,
    /// Whether any weight differs from 1.
    pub rational: bool,
}

/// Point and partial derivatives of a surface at (u, v).
#[derive(Debug, Clone, Copy, Default)]
pub struct SurfaceDerivs {
    /// S.
    pub p: DVec3,
    /// dS/du.
    pub su: DVec3,
    /// dS/dv.
    pub sv: DVec3,
    /// d2S/du2.
    pub suu: DVec3,
    /// d2S/dudv.
    pub suv: DVec3,
    /// d2S/dv2.
    pub svv: DVec3,
}

impl NurbsSurface {
    /// A surface from its degrees, knots, control points and (optional) weights, checked.
    pub fn new(
        degree_u: usize,
        degree_v: usize,
        knots_u: Vec<f64>,
        knots_v: Vec<f64>,
        points: &[Vec<DVec3>],
        weights: &[Vec<f64>],
    ) -> Result<Self, String> {
        let nu = points.len();
        let nv = points.first().map_or(0, |r| r.len());
        if points.iter().any(|r| r.len() != nv) {
            return Err("control net rows have different lengths".into());
        }
        validate_knots(degree_u, nu, &knots_u).map_err(|e| format!("u: {e}"))?;
        validate_knots(degree_v, nv, &knots_v).map_err(|e| format!("v: {e}"))?;
        if !weights.is_empty() && (weights.len() != nu || weights.iter().any(|r| r.len() != nv)) {
            return Err("weight net does not match the control net".into());
        }
        let flat_w: Vec<f64> = weights.iter().flatten().copied().collect();
        if flat_w.iter().any(|w| !(*w > 0.0) || !w.is_finite()) {
            return Err("a weight is not positive".into());
        }
        if points.iter().flatten().any(|p| !p.is_finite()) {
            return Err("a control point is not finite".into());
        }
        let rational = flat_w.iter().any(|w| (w - flat_w[0]).abs() > 0.0);
        let ctrl = points
            .iter()
            .enumerate()
            .map(|(i, row)| {
                row.iter()
                    .enumerate()
                    .map(|(j, p)| {
                        let w = if rational { weights[i][j] } else { 1.0 };
                        (*p * w).extend(w)
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            degree_u,
            degree_v,
            knots_u,
            knots_v,
            ctrl,
            rational,
        })
    }

    /// The parameter range in u.
    pub fn range_u(&self) -> (f64, f64) {
        (self.knots_u[self.degree_u], self.knots_u[self.ctrl.len()])
    }

    /// The parameter range in v.
    pub fn range_v(&self) -> (f64, f64) {
        (
            self.knots_v[self.degree_v],
            self.knots_v[self.ctrl[0].len()],
        )
    }

    /// Non-empty knot spans in u and v.
    pub fn span_counts(&self) -> (usize, usize) {
        let count = |k: &[f64], p: usize, n: usize| (p..n).filter(|&i| k[i + 1] > k[i]).count();
        (
            count(&self.knots_u, self.degree_u, self.ctrl.len()),
            count(&self.knots_v, self.degree_v, self.ctrl[0].len()),
        )
    }

    /// (u, v) clamped to the surface's range, and the knot spans holding them.
    fn spans(&self, u: f64, v: f64) -> (f64, f64, usize, usize) {
        let (u0, u1) = self.range_u();
        let (v0, v1) = self.range_v();
        let (u, v) = (u.clamp(u0, u1), v.clamp(v0, v1));
        let su = find_span(self.degree_u, self.ctrl.len(), u, &self.knots_u);
        let sv = find_span(self.degree_v, self.ctrl[0].len(), v, &self.knots_v);
        (u, v, su, sv)
    }

    /// S and its derivatives to order two at (u, v).
    pub fn derivs(&self, u: f64, v: f64) -> SurfaceDerivs {
        let (u, v, su, sv) = self.spans(u, v);
        let (p, q) = (self.degree_u, self.degree_v);
        if p.max(q) < NB_SMALL {
            let nu = cached_ders2(su, u, p, &self.knots_u);
            let nv = cached_ders2(sv, v, q, &self.knots_v);
            self.derivs_from(su, sv, &nu, &nv)
        } else if p.max(q) < NB_MID {
            self.derivs_n::<NB_MID>(u, v)
        } else {
            self.derivs_n::<NB>(u, v)
        }
    }

    /// [`NurbsSurface::derivs`] with basis tables of size N, computed afresh.
    fn derivs_n<const N: usize>(&self, u: f64, v: f64) -> SurfaceDerivs {
        let (u, v, su, sv) = self.spans(u, v);
        let (p, q) = (self.degree_u, self.degree_v);
        let nu = basis_ders2::<N>(su, u, p, &self.knots_u);
        let nv = basis_ders2::<N>(sv, v, q, &self.knots_v);
        self.derivs_from(su, sv, &nu, &nv)
    }

    /// The derivatives from the basis tables of spans `su`, `sv`.
    fn derivs_from<const N: usize>(
        &self,
        su: usize,
        sv: usize,
        nu: &Basis<N>,
        nv: &Basis<N>,
    ) -> SurfaceDerivs {
        let (p, q) = (self.degree_u, self.degree_v);
        // h[k][l] = d^{k+l} A / du^k dv^l (homogeneous), k + l <= 2.
        let mut h = [[DVec4::ZERO; 3]; 3];
        for i in 0..=p {
            let row = &self.ctrl[su - p + i];
            let mut tmp = [DVec4::ZERO; 3];
            for j in 0..=q {
                let c = row[sv - q + j];
                for (l, t) in tmp.iter_mut().enumerate() {
                    *t += c * nv.get(l, j);
                }
            }
            for k in 0..3 {
                for l in 0..(3 - k) {
                    h[k][l] += tmp[l] * nu.get(k, i);
                }
            }
        }
        rational_surface(h)
    }

    /// S(u, v) alone: basis functions without derivatives, the cheap path for sampling and
    /// line searches.
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        if self.degree_u.max(self.degree_v) < NB_SMALL {
            self.point_n::<NB_SMALL>(u, v)
        } else if self.degree_u.max(self.degree_v) < NB_MID {
            self.point_n::<NB_MID>(u, v)
        } else {
            self.point_n::<NB>(u, v)
        }
    }

    // Not remembered as `derivs`'s tables are: these are cheap, and looking them up cost
    // more than it saved (tough2nd_sw2016's read 1.82 -> 2.29 s).
    fn point_n<const N: usize>(&self, u: f64, v: f64) -> DVec3 {
        let (p, q) = (self.degree_u, self.degree_v);
        let (u, v, su, sv) = self.spans(u, v);
        let (mut nu, mut nv) = ([0.0; N], [0.0; N]);
        basis_funs(su, u, p, &self.knots_u, &mut nu);
        basis_funs(sv, v, q, &self.knots_v, &mut nv);
        let mut h = DVec4::ZERO;
        for (i, bu) in nu.iter().enumerate().take(p + 1) {
            let row = &self.ctrl[su - p + i];
            let mut tmp = DVec4::ZERO;
            for (j, bv) in nv.iter().enumerate().take(q + 1) {
                tmp += row[sv - q + j] * *bv;
            }
            h += tmp * *bu;
        }
        h.truncate() / h.w
    }
}

/// S^(k,l) from homogeneous derivatives (A4.4), k + l <= 2.
fn rational_surface(h: [[DVec4; 3]; 3]) -> SurfaceDerivs {
    let w = |k: usize, l: usize| h[k][l].w;
    let a = |k: usize, l: usize| h[k][l].truncate();
    let w00 = w(0, 0);
    let s00 = a(0, 0) / w00;
    let s10 = (a(1, 0) - w(1, 0) * s00) / w00;
    let s01 = (a(0, 1) - w(0, 1) * s00) / w00;
    let s20 = (a(2, 0) - 2.0 * w(1, 0) * s10 - w(2, 0) * s00) / w00;
    let s02 = (a(0, 2) - 2.0 * w(0, 1) * s01 - w(0, 2) * s00) / w00;
    let s11 = (a(1, 1) - w(1, 0) * s01 - w(0, 1) * s10 - w(1, 1) * s00) / w00;
    SurfaceDerivs {
        p: s00,
        su: s10,
        sv: s01,
        suu: s20,
        suv: s11,
        svv: s02,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The remembered basis is the computed one, bit for bit, whatever was asked before:
    /// t values that recur (a grid's rows), two knot vectors sharing a span's knots (one
    /// entry serves both: the basis reads nothing else), and keys that differ only in the
    /// knots (never confused), in more calls than the table has slots.
    #[test]
    fn remembered_basis_is_the_computed_one() {
        let a = [0.0, 0.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.8, 1.0, 1.0, 1.0, 1.0];
        let mut b = a;
        b[4] = 0.31; // spans touching knot 4 read it
        let p = 3;
        for round in 0..3 {
            for k in 0..3000 {
                let t = (k as f64 * 0.618_033_988_7 + round as f64 * 1e-3).fract();
                for knots in [&a, &b] {
                    let span = find_span(p, knots.len() - p - 1, t, knots);
                    let direct = basis_ders2::<NB_SMALL>(span, t, p, knots);
                    let cached = cached_ders2(span, t, p, knots);
                    for (x, y) in direct.d.iter().flatten().zip(cached.d.iter().flatten()) {
                        assert_eq!(x.to_bits(), y.to_bits(), "t {t} span {span}");
                    }
                }
            }
        }
    }

    /// A quarter circle as a rational quadratic: every point must lie on the unit circle,
    /// which only holds if the weights are applied (rational path of A4.2).
    #[test]
    fn rational_quarter_circle_lies_on_circle() {
        let w = std::f64::consts::FRAC_1_SQRT_2;
        let c = NurbsCurve::new(
            2,
            vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            &[DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y],
            &[1.0, w, 1.0],
        )
        .unwrap();
        for i in 0..=20 {
            let p = c.point(i as f64 / 20.0);
            assert!((p.length() - 1.0).abs() < 1e-12, "{p}");
        }
    }

    /// Unclamped (uniform) knots: the valid span is [t_p, t_{n+1}], not [t_0, t_end];
    /// evaluation there must be finite and match the uniform cubic B-spline formula.
    #[test]
    fn unclamped_cubic_matches_closed_form() {
        let pts: Vec<DVec3> = (0..5)
            .map(|i| DVec3::new(i as f64, (i * i) as f64, 0.0))
            .collect();
        let knots: Vec<f64> = (0..9).map(|i| i as f64).collect();
        let c = NurbsCurve::new(3, knots, &pts, &[]).unwrap();
        assert_eq!(c.range(), (3.0, 5.0));
        // At the knot t = 3 the uniform cubic point is (P0 + 4 P1 + P2) / 6.
        let expect = (pts[0] + 4.0 * pts[1] + pts[2]) / 6.0;
        assert!((c.point(3.0) - expect).length() < 1e-12);
        assert!(c.point(-100.0).is_finite());
    }

    fn fd_check_curve(c: &NurbsCurve) {
        let (a, b) = c.range();
        let h = 1e-5 * (b - a);
        // Samples stay off the knots, where C''' jumps and central differences of C' lose
        // their second-order accuracy.
        for i in 0..20 {
            let t = a + (b - a) * (i as f64 + 0.37) / 20.0;
            let [_, d1, d2] = c.eval2(t);
            let [p1, e1, _] = c.eval2(t + h);
            let [p0, e0, _] = c.eval2(t - h);
            let fd1 = (p1 - p0) / (2.0 * h);
            let fd2 = (e1 - e0) / (2.0 * h);
            let s = 1.0 + d1.length();
            assert!((d1 - fd1).length() < 1e-5 * s, "C' {d1} vs {fd1}");
            assert!(
                (d2 - fd2).length() < 1e-4 * (1.0 + d2.length()),
                "C'' {d2} vs {fd2}"
            );
        }
    }

    #[test]
    fn curve_derivatives_match_finite_differences() {
        let pts: Vec<DVec3> = (0..7)
            .map(|i| DVec3::new(i as f64, (i as f64 * 1.3).sin(), (i as f64 * 0.7).cos()))
            .collect();
        let knots = vec![0.0, 0.0, 0.0, 0.0, 0.3, 0.5, 0.8, 1.0, 1.0, 1.0, 1.0];
        fd_check_curve(&NurbsCurve::new(3, knots.clone(), &pts, &[]).unwrap());
        let w = [1.0, 0.5, 2.0, 1.5, 0.7, 1.0, 3.0];
        fd_check_curve(&NurbsCurve::new(3, knots, &pts, &w).unwrap());
    }

    pub(crate) fn test_surface(rational: bool, degree: usize) -> NurbsSurface {
        let n = degree + 3;
        let pts: Vec<Vec<DVec3>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let (x, y) = (i as f64, j as f64);
                        DVec3::new(x, y, (0.7 * x).sin() * (0.5 * y).cos() + 0.1 * x * y)
                    })
                    .collect()
            })
            .collect();
        let mut knots = vec![0.0; degree + 1];
        knots.extend([0.25, 0.6]);
        knots.extend(vec![1.0; degree + 1]);
        let weights: Vec<Vec<f64>> = if rational {
            (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| 1.0 + 0.3 * ((i + 2 * j) % 3) as f64)
                        .collect()
                })
                .collect()
        } else {
            vec![]
        };
        NurbsSurface::new(degree, degree, knots.clone(), knots, &pts, &weights).unwrap()
    }

    #[test]
    fn surface_derivatives_match_finite_differences() {
        // Degree 9 takes the full-size basis tables, the others the small ones.
        for (rational, degree) in [(false, 2), (false, 3), (true, 3), (true, 4), (true, 9)] {
            let s = test_surface(rational, degree);
            let h = 1e-5;
            for (u, v) in [(0.1, 0.2), (0.4, 0.7), (0.77, 0.33), (0.5, 0.95)] {
                let d = s.derivs(u, v);
                let du = (s.derivs(u + h, v), s.derivs(u - h, v));
                let dv = (s.derivs(u, v + h), s.derivs(u, v - h));
                let tol = |x: DVec3| 1e-4 * (1.0 + x.length());
                assert!((d.su - (du.0.p - du.1.p) / (2.0 * h)).length() < tol(d.su));
                assert!((d.sv - (dv.0.p - dv.1.p) / (2.0 * h)).length() < tol(d.sv));
                assert!((d.suu - (du.0.su - du.1.su) / (2.0 * h)).length() < tol(d.suu));
                assert!((d.svv - (dv.0.sv - dv.1.sv) / (2.0 * h)).length() < tol(d.svv));
                assert!((d.suv - (du.0.sv - du.1.sv) / (2.0 * h)).length() < tol(d.suv));
            }
        }
    }

    /// The curve of the surface's second column of control points (its u knots and degree).
    fn second_column(s: &NurbsSurface, rational: bool) -> NurbsCurve {
        NurbsCurve {
            degree: s.degree_u,
            knots: s.knots_u.clone(),
            ctrl: s.ctrl.iter().map(|row| row[1]).collect(),
            rational,
        }
    }

    /// The small basis tables (degrees below 8, and below 16) give the very bits of the
    /// full-size ones: the same arithmetic on the same entries, only less to zero.
    #[test]
    fn small_basis_tables_give_the_same_bits() {
        for (rational, degree) in [(false, 1), (false, 3), (true, 3), (true, 5), (true, 7)] {
            let s = test_surface(rational, degree);
            let c = second_column(&s, rational);
            for (u, v) in [
                (0.0, 0.0),
                (0.1, 0.2),
                (0.25, 0.6),
                (0.77, 0.33),
                (1.0, 0.95),
            ] {
                let (a, b) = (s.derivs_n::<NB_SMALL>(u, v), s.derivs_n::<NB>(u, v));
                let remembered = [s.derivs(u, v), s.derivs(u, v)];
                for r in remembered {
                    assert_eq!(
                        [r.p, r.su, r.sv, r.suu, r.suv, r.svv],
                        [a.p, a.su, a.sv, a.suu, a.suv, a.svv]
                    );
                }
                for (x, y) in [
                    (a.p, b.p),
                    (a.su, b.su),
                    (a.sv, b.sv),
                    (a.suu, b.suu),
                    (a.suv, b.suv),
                    (a.svv, b.svv),
                ] {
                    assert_eq!(x.to_array(), y.to_array(), "degree {degree} at {u}, {v}");
                }
                assert_eq!(s.point_n::<NB_SMALL>(u, v), s.point_n::<NB>(u, v));
                assert_eq!(c.eval2_n::<NB_SMALL>(u), c.eval2_n::<NB>(u));
            }
        }
        for (rational, degree) in [(false, 8), (true, 9), (true, 15)] {
            let s = test_surface(rational, degree);
            let c = second_column(&s, rational);
            for (u, v) in [(0.0, 0.0), (0.25, 0.6), (1.0, 0.95)] {
                let (a, b) = (s.derivs_n::<NB_MID>(u, v), s.derivs_n::<NB>(u, v));
                let d = s.derivs(u, v);
                assert_eq!(
                    [a.p, a.su, a.sv, a.suu, a.suv, a.svv],
                    [b.p, b.su, b.sv, b.suu, b.suv, b.svv],
                    "degree {degree} at {u}, {v}"
                );
                assert_eq!([d.p, d.suu], [b.p, b.suu]);
                assert_eq!(s.point(u, v), s.point_n::<NB>(u, v));
                assert_eq!(c.eval2(u), c.eval2_n::<NB>(u));
            }
        }
    }

    /// Cross-check against truck-geometry for what it gets right (point, first derivatives,
    /// mixed derivative), on clamped knots where it is defined.
    #[test]
    fn surface_agrees_with_truck_geometry() {
        use truck_geometry::prelude::*;
        let s = test_surface(false, 3);
        let ctrl: Vec<Vec<Point3>> = s
            .ctrl
            .iter()
            .map(|r| r.iter().map(|c| Point3::new(c.x, c.y, c.z)).collect())
            .collect();
        let t = BSplineSurface::new(
            (
                KnotVec::from(s.knots_u.clone()),
                KnotVec::from(s.knots_v.clone()),
            ),
            ctrl,
        );
        for (u, v) in [(0.1, 0.2), (0.4, 0.7), (0.9, 0.33)] {
            let d = s.derivs(u, v);
            let p = t.subs(u, v);
            let su = t.uder(u, v);
            let sv = t.vder(u, v);
            let suv = t.uvder(u, v);
            let close = |a: DVec3, b: Vector3| (a - DVec3::new(b.x, b.y, b.z)).length() < 1e-9;
            assert!(close(d.p, p.to_vec()));
            assert!(close(d.su, su));
            assert!(close(d.sv, sv));
            assert!(close(d.suv, suv));
        }
    }
}
