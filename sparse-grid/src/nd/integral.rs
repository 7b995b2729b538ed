//! The exact integral of a d-dimensional grid's interpolant over the unit
//! cube: each basis function is a product of 1D functions, so its integral
//! is the product of their 1D integrals ([`crate::basis`]), weighted by its
//! surplus. SG++'s `OperationQuadrature` computes the same sum, which makes
//! it a check of the surpluses and of the marginal reduction.

use super::NdGrid;

impl NdGrid {
    /// `∫_{[0,1]^d} f`: the sum over the points of surplus times the
    /// product of the point's 1D integrals.
    pub fn integral(&self) -> f64 {
        let mut total = 0.0;
        for subspace in &self.subspaces {
            for p in subspace.start..subspace.start + subspace.len {
                let point = &self.points[p];
                let weight: f64 = (0..self.dim)
                    .map(|j| {
                        let packed = (point.index[j].max(1) as usize - 1) / 2;
                        self.basis.integral(subspace.slot[j], packed)
                    })
                    .product();
                total += weight * self.coefficients[p];
            }
        }
        total
    }
}
