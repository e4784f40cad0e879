//! Conversion of the arguments every feature shares: fixed-length vectors, (n, N) row arrays,
//! the model of a vehicle with optional stiffness and extension vectors.

use crate::error::{input_err, to_py};
use crate::vehicle::PyVehicle;
use ladder_core::load::{LadderLoad, Pose};
use ladder_core::model::Model;
use ladder_eom::{NE, NP};
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

pub(crate) fn fixed<const N: usize>(a: &[f64], what: &str) -> PyResult<[f64; N]> {
    if a.len() != N {
        return Err(input_err(format!(
            "{what} must have {N} entries, got {}",
            a.len()
        )));
    }
    if let Some(i) = a.iter().position(|x| !x.is_finite()) {
        return Err(input_err(format!("{what}[{i}] is not finite ({})", a[i])));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(a);
    Ok(out)
}

pub(crate) fn rows<const N: usize>(
    a: &PyReadonlyArray2<f64>,
    what: &str,
) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(input_err(format!(
            "{what} must have shape (n, {N}), got {:?}",
            v.shape()
        )));
    }
    let out = raw_rows::<N>(a, what)?;
    // The row's name is formatted only for a bad row (a path of many rows is checked often).
    if let Some((i, r)) = out
        .iter()
        .enumerate()
        .find(|(_, r)| !r.iter().all(|x| x.is_finite()))
    {
        fixed::<N>(r, &format!("{what} row {i}"))?;
    }
    Ok(out)
}

/// Rows of an (n, N) array, checked for shape only: a batch checks each row on its own.
pub(crate) fn raw_rows<const N: usize>(
    a: &PyReadonlyArray2<f64>,
    what: &str,
) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(input_err(format!(
            "{what} must have shape (n, {N}), got {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| {
            let mut out = [0.0; N];
            for (o, x) in out.iter_mut().zip(r.iter()) {
                *o = *x;
            }
            out
        })
        .collect())
}

/// The loads of a static path: `a` is either the loads themselves (n, 3: Fz (N), Mx, My (N m))
/// or the poses (n, 4: theta, alpha (rad), L (m), payload (kg)) whose ladder loads the core
/// computes here (no round trip of the loads through Python).
pub(crate) fn path_loads(
    vehicle: &PyVehicle,
    a: &PyReadonlyArray2<f64>,
) -> PyResult<Vec<[f64; 3]>> {
    match a.as_array().ncols() {
        4 => {
            let ladder = LadderLoad::from_vehicle(&vehicle.inner);
            let poses = rows::<4>(a, "poses")?;
            Ok(poses
                .iter()
                .map(|p| ladder.load(&Pose::from_slice(p)))
                .collect())
        }
        3 => rows::<3>(a, "loads"),
        _ => Err(input_err(format!(
            "loads must have shape (n, 3) or poses (n, 4), got {:?}",
            a.as_array().shape()
        ))),
    }
}

pub(crate) fn model_of(
    vehicle: &PyVehicle,
    p: Option<PyReadonlyArray1<f64>>,
    e: Option<PyReadonlyArray1<f64>>,
) -> PyResult<Model> {
    let p = match p {
        Some(p) => fixed::<NP>(p.as_slice()?, "p")?,
        None => vehicle.inner.nominal_p(),
    };
    ladder_core::model::check_stiffness(&p).map_err(to_py)?;
    let mut model = Model::new(&vehicle.inner.vehicle_data(), p);
    if let Some(e) = e {
        model = model.with_extensions(fixed::<NE>(e.as_slice()?, "e")?);
    }
    Ok(model)
}

/// Matrices (one per row of a path) as an (n, R, C) array in the row-major order numpy uses,
/// written slice by slice (a sensitivity path is millions of numbers: no per-element indexing).
pub(crate) fn stack_matrices<'a, const R: usize, const C: usize>(
    mats: impl ExactSizeIterator<Item = &'a nalgebra::SMatrix<f64, R, C>>,
) -> numpy::ndarray::Array3<f64> {
    let n = mats.len();
    let mut flat = Vec::with_capacity(n * R * C);
    for m in mats {
        // nalgebra stores columns: the transpose's storage is the matrix row by row
        flat.extend_from_slice(m.transpose().as_slice());
    }
    numpy::ndarray::Array3::from_shape_vec((n, R, C), flat).expect("n * R * C values")
}
