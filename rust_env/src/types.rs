//! Fixed-size linear-algebra aliases for the 8-DOF model.

use nalgebra::{SMatrix, SVector};

/// Number of generalised coordinates: 3 position, 3 ZYX Euler angles, 2 joints.
pub const NDOF: usize = 8;
/// A generalised-coordinate vector `[x, y, z, phi, theta, psi, q1, q2]`.
pub type Vec8 = SVector<f64, NDOF>;
/// An 8x8 matrix (mass matrix, Jacobian products).
pub type Mat8 = SMatrix<f64, NDOF, NDOF>;
/// A 3-vector.
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3x3 matrix.
pub type Mat3 = nalgebra::Matrix3<f64>;

/// Names of the eight channels, in order; used as keys in reports.
pub const STATE_NAMES: [&str; NDOF] = ["x", "y", "z", "phi", "theta", "psi", "q1", "q2"];
