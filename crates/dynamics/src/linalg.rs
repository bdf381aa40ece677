//! The joint-space linear algebra of the mass matrix (Cholesky factor and solve,
//! products) and the inertia tensor from its six URDF entries, on fixed stack arrays.

use crate::robot::{Joints, MAX_DOF, MassMatrix};
use crate::spatial::Mat3;

/// Lower Cholesky factor `L` (`M = L L^T`) of the leading `n x n` block, in place (the
/// strict upper triangle is left as it was). A non-positive pivot gives NaN entries.
#[inline]
pub fn cholesky_in_place(m: &mut MassMatrix, n: usize) {
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        let l = d.sqrt();
        m[(j, j)] = l;
        let inv = 1.0 / l;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s * inv;
        }
    }
}

/// Solves `L L^T x = b` in place with the factor of [`cholesky_in_place`].
#[inline]
pub fn cholesky_solve(l: &MassMatrix, n: usize, b: &mut Joints) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// `M v` for the leading `n x n` block.
#[inline]
pub fn mass_times(m: &MassMatrix, n: usize, v: &Joints) -> Joints {
    let mut out = [0.0; MAX_DOF];
    for i in 0..n {
        let mut s = 0.0;
        for j in 0..n {
            s += m[(i, j)] * v[j];
        }
        out[i] = s;
    }
    out
}

/// Builds the rotational inertia matrix from URDF's six entries.
pub fn inertia_tensor(ixx: f64, ixy: f64, ixz: f64, iyy: f64, iyz: f64, izz: f64) -> Mat3 {
    Mat3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz)
}
