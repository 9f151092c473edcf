//! Small dense kernels on fixed-capacity buffers with a runtime size: every loop is bounded,
//! nothing allocates, and nothing iterates without a cap (nalgebra's `svd()` can, on NaN).

pub(crate) mod cholesky;
pub(crate) mod dense;
pub(crate) mod eigen;
pub(crate) mod jacobi;
pub(crate) mod spectral;
